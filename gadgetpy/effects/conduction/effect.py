"""The ``conduction`` effect: isotropic thermal conduction (Jubelgas, Springel & Dolag
2004, "JSD04"; the seed's "SPH discretization of conduction").

The conduction equation rho du/dt = div(kappa grad T) in energy variables,
rho du/dt = div(K grad u) with K = kappa dT/du, is discretised as Brookshaw (1985) does
the second derivative, with the seed's symmetrised conductivity
kappa_ij = kappa_i kappa_j / (kappa_i + kappa_j) (:mod:`.kernels`). It is integrated
explicitly in the seed's manifestly conservative way for individual timesteps: at each
synchronisation point every particle whose step ends exchanges heat with each of its
neighbours, E_ij dt_i / 2 each way, so that each particle gains

    Delta E_i = (1/2) sum_j (dt_i + dt_j) E_ij      (dt_j = 0 unless j's step ends now)

and, since E_ij = -E_ji, the heats sum to zero to round-off however the time bins are
filled (the seed's A'_i = A_i + (gamma-1)/(2 m_i rho_i^(gamma-1)) sum_jk dt_j
(delta_ij - delta_ik) E_jk). Inactive neighbours take their share at once, into their
integrated and predicted thermal variables alike. The explicit update is stable with
the diffusion timestep dt_i <= ConductionTimestepFactor rho_i h_i^2 / K_i (JSD04 sec.
3.3), which enters the particles' timestep criteria.

The conductivity (``ConductionConductivity``):

- ``spitzer``: ConductionEfficiency x kappa_sp(T, n_e) (:mod:`.spitzer`; the seed's
  kappa_sp/3 for chaotic fields, kappa_sp/100 for tangled ones), saturated where the
  electron mean free path approaches T/|grad T| (``ConductionSaturation``), with T and
  n_e of fully ionised gas; physical units as the cooling effect's (with HubbleParam);
- ``constant``: K = ConductionCoefficient in internal units (mass / (length time)),
  i.e. a diffusivity D = K / rho for u: the scene of the slab test.

Star-forming (multiphase) gas of the star formation effect does not conduct (K = 0):
its temperature is an effective one.
"""

from __future__ import annotations

import numpy as np

from ...config.param import Param
from ...errors import ParameterError
from ...units import BOLTZMANN_CGS, PROTONMASS_CGS
from ..base import Effect, ParticleField
from . import spitzer
from .kernels import exchange, gradient_magnitude, neighbours_of

PARAMETERS = [
    Param("ConductionConductivity", "str", "spitzer", "the conductivity: spitzer "
          "(ConductionEfficiency x the Spitzer value, JSD04) or constant "
          "(ConductionCoefficient)", choices=("spitzer", "constant"), group="conduction"),
    Param("ConductionEfficiency", "float", 1.0 / 3.0, "the conductivity as a fraction of "
          "the Spitzer value (GADGET-3's key; the seed's 1/3 for chaotic magnetic fields, "
          "1/100 for tangled ones)", low=0.0, group="conduction"),
    Param("ConductionSaturation", "bool", True, "limit the Spitzer conductivity where the "
          "electron mean free path approaches the temperature scale length, "
          "kappa / (1 + 4.2 lambda_e / l_T)", group="conduction"),
    Param("ConductionCoefficient", "float", 0.0, "ConductionConductivity constant: K in "
          "rho du/dt = div(K grad u)", unit="mass / (length time)", low=0.0,
          group="conduction"),
    Param("ConductionTimestepFactor", "float", 0.1, "limit gas timesteps to this fraction "
          "of the diffusion time rho h^2 / K (the explicit update's stability)", low=0.0,
          low_open=True, group="conduction"),
]


