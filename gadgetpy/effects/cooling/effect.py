"""The ``cooling`` effect: radiative cooling of primordial gas in a UV background.

Each gas particle that ends its step is cooled (or photo-heated) over that step by
the implicit update of :class:`~.solver.CoolingModel` (GADGET-4's ``DoCooling``
equation, backward Euler on u, solved to |du/u| < 1e-6 by safeguarded secant and
Brent steps in log T, :mod:`.update`), so stiff cooling never needs small steps; the thermal variable of the SPH formulation (entropy or energy)
is then set from the new u, never below the MinEgySpec / MinGasTemp floor. The
ionisation state n_e / n_H of each particle is kept (``ElectronAbundance``) as the
starting guess of the next update, and read from initial conditions that carry it.

Units, as GADGET-4 computes its rates (also in non-comoving runs): physical density
rho a^-3 (UnitDensity h^2 in g/cm^3), specific energy u (UnitVelocity^2 in erg/g),
time t (UnitTime / h in s).

The UV background follows the scale factor in comoving runs; a non-comoving run has
none unless ``UVBackgroundRedshift`` names the redshift of a background to use (and
Compton cooling off the CMB, like GADGET-4's TreecoolFile, applies only in comoving
runs). The energy the gas radiates (net of photo-heating) is the column ``radiated``
of energy.txt, so that thermal + kinetic + potential + radiated is conserved.
"""

from __future__ import annotations

import numpy as np

from ...config.param import UNSET, Param
from ...errors import ParameterError
from ...io.fields import SnapshotField
from ..base import Effect, ParticleField
from .background import default_treecool_path, make_background
from .solver import CoolingModel

PARAMETERS = [
    Param("UVBackground", "str", "treecool", "the UV background: a TREECOOL table "
          "(TreecoolFile), the seed's J(nu) = 1e-22 (nu_L/nu) erg/s/cm^2/sr/Hz with the "
          "redshift dependence of Katz, Weinberg & Hernquist (1996), or none",
          choices=("treecool", "kwh96", "none"), group="cooling"),
    Param("TreecoolFile", "str", UNSET, "TREECOOL table of the photo-ionisation and "
          "photo-heating rates (GADGET-4's key; default: Puchwein et al. 2019, shipped with "
          "gadgetpy)", group="cooling"),
    Param("UVBackgroundRedshift", "float", UNSET, "a non-comoving run: the redshift of the "
          "UV background it is exposed to (unset: none, as GADGET-4); comoving runs follow "
          "a(t)", low=0.0, group="cooling"),
    Param("CoolingTimestepFactor", "float", 0.0, "limit gas timesteps to this fraction of "
          "the cooling time u/|du/dt| (0: no limit; the implicit update is stable for any "
          "step)", low=0.0, group="cooling"),
    Param("OutputCoolingTime", "bool", False, "write CoolingTime (u/|du/dt| where the gas "
          "cools, 0 where it is heated) to snapshots", group="cooling"),
]

#: the fill of ``electron_abundance`` meaning "not known yet": computed in ionisation
#: equilibrium at the start of the run
UNKNOWN = -1.0


