"""The ``star_formation`` effect: the multiphase model of Springel & Hernquist (2003)
(:mod:`.multiphase`) and stochastic star particles, as GADGET-4 makes them.

Gas denser than the threshold rho_th (derived from the model's parameters as SH03 do,
unless ``CritPhysDensity`` sets it; in comoving runs also denser than
``CritOverDensity`` times the mean baryon density) and not a wind particle in free
travel is star-forming. The cooling effect leaves such gas to this one. At the end of
each of its steps a star-forming particle's specific energy relaxes towards the
effective equation of state u_eff = (1 - x) u_h + x u_c (or cools down to it), its rate
of change of entropy is set to zero, and its star formation rate is
(1 - beta) x m / t* (GADGET-4's ``cooling_and_starformation``), stored as
``StarFormationRate`` (Msun/yr in snapshots). SPH then uses the pressure of the
effective equation of state for it.

Stars: over a step dt the particle forms the stellar mass dm* = m (1 - exp(-sfr dt/m))
on average. It becomes a star particle (type 4) with the probability
(m / m_star)(1 - exp(-sfr dt / m)) (SH03 eq. 39), drawn from the hash of its ID and
the step's tick, so that the same stars form on any number of ranks and after a
restart. m_star is the particle's initial mass divided by ``Generations``: with 1
(GADGET-4's choice) the whole particle becomes the star; with more (SH03 used 2) a
star of m_star is spawned and the gas keeps the rest, until the last generation
converts it whole. A spawned star's ID is its parent's plus k 2^40, k = 1, 2, ... its
generation (so IDs stay unique across ranks without communication; IDs must be below
2^40). Stars carry ``StellarFormationTime`` (the scale factor in comoving runs, the time
otherwise) and the gas's ``Metallicity``.

``sfr.txt`` has GADGET-4's columns, one line per step: time, the stellar mass expected
to form in the step, the star formation rate of all gas [Msun/yr], the expected mass
per step length [Msun/yr], the mass of the stars made in the step, and the cumulative
mass of stars made. At start-up the run prints the threshold and writes GADGET-4's
``eos.txt`` and ``sfrrate.txt`` into OutputDir. The thermal energy the model and the new stars take
from the gas is the energy.txt column ``sf_thermal`` (thermal + kinetic + potential +
radiated + sf_thermal is conserved; winds add ``wind_energy``).
"""

from __future__ import annotations

import os

import numpy as np

from ...config.param import Param
from ...errors import ParameterError
from ...io.fields import SOLAR_MASS, SEC_PER_YEAR, SnapshotField
from .. import hash_random
from ..base import Effect, ParticleField
from .multiphase import MODEL_PARAMETERS, MultiphaseModel

PARAMETERS = MODEL_PARAMETERS + [
    Param("Generations", "int", 1, "star particles each gas particle makes: 1 converts the "
          "whole particle (GADGET-4), more spawn stars of 1/Generations of its initial mass "
          "(SH03 used 2)", low=1, high=255, group="star_formation"),
]

STAR_TYPE = 4
GENERATION_SHIFT = 40  # a spawned star's ID is its parent's + generation * 2^40
SFR_HEADER = ("# time expected_mass_formed sfr_msun_per_yr expected_rate_msun_per_yr "
              "stellar_mass_formed cumulative_stellar_mass (GADGET-4's sfr.txt; masses in "
              "internal units)")