class Conduction(Effect):
    name = "conduction"
    requires = ("hydro",)
    # K = kappa dT/du of the particle when it last ended a step (physical internal units)
    particle_fields = (ParticleField("conductivity"),)

    def __init__(self, params, units, comm):
        super().__init__(params, units, comm)
        self.model = params.ConductionConductivity
        self.efficiency = params.ConductionEfficiency
        self.saturation = bool(params.ConductionSaturation)
        self.coefficient = params.ConductionCoefficient
        self.timestep_factor = params.ConductionTimestepFactor
        if self.model == "constant" and not self.coefficient > 0:
            raise ParameterError(f"{params.where}: ConductionConductivity constant needs "
                                 "ConductionCoefficient > 0")
        self.gamma = params.AdiabaticIndex
        h = units.hubble_param
        self.rho_cgs = units.physical_density_cgs
        self.u_cgs = units.velocity_cm_s ** 2
        self.length_cgs = units.physical_length_cm
        # g / (cm s) -> internal mass / (length time)
        self.k_cgs = units.mass_g / h / (units.physical_length_cm * units.physical_time_s)
        self.net_energy = 0.0  # this rank's sum of the heats (zero to round-off)
        self.exchanged = 0.0  # this rank's sum of |heat| / 2: the energy conducted

    # --- the conductivity -----------------------------------------------------------------
    def conductivity(self, sim, gas, grad_u) -> np.ndarray:
        """K = kappa dT/du (physical internal units) of the gas particles ``gas``, given
        the comoving |grad u| there (used for saturation)."""
        p = sim.p
        if self.model == "constant":
            k = np.full(gas.size, self.coefficient)
        else:
            u = sim.hydro.internal_energy(p)[gas] * self.u_cgs
            rho = p.density[gas] * sim.hydro.a3inv * self.rho_cgs
            T = spitzer.temperature(u, self.gamma)
            n_e = spitzer.electron_density(rho)
            with np.errstate(divide="ignore", invalid="ignore"):
                kappa = self.efficiency * spitzer.spitzer_conductivity(T, n_e)
                if self.saturation:
                    # 1/l_T = |grad T| / T = |grad u| / u, physical (grad of comoving x / a)
                    inv_scale = grad_u / (sim.hydro.a * u / self.u_cgs)
                    kappa = kappa * spitzer.saturation_factor(
                        spitzer.electron_mean_free_path(T, n_e) / self.length_cgs, inv_scale)
            dT_du = (self.gamma - 1.0) * spitzer.MU_IONISED * PROTONMASS_CGS / BOLTZMANN_CGS
            k = np.where((T > 0) & (n_e > 0), kappa * dT_du, 0.0) / self.k_cgs
        if p.has("star_forming"):  # multiphase gas has an effective temperature only
            k = np.where(p.star_forming[gas] > 0, 0.0, k)
        return np.where(np.isfinite(k), k, 0.0)

    # --- hooks ------------------------------------------------------------------------
    def start(self, sim) -> None:
        """The conductivities at TimeBegin (for the first timesteps)."""
        g = sim.p.ngas
        self._conduct(sim, np.ones(g, bool), np.zeros(g), exchange_heat=False)

    def source_terms(self, sim, idx) -> None:
        p = sim.p
        g = p.ngas
        gas = idx[idx < g]
        ends = np.zeros(g, bool)
        ends[gas] = True
        step = np.zeros(g)
        step[gas] = sim.step_time(gas)
        self._conduct(sim, ends, step)

    def _conduct(self, sim, ends, step, exchange_heat=True) -> None:
        """Conductivities of the particles whose steps end (``ends``) and of their
        neighbours, then (``exchange_heat``) the heat exchanged over those steps
        (``step``, physical). Collective."""
        p = sim.p
        hydro = sim.hydro
        g = p.ngas
        if not sim.comm.allreduce_sum(int(np.count_nonzero(ends))):
            return
        u = hydro.internal_energy(p)
        fields = {"pos": np.ascontiguousarray(p.pos[:g]), "h": p.smoothing_length,
                  "mass": np.ascontiguousarray(p.mass[:g]), "density": p.density, "u": u,
                  "ends": ends.astype(np.float64), "step": step}
        ws = hydro.neighbour_work_set(p, fields)
        w = ws.arrays
        options = dict(periodic=hydro.periodic, box=hydro.box)
        nw = w["h"].shape[0]
        targets_w = np.zeros(nw, bool)
        if nw:
            targets_w = neighbours_of(ws.tree, w["ends"] > 0, w["pos"], w["h"], ws.node_h,
                                      **options)
        if ws.local is not None:
            targets_w[ws.ghost_slots] = False
        targets = np.flatnonzero(ws.to_local(targets_w))
        grad = np.zeros(nw)
        if self.model == "spitzer" and self.saturation and nw:
            grad = gradient_magnitude(ws.tree, targets_w, w["pos"], w["h"], w["mass"],
                                      w["density"], w["u"], ws.node_h, kernel=hydro.kernel,
                                      **options)
        p.conductivity[targets] = self.conductivity(sim, targets, ws.to_local(grad)[targets])
        if not exchange_heat:
            return
        k_w = ws.to_work(p.conductivity)
        heat = np.zeros(nw)
        if nw:
            heat = exchange(ws.tree, targets_w, w["step"], w["pos"], w["h"], w["mass"],
                            w["density"], w["u"], k_w, ws.node_h, kernel=hydro.kernel,
                            **options)
        heat = ws.to_local(heat)[targets] * hydro.a  # comoving -> physical (module docstring)
        if targets.size:
            hydro.add_specific_energy(p, targets, heat / p.mass[targets])
            # the change of the thermal energy the step sees (zero to round-off)
            gained = p.mass[targets] * (hydro.internal_energy(p)[targets] - u[targets])
            self.net_energy += float(np.sum(gained))
            self.exchanged += 0.5 * float(np.sum(np.abs(heat)))

    def timestep_limit(self, sim, idx):
        p = sim.p
        g = p.ngas
        limit = np.full(idx.size, np.inf)
        gas = idx < g
        ig = idx[gas]
        k = p.conductivity[ig]
        a = sim.hydro.a
        rho = p.density[ig] * sim.hydro.a3inv
        hphys = p.smoothing_length[ig] * a
        with np.errstate(divide="ignore"):
            limit[gas] = np.where(k > 0, self.timestep_factor * rho * hphys * hphys / k, np.inf)
        return limit

    def config_flags(self) -> dict:
        flags = {"CONDUCTION": 1}
        if self.model == "spitzer" and self.saturation:
            flags["CONDUCTION_SATURATION"] = 1
        return flags

    def restart_state(self) -> dict:
        return {"energy": [self.net_energy, self.exchanged]}

    def restore_state(self, state: dict) -> None:
        self.net_energy, self.exchanged = state["energy"]


EFFECT = Conduction
