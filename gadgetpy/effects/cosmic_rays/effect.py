"""The ``cosmic_rays`` effect: a cosmic-ray proton population in every gas particle
(Enßlin, Pfrommer, Springel & Jubelgas 2007, "EPJS07"; Jubelgas et al. 2008; the seed's
formalism), as a second fluid that the gas carries.

- **State**: per gas particle the adiabatic invariants of a power-law spectrum
  f(p) = C p^(-alpha) theta(p - q) of fixed slope alpha = ``CRSpectralIndex``:
  C0 = C rho^(-(alpha+2)/3), q0 = q rho^(-1/3) (:mod:`.spectrum`; ``CR_C0``, ``CR_q0``
  in snapshots, read from initial conditions that carry them), so that compression and
  expansion change C and q as they should without any work per step.
- **Dynamics**: the cosmic-ray pressure P_CR = C m_p c^2 / 6 B_x(...) joins the thermal
  pressure in the SPH equation of motion, and gamma_CR P_CR / rho joins c^2 in the
  signal velocity (so in the Courant timestep and the viscosity); it is set for every
  gas particle after the density (the effect's ``after_density``), in the comoving
  pressure the force loop uses. The entropy equation of the thermal gas is unchanged,
  which needs ``SPHFormulation: entropy``.
- **Losses** (:mod:`.losses`) of the particles that end their step, with the rates at
  its start integrated exactly for the energy and the number density
  (eps' = eps exp(eps-dot/eps dt), likewise n), then (C, q) from (n, eps): Coulomb
  losses heat the gas; hadronic losses remove the protons above 0.83 m_p c at
  n_N sigma_pp c and give ``CRHadronicHeatingFraction`` of their energy to the gas.
- **Injection by supernovae** (with ``star_formation``): a fraction
  ``CRSupernovaFraction`` of the supernova energy of the stars a particle forms over its
  step, eps_SN = beta u_SN / (1 - beta) per unit stellar mass (SH03, the same u_SN as
  the multiphase model), is added to its population at its cut, or at
  ``CRInjectionCut`` where it has none yet.
- **Injection at shocks** (with ``shock_finder``): diffusive shock acceleration turns
  zeta(M, T_2) (:func:`shock_efficiency`, thermal leakage with ``CRShockInjectionMomentum``,
  capped at ``CRShockMaxEfficiency``) of the energy a shocked particle dissipates over
  its step from thermal energy into cosmic rays, at the particle's cut (``cr_from_shocks``
  in energy.txt).
- **Energies**: energy.txt gets ``cosmic_rays`` (the population's energy now),
  ``cr_injected`` (energy from supernovae so far) and ``cr_escaped`` (the part of the
  hadronic losses that left as gamma rays and neutrinos), so that thermal + kinetic +
  potential + cosmic_rays + cr_escaped - cr_injected is conserved.

Units: the population's physics in physical cgs, as the cooling effect's (with
HubbleParam); C in cm^-3 (physical number density per unit momentum p / m_p c), so
that C0 = C rho^(-(alpha+2)/3), rho the physical density in internal units, stays within
the range of a snapshot's single precision.
"""

from __future__ import annotations

import numpy as np

from ...config.param import Param
from ...errors import ParameterError
from ...io.fields import SnapshotField
from ...units import (BOLTZMANN_CGS, ELECTRONS_PER_MP, HYDROGEN_MASSFRAC, MU_IONISED,
                      PROTONMASS_CGS)
from ..base import Effect, ParticleField
from .losses import MP_C2, Losses
from .spectrum import Spectrum

PARAMETERS = [
    Param("CRSpectralIndex", "float", 2.5, "slope alpha of the cosmic-ray momentum spectrum "
          "f(p) ~ p^-alpha (fixed per run)", low=2.0, high=3.0, low_open=True,
          allowed=lambda v: v < 3.0, allowed_text="< 3", group="cosmic_rays"),
    Param("CRInjectionCut", "float", 1.0, "the cut q (units of m_p c) of cosmic rays "
          "injected into gas that has none", low=0.0, low_open=True, group="cosmic_rays"),
    Param("CRSupernovaFraction", "float", 0.3, "fraction of the supernova energy of newly "
          "formed stars that goes into cosmic rays (needs star_formation)", low=0.0,
          high=1.0, group="cosmic_rays"),
    Param("CRHadronicHeatingFraction", "float", 1.0 / 6.0, "fraction of the energy of "
          "hadronic losses that heats the thermal gas (through secondary electrons)",
          low=0.0, high=1.0, group="cosmic_rays"),
    Param("CRLosses", "bool", True, "apply the Coulomb and hadronic losses",
          group="cosmic_rays"),
    Param("CRShockInjectionMomentum", "float", 3.5, "x_inj: diffusive shock acceleration "
          "injects the post-shock protons above x_inj times their thermal momentum "
          "(thermal leakage; with shock_finder)", low=0.0, low_open=True, group="cosmic_rays"),
    Param("CRShockMaxEfficiency", "float", 0.5, "the largest fraction of the energy a shock "
          "dissipates that goes into cosmic rays (the saturation of the efficiency at "
          "strong shocks; 0 switches shock injection off)", low=0.0, high=1.0,
          group="cosmic_rays"),
]