class Cooling(Effect):
    name = "cooling"
    requires = ("hydro",)
    particle_fields = (ParticleField("electron_abundance", np.float64, 1, "gas", fill=UNKNOWN),)
    snapshot_fields = (SnapshotField("ElectronAbundance", "electron_abundance"),
                       SnapshotField("NeutralHydrogenAbundance", "neutral_hydrogen_abundance",
                                     read_from_ics=False))
    energy_columns = ("radiated",)

    def __init__(self, params, units, comm):
        super().__init__(params, units, comm)
        self.comoving = bool(params.ComovingIntegrationOn)
        self.rho_cgs = units.physical_density_cgs
        self.u_cgs = units.velocity_cm_s ** 2
        self.t_cgs = units.physical_time_s
        background = params.UVBackground
        if not self.comoving and params.UVBackgroundRedshift is None:
            background = "none"
        if background == "treecool":
            background = params.TreecoolFile or default_treecool_path()
        elif background == "none":
            background = None
        self.model = CoolingModel(make_background(background), comoving=self.comoving,
                                  gamma=params.AdiabaticIndex)
        self.fixed_redshift = (None if self.comoving else
                               (params.UVBackgroundRedshift or 0.0))
        self.timestep_factor = params.CoolingTimestepFactor
        if params.OutputCoolingTime:
            self.snapshot_fields = self.snapshot_fields + (
                SnapshotField("CoolingTime", "cooling_time", read_from_ics=False),)
        if params.UVBackground == "none" and params.TreecoolFile:
            raise ParameterError(f"{params.where}: TreecoolFile is set but UVBackground is "
                                 "none")
        self.radiated = 0.0  # this rank's energy radiated so far (internal units)

    # --- physical state of gas particles -------------------------------------------------
    def _state(self, sim, gas):
        """(u [erg/g], rho [g/cm^3]) of the gas particles ``gas``."""
        p = sim.p
        u = sim.hydro.specific_energy(p, gas) * self.u_cgs
        rho = p.density[gas] * sim.hydro.a3inv * self.rho_cgs
        return u, rho

    def _guess(self, p, gas):
        ne = p.electron_abundance[gas]
        return np.where(ne > 0, ne, 1.0)

    # --- hooks ---------------------------------------------------------------------------
    def start_of_step(self, sim) -> None:
        self.model.set_redshift(sim.redshift if self.comoving else self.fixed_redshift)

    def start(self, sim) -> None:
        """Ionisation equilibrium of the gas whose initial conditions did not give it."""
        p = sim.p
        gas = np.flatnonzero(p.electron_abundance < 0)
        if gas.size:
            u, rho = self._state(sim, gas)
            p.electron_abundance[gas] = self.model.equilibrium(rho, u=u, ne=1.0).ne

    def source_terms(self, sim, idx) -> None:
        p = sim.p
        gas = idx[idx < p.ngas]
        if p.has("star_forming"):  # the star formation effect's multiphase gas is its own
            gas = gas[p.star_forming[gas] == 0]
        if gas.size == 0:
            return
        u, rho = self._state(sim, gas)
        dt = sim.step_time(gas) * self.t_cgs
        u_floor = sim.hydro.min_u * self.u_cgs
        unew, ne = self.model.cool(np.maximum(u, u_floor), rho, dt, ne=self._guess(p, gas))
        unew = np.maximum(unew, u_floor)
        p.electron_abundance[gas] = ne
        self.radiated += float(np.sum(p.mass[gas] * (u - unew))) / self.u_cgs
        sim.hydro.set_specific_energy(p, gas, unew / self.u_cgs)

    def timestep_limit(self, sim, idx):
        if self.timestep_factor <= 0:
            return None
        p = sim.p
        gas = idx < p.ngas
        limit = np.full(idx.size, np.inf)
        if gas.any():
            u, rho = self._state(sim, idx[gas])
            tcool = self.model.cooling_time(u, rho, ne=self._guess(p, idx[gas])) / self.t_cgs
            limit[gas] = np.where(tcool > 0, self.timestep_factor * tcool, np.inf)
        return limit

    # --- outputs -------------------------------------------------------------------------
    def snapshot_values(self, sim) -> dict:
        p = sim.p
        gas = np.arange(p.ngas)
        u = sim.hydro.internal_energy(p) * self.u_cgs  # predicted, at the snapshot's time
        rho = p.density * sim.hydro.a3inv * self.rho_cgs
        ab = self.model.equilibrium(rho, u=u, ne=self._guess(p, gas))
        out = {"ElectronAbundance": ab.ne, "NeutralHydrogenAbundance": ab.nH0}
        if any(f.name == "CoolingTime" for f in self.snapshot_fields):
            out["CoolingTime"] = self.model.cooling_time(u, rho, ne=ab.ne) / self.t_cgs
        return out

    def energies(self, sim) -> dict:
        return {"radiated": self.radiated}

    def config_flags(self) -> dict:
        return {"COOLING": ""}

    def restart_state(self) -> dict:
        return {"radiated": self.radiated}

    def restore_state(self, state: dict) -> None:
        self.radiated = float(state["radiated"])


EFFECT = Cooling