class StarFormation(Effect):
    name = "star_formation"
    requires = ("hydro", "cooling")
    particle_fields = (
        ParticleField("star_forming", np.int8),          # gas above the threshold this step
        ParticleField("star_formation_rate"),            # internal mass / time
        ParticleField("initial_gas_mass"),               # the mass stars are shares of
        ParticleField("star_generation", np.int8),       # stars spawned so far
        ParticleField("metallicity", np.float64, 1, "all"),
        ParticleField("stellar_formation_time", np.float64, 1, "stars"),
    )
    snapshot_fields = (
        SnapshotField("StarFormationRate", "star_formation_rate", (0,), read_from_ics=False),
        SnapshotField("Metallicity", "metallicity", (0, STAR_TYPE)),
        SnapshotField("StellarFormationTime", "stellar_formation_time", (STAR_TYPE,)),
    )
    energy_columns = ("sf_thermal",)
    log_files = (("sfr", SFR_HEADER),)

    def __init__(self, params, units, comm):
        super().__init__(params, units, comm)
        self.generations = params.Generations
        self.output_dir = params.OutputDir
        self.rho_cgs = units.physical_density_cgs
        self.u_cgs = units.velocity_cm_s ** 2
        self.t_cgs = units.physical_time_s
        self.msun_per_yr = (units.mass_g / SOLAR_MASS) / (units.time_s / SEC_PER_YEAR)
        self.model = None  # made at the first step, over the cooling effect's model
        self.thermal = 0.0  # this rank's thermal energy the model and the stars took
        self.cumulative_stars = 0.0  # all ranks' stellar mass made (rank 0 writes it)
        self.step_expected = 0.0
        self.step_made = 0.0

    def _model(self, sim) -> MultiphaseModel:
        if self.model is None:
            self.model = MultiphaseModel(self.params, self.units, sim.effect("cooling").model)
        return self.model

    # --- hooks ---------------------------------------------------------------------------
    def start(self, sim) -> None:
        p = sim.p
        model = self._model(sim)
        top = self.comm.allreduce_max(int(p.ids.max()) if p.n else 0)
        if self.generations > 1 and top >= 1 << GENERATION_SHIFT:
            raise ParameterError(f"{self.params.where}: Generations = {self.generations} "
                                 f"needs particle IDs below 2^{GENERATION_SHIFT} (the largest "
                                 f"is {top})")
        unset = p.initial_gas_mass <= 0
        p.initial_gas_mass[unset] = p.mass[:p.ngas][unset]
        for line in model.summary_lines():
            sim.say(line)
        if self.comm.rank == 0:
            os.makedirs(self.output_dir, exist_ok=True)
            model.write_eos(os.path.join(self.output_dir, "eos.txt"))
            model.write_sfrrate(os.path.join(self.output_dir, "sfrrate.txt"))

    def start_of_step(self, sim) -> None:
        self._model(sim)
        self.step_expected = 0.0
        self.step_made = 0.0

    def after_density(self, sim, active_gas) -> None:
        """Mark the active gas that is star-forming now (the cooling effect skips it)."""
        p = sim.p
        idx = np.flatnonzero(active_gas)
        rho = p.density[idx] * sim.hydro.a3inv * self.rho_cgs
        forming = self.model.star_forming(rho, sim.a)
        if sim.hydro.decoupling_field is not None:
            forming &= ~(getattr(p, sim.hydro.decoupling_field)[idx] > 0)
        p.star_forming[idx] = forming

    def source_terms(self, sim, idx) -> None:
        p = sim.p
        gas = idx[idx < p.ngas]
        p.star_formation_rate[gas] = 0.0
        gas = gas[p.star_forming[gas] > 0]
        if gas.size == 0:
            return
        hydro = sim.hydro
        u = hydro.specific_energy(p, gas)
        rho = p.density[gas] * hydro.a3inv * self.rho_cgs
        dt = sim.step_time(gas) * self.t_cgs
        ne = p.electron_abundance[gas]
        u_new, ne_new, sfr, _ = self.model.update(u * self.u_cgs, rho, dt, p.mass[gas],
                                                  ne=np.where(ne > 0, ne, 1.0),
                                                  u_min=hydro.min_u * self.u_cgs)
        u_new = u_new / self.u_cgs
        p.electron_abundance[gas] = ne_new
        self.thermal += float(np.sum(p.mass[gas] * (u - u_new)))
        hydro.set_specific_energy(p, gas, u_new)
        getattr(p, hydro.form.rate_field)[gas] = 0.0  # the equation of state, not SPH, sets it
        p.star_formation_rate[gas] = sfr * self.t_cgs  # mass unit per internal time

    def change_particles(self, sim, idx) -> None:
        """Stars from the star-forming gas that ended its step."""
        p = sim.p
        gas = idx[idx < p.ngas]
        gas = gas[p.star_formation_rate[gas] > 0]
        if gas.size == 0:
            return
        m = p.mass[gas]
        formed = -np.expm1(-p.star_formation_rate[gas] * sim.step_time(gas) / m)
        self.step_expected += float(np.sum(m * formed))
        m_star = np.minimum(m, p.initial_gas_mass[gas] / self.generations)
        whole = m < 1.01 * m_star  # the last generation takes all that is left
        m_star = np.where(whole, m, m_star)
        prob = m / m_star * formed
        draw = hash_random.uniform(p.ids[gas], sim.ti_current, hash_random.STAR_FORMATION)
        make = draw < prob
        if not make.any():
            return
        born = sim.a if sim.comoving else sim.time
        spawn, convert = gas[make & ~whole], gas[make & whole]
        self.step_made += float(p.mass[convert].sum() + m_star[make & ~whole].sum())
        # the thermal energy of the gas that becomes stars leaves the gas
        u = sim.hydro.specific_energy(p, gas[make])
        self.thermal += float(np.sum(np.where(whole[make], p.mass[gas[make]], m_star[make]) * u))
        if spawn.size:
            generation = p.star_generation[spawn].astype(np.uint64) + np.uint64(1)
            ids = p.ids[spawn] + (generation << np.uint64(GENERATION_SHIFT))
            p.star_generation[spawn] = generation.astype(np.int8)
            sim.spawn_from_gas(spawn, STAR_TYPE, m_star[make & ~whole], ids,
                               {"stellar_formation_time": np.full(spawn.size, born)})
            # the gas indices are unchanged by spawning: convert can follow
        if convert.size:
            sim.convert_gas(convert, STAR_TYPE,
                            {"stellar_formation_time": np.full(convert.size, born)})

    def end_of_step(self, sim) -> None:
        p = sim.p
        local = np.array([self.step_expected, self.step_made,
                          float(np.sum(p.star_formation_rate))])
        expected, made, sfr = self.comm.allreduce_sum(local)
        self.cumulative_stars += made
        step = (sim.ti_current - sim.ti_prev) * sim.timeline.tick
        dt = float(np.asarray(sim.factors.thermal_kick(sim.ti_prev, sim.ti_current))) \
            if step > 0 else 0.0
        rate = expected / dt * self.msun_per_yr if dt > 0 else 0.0
        sim.logs.write("sfr", f"{sim.time:14e} {expected:14e} {sfr * self.msun_per_yr:14e} "
                              f"{rate:14e} {made:14e} {self.cumulative_stars:14e}")

    # --- outputs -------------------------------------------------------------------------
    def energies(self, sim) -> dict:
        return {"sf_thermal": self.thermal}

    def config_flags(self) -> dict:
        return {"STARFORMATION": "", "GENERATIONS": self.generations}

    def restart_state(self) -> dict:
        return {"thermal": self.thermal, "cumulative_stars": self.cumulative_stars}

    def restore_state(self, state: dict) -> None:
        self.thermal = float(state["thermal"])
        self.cumulative_stars = float(state["cumulative_stars"])


EFFECT = StarFormation