def shock_efficiency(mach, temperature, x_inj, zeta_max, gamma=5.0 / 3.0):
    """zeta(M, T_2): the fraction of the energy a shock of Mach number M dissipates that
    diffusive shock acceleration puts into cosmic rays, in the thermal-leakage picture
    (EPJS07 sec. 5): the post-shock Maxwellian of protons at T_2 continues above
    q_inj = x_inj p_th (p_th = sqrt(2 k T_2 / m_p c^2)) as the test-particle power law of
    slope alpha_inj = (r + 2)/(r - 1), r the compression, whose energy density is set
    against the dissipated thermal energy eps_2 (1 - 1/f_A(M)); capped at ``zeta_max``
    (reached from M ~ 4 on) and 0 where alpha_inj >= 3 (M < 2.24), as the power law then
    holds a negligible share."""
    from scipy.special import beta as _beta
    from scipy.special import betainc

    mach = np.asarray(mach, dtype=np.float64)
    temperature = np.asarray(temperature, dtype=np.float64)
    m2 = mach * mach
    r = (gamma + 1.0) * m2 / ((gamma - 1.0) * m2 + 2.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        alpha = (r + 2.0) / (r - 1.0)
        ok = (mach > 1.0) & (alpha > 2.0) & (alpha < 3.0) & (temperature > 0)
        al = np.where(ok, alpha, 2.5)
        p_th = np.sqrt(2.0 * BOLTZMANN_CGS * np.where(ok, temperature, 1.0) / MP_C2)
        q = x_inj * p_th
        a, b = 0.5 * (al - 2.0), 0.5 * (3.0 - al)
        incomplete = betainc(a, b, 1.0 / (1.0 + q * q)) * _beta(a, b)
        energy = (0.5 * incomplete + q ** (1.0 - al) * (np.sqrt(1.0 + q * q) - 1.0)) / (al - 1.0)
        # per proton of the post-shock gas: C_inj = (4 / sqrt(pi)) x^2 e^(-x^2) q^alpha / p_th
        eps_cr = 4.0 / np.sqrt(np.pi) * x_inj**2 * np.exp(-x_inj**2) * q**al / p_th * energy * MP_C2
        # the post-shock thermal energy per proton, k T_2 / ((gamma - 1) mu X), and the
        # dissipated part of it, 1 - 1/f_A(M)
        per_proton = (1.0 / (HYDROGEN_MASSFRAC * (gamma - 1.0))
                      * BOLTZMANN_CGS * temperature / MU_IONISED)
        pressure = (2.0 * gamma * m2 - (gamma - 1.0)) / (gamma + 1.0)
        dissipated = per_proton * (1.0 - r**gamma / pressure)
        zeta = np.where(ok & (dissipated > 0), eps_cr / dissipated, 0.0)
    return np.minimum(zeta, zeta_max)


class CosmicRays(Effect):
    name = "cosmic_rays"
    requires = ("hydro",)
    particle_fields = (ParticleField("cr_c0"), ParticleField("cr_q0", fill=1.0))
    snapshot_fields = (
        SnapshotField("CR_C0", "cr_c0"),
        SnapshotField("CR_q0", "cr_q0"),
        SnapshotField("CosmicRayPressure", "cr_c0", read_from_ics=False),
        SnapshotField("CosmicRaySpecificEnergy", "cr_c0", read_from_ics=False),
    )
    energy_columns = ("cosmic_rays", "cr_injected", "cr_escaped", "cr_from_shocks")

    def __init__(self, params, units, comm):
        super().__init__(params, units, comm)
        if params.SPHFormulation != "entropy":
            raise ParameterError(f"{params.where}: cosmic_rays adds its pressure to the "
                                 "momentum equation only: it needs SPHFormulation entropy")
        self.alpha = params.CRSpectralIndex
        self.spectrum = Spectrum(self.alpha)
        self.losses = Losses(self.spectrum)
        self.q_inj = params.CRInjectionCut
        self.sn_fraction = params.CRSupernovaFraction
        self.hadronic_heating = params.CRHadronicHeatingFraction
        self.apply_losses = bool(params.CRLosses)
        self.x_inj = params.CRShockInjectionMomentum
        self.zeta_max = params.CRShockMaxEfficiency
        self.gamma = params.AdiabaticIndex
        self.rho_cgs = units.physical_density_cgs
        self.u_cgs = units.velocity_cm_s**2
        self.t_cgs = units.physical_time_s
        # the energy density (internal units) of C = 1 cm^-3 times a spectral integral
        # in units of m_p c^2
        self.energy_unit = MP_C2 / (self.rho_cgs * self.u_cgs)
        self.injected = 0.0  # this rank's energy from supernovae (internal units)
        self.escaped = 0.0  # this rank's hadronic losses that left the gas
        self.from_shocks = 0.0  # this rank's thermal energy turned into CRs at shocks

    # --- the population ------------------------------------------------------------------
    def spectra(self, p, gas, a3inv):
        """(C, q, rho) of the gas ``gas``: C in cm^-3, rho physical (internal units)."""
        rho = np.maximum(p.density[gas], 1e-300) * a3inv
        C = p.cr_c0[gas] * rho ** ((self.alpha + 2.0) / 3.0)
        q = p.cr_q0[gas] * rho ** (1.0 / 3.0)
        return C, q, rho

    def pressure(self, p, gas, a3inv):
        """Physical cosmic-ray pressure (internal units) of ``gas``."""
        C, q, _ = self.spectra(p, gas, a3inv)
        return self.energy_unit * self.spectrum.pressure(C, q)

    def energy_density(self, p, gas, a3inv):
        C, q, _ = self.spectra(p, gas, a3inv)
        return self.energy_unit * self.spectrum.energy(C, q)

    def _set(self, p, gas, C, q, rho) -> None:
        p.cr_c0[gas] = C * rho ** (-(self.alpha + 2.0) / 3.0)
        p.cr_q0[gas] = q * rho ** (-1.0 / 3.0)

    # --- hooks ---------------------------------------------------------------------------
    def after_density(self, sim, active_gas) -> None:
        """The total pressure and sound speed of all gas for the force loop."""
        p = sim.p
        hydro = sim.hydro
        gas = np.flatnonzero(p.cr_c0[:p.ngas] > 0)
        if gas.size == 0:
            return
        C, q, rho = self.spectra(p, gas, hydro.a3inv)
        pressure = self.energy_unit * self.spectrum.pressure(C, q)  # physical
        # the loop's comoving pressure: P_com = P_phys a^(3 gamma), as the thermal one
        a = hydro.a
        p_com = pressure * a ** (3.0 * self.gamma)
        rho_com = p.density[gas]
        c2 = p.sound_speed[gas] ** 2 + self.spectrum.adiabatic_index(q) * p_com / rho_com
        p.pressure[gas] += p_com
        p.sound_speed[gas] = np.sqrt(c2)

    def source_terms(self, sim, idx) -> None:
        p = sim.p
        gas = idx[idx < p.ngas]
        if gas.size == 0:
            return
        hydro = sim.hydro
        dt = sim.step_time(gas)
        if self.apply_losses:
            self._lose(sim, gas, dt)
        if p.has("mach_number") and self.zeta_max > 0:
            self._shock_injection(sim, gas, dt)
        if p.has("star_formation_rate") and self.sn_fraction > 0:
            sf = sim.effect("star_formation")
            eps_sn = sf.model.beta * sf.model.u_sn / (1.0 - sf.model.beta) / self.u_cgs
            formed = p.star_formation_rate[gas] * dt  # internal mass
            energy = self.sn_fraction * eps_sn * formed
            self.add_energy(p, gas, energy, hydro.a3inv)
            self.injected += float(np.sum(energy))

    def _shock_injection(self, sim, gas, dt) -> None:
        """Diffusive shock acceleration at the shocks the shock finder reports: zeta(M, T)
        of the energy the particle dissipates over its step leaves its thermal energy for
        its cosmic rays (never more than the thermal energy above the floor)."""
        p = sim.p
        hydro = sim.hydro
        shocked = p.mach_number[gas] > 0
        gas, dt = gas[shocked], dt[shocked]
        if gas.size == 0:
            return
        u = hydro.specific_energy(p, gas)
        T = (self.gamma - 1.0) * MU_IONISED * PROTONMASS_CGS / BOLTZMANN_CGS * u * self.u_cgs
        zeta = shock_efficiency(p.mach_number[gas], T, self.x_inj, self.zeta_max, self.gamma)
        energy = zeta * p.energy_dissipation_rate[gas] * dt
        energy = np.minimum(energy, np.maximum(u - hydro.min_u, 0.0) * p.mass[gas])
        hydro.set_specific_energy(p, gas, u - energy / p.mass[gas])
        self.add_energy(p, gas, energy, hydro.a3inv)
        self.from_shocks += float(np.sum(energy))

    def add_energy(self, p, gas, energy, a3inv) -> None:
        """Add ``energy`` (internal units, per particle) to the populations of ``gas`` at
        their cut (at CRInjectionCut where there is none)."""
        some = energy > 0
        gas, energy = gas[some], energy[some]
        if gas.size == 0:
            return
        C, q, rho = self.spectra(p, gas, a3inv)
        q = np.where(C > 0, q, self.q_inj)
        volume = p.mass[gas] / rho
        C = C + energy / volume / (self.energy_unit * self.spectrum.energy(1.0, q))
        self._set(p, gas, C, q, rho)

    def _lose(self, sim, gas, dt) -> None:
        p = sim.p
        hydro = sim.hydro
        some = p.cr_c0[gas] > 0
        gas, dt = gas[some], dt[some]
        if gas.size == 0:
            return
        C, q, rho = self.spectra(p, gas, hydro.a3inv)
        rho_cgs = rho * self.rho_cgs
        n_nucleon = rho_cgs / PROTONMASS_CGS
        if p.has("electron_abundance"):  # from the cooling effect's ionisation state
            n_e = np.maximum(p.electron_abundance[gas], 0.0) * HYDROGEN_MASSFRAC * n_nucleon
        else:  # fully ionised
            n_e = ELECTRONS_PER_MP * n_nucleon
        ce, cn = self.losses.coulomb_rates(q, np.maximum(n_e, 1e-300))
        ce = np.where(n_e > 0, ce, 0.0)
        cn = np.where(n_e > 0, cn, 0.0)
        he, hn = self.losses.hadronic_rates(q, n_nucleon)
        t = dt * self.t_cgs
        s = self.spectrum
        n0, e0 = s.number(C, q), s.energy(C, q)
        n1 = n0 * np.exp((cn + hn) * t)
        e1 = e0 * np.exp((ce + he) * t)
        C1, q1 = s.from_number_and_energy(n1, e1)
        self._set(p, gas, C1, q1, rho)
        # the energy lost, shared between Coulomb and hadronic in proportion to the rates
        volume = p.mass[gas] / rho
        lost = (e0 - e1) * self.energy_unit * volume
        total = ce + he
        with np.errstate(divide="ignore", invalid="ignore"):
            coulomb_share = np.where(total < 0, ce / total, 0.0)
        heat = lost * (coulomb_share + (1.0 - coulomb_share) * self.hadronic_heating)
        self.escaped += float(np.sum(lost - heat))
        u = hydro.specific_energy(p, gas) + heat / p.mass[gas]
        hydro.set_specific_energy(p, gas, u)

    # --- outputs ------------------------------------------------------------------------
    def snapshot_values(self, sim) -> dict:
        p = sim.p
        gas = np.arange(p.ngas)
        a3inv = sim.hydro.a3inv
        rho = np.maximum(p.density[gas], 1e-300) * a3inv
        return {"CR_C0": p.cr_c0.copy(), "CR_q0": p.cr_q0.copy(),
                "CosmicRayPressure": self.pressure(p, gas, a3inv),
                "CosmicRaySpecificEnergy": self.energy_density(p, gas, a3inv) / rho}

    def energies(self, sim) -> dict:
        p = sim.p
        gas = np.arange(p.ngas)
        a3inv = sim.hydro.a3inv
        rho = np.maximum(p.density[gas], 1e-300) * a3inv
        energy = float(np.sum(self.energy_density(p, gas, a3inv) * p.mass[gas] / rho))
        return {"cosmic_rays": energy, "cr_injected": self.injected,
                "cr_escaped": self.escaped, "cr_from_shocks": self.from_shocks}

    def config_flags(self) -> dict:
        return {"COSMIC_RAYS": 1}

    def restart_state(self) -> dict:
        return {"energy": [self.injected, self.escaped, self.from_shocks]}

    def restore_state(self, state: dict) -> None:
        self.injected, self.escaped, self.from_shocks = state["energy"]


EFFECT = CosmicRays
