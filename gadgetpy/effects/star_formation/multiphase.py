"""The multiphase model of Springel & Hernquist (2003, MNRAS 339, 289: "SH03"), as
GADGET-4 implements it (``src/cooling_sfr/sfr_eos.cc``).

:data:`MODEL_PARAMETERS` are GADGET-4's keys of the model, with its names, units and
defaults. :class:`MultiphaseModel` derives at start-up, as GADGET-4's
``set_units_sfr`` and ``init_clouds``:

- u_SN from TempSupernova and u_4 from 10^4 K with the mean molecular weight of fully
  ionised gas, 4 / (8 - 5 (1 - X)); u_c from TempClouds with that of neutral gas,
  4 / (1 + 3 X); u = k T / ((gamma - 1) mu m_p);
- t_*^0 = MaxSfrTimescale in internal time units (UnitTime / h seconds);
- the threshold rho_th (CritPhysDensity = 0) where the effective equation of state
  meets gas at 10^4 K (SH03 eq. 23): with the hot phase at u_h = u_SN / A_0, the
  cold fraction there is x_th = (u_h - u_4) / (u_h - u_c) (u_eff = u_4), and the
  steady state y (1 - x)^2 = x (SH03 eq. 18) at rho_th gives

      rho_th = x_th / (1 - x_th)^2 (beta u_SN - (1 - beta) u_c) / (t_*^0 Lambda(u_h) / rho^2),

  with Lambda / rho^2 = (X / m_p)^2 |Lambda_net / n_H^2| evaluated without UV
  background and at z = 0 (GADGET-4 ``SetZeroIonization``), at 10^6 times the
  critical density in comoving runs and at 10^-23 h^2 g/cm^3 otherwise;
  CritPhysDensity > 0 sets it instead: rho_th = CritPhysDensity m_p / X in
  internal density units, i.e. n_H = CritPhysDensity h^2 cm^-3 physical;
- in comoving runs the second threshold, CritOverDensity times the mean baryon
  density Omega_b 3 H_0^2 / (8 pi G), on the comoving density;
- the density above which the effective equation of state is softer than
  rho^(4/3) (the run-away regime, GADGET-4's printout).

Its methods evaluate arrays of densities in physical cgs units through the numba
kernels of :mod:`.kernels` (the equations are in its docstring), with the cooling
rate of the :class:`~gadgetpy.effects.cooling.solver.CoolingModel` it holds, at
whatever redshift its owner has set. ``eos.txt`` and ``sfrrate.txt`` are GADGET-4's
files of ``integrate_sfr``, computed as GADGET-4 does (comoving runs at the UV
background of z = 0, other runs at the model's background, which is none unless
the run names one).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np

from ...config.param import Param
from ...errors import ParameterError
from ...io.fields import SEC_PER_YEAR, SOLAR_MASS
from ...io.safe_files import write_text_file
from ...units import BOLTZMANN_CGS, PROTONMASS_CGS
from ..cooling.solver import CoolingModel
from .kernels import (model_vector, runaway_density, sheet_columns, star_forming_particles,
                      state_particles)

PARSEC_CM = 3.085678e18  # GADGET-4's PARSEC

MODEL_PARAMETERS = [
    Param("MaxSfrTimescale", "float", 1.5, "t_*^0 of Springel & Hernquist (2003): the gas "
          "consumption time scale at the threshold density", unit="time", low=0.0,
          low_open=True, group="star_formation"),
    Param("FactorSN", "float", 0.1, "beta: the mass fraction of each stellar population "
          "in short-lived massive stars (> 8 Msun) that return it at once as supernovae",
          low=0.0, low_open=True, allowed=lambda v: v < 1.0, allowed_text="< 1",
          group="star_formation"),
    Param("FactorEVP", "float", 1000.0, "A_0: the efficiency of cloud evaporation by "
          "supernovae at the threshold density", low=0.0, low_open=True,
          group="star_formation"),
    Param("TempSupernova", "float", 1.0e8, "T_SN: the supernova 'temperature', u_SN of "
          "fully ionised gas", unit="K", low=0.0, low_open=True, group="star_formation"),
    Param("TempClouds", "float", 1000.0, "T_c: the temperature of the cold clouds, u_c of "
          "neutral gas", unit="K", low=0.0, low_open=True, group="star_formation"),
    Param("CritOverDensity", "float", 57.7, "comoving runs: star-forming gas must also "
          "exceed this many times the mean baryon density (comoving)", low=0.0,
          group="star_formation"),
    Param("CritPhysDensity", "float", 0.0, "the threshold hydrogen number density of star "
          "formation (0: derived, where the effective equation of state meets gas at "
          "10^4 K); GADGET-4 compares it in internal density units, so the physical "
          "threshold is n_H = CritPhysDensity h^2 cm^-3", unit="h^2 cm^-3", low=0.0,
          group="star_formation"),
]

T4 = 1.0e4  # K: the temperature of the gas the effective equation of state continues
EOS_STEP = 1.1      # eos.txt: rho_th ... 1000 rho_th in steps of 10%
SHEET_STEP = 1.02   # sfrrate.txt: rho_th ... 10^4 rho_th in steps of 2%


@dataclass(frozen=True)
class MultiphaseState:
    """The steady multiphase state at densities rho (arrays of one shape, cgs)."""

    x: np.ndarray       # cold cloud mass fraction
    u_eff: np.ndarray   # effective specific energy (1 - x) u_h + x u_c [erg/g]
    u_h: np.ndarray     # hot phase [erg/g]
    t_star: np.ndarray  # star formation time scale [s]
    A: np.ndarray       # cloud evaporation efficiency
    ne: np.ndarray      # n_e / n_H of the hot phase
    P_eff: np.ndarray   # effective pressure (gamma - 1) rho u_eff [erg/cm^3]


def _flat(*args):
    b = np.broadcast_arrays(*[np.asarray(a, dtype=np.float64) for a in args])
    return [np.ascontiguousarray(v).reshape(-1).copy() for v in b], b[0].shape


def _shaped(v, shape):
    return v.reshape(shape)[()] if shape == () else v.reshape(shape)


def _energy(T, mu, gamma):
    """Specific energy [erg/g] of gas at T [K] with mean molecular weight mu."""
    return BOLTZMANN_CGS * T / ((gamma - 1.0) * mu * PROTONMASS_CGS)


class MultiphaseModel:
    """SH03's multiphase model over a cooling model (see the module docstring).

    ``params`` holds :data:`MODEL_PARAMETERS` and ``ComovingIntegrationOn`` and
    ``OmegaBaryon`` (and ``where`` for messages); ``units`` is the run's
    :class:`~gadgetpy.units.Units`; ``cooling_model`` the
    :class:`~gadgetpy.effects.cooling.solver.CoolingModel` whose current UV background
    the per-particle methods use (its gamma and hydrogen mass fraction are the
    model's). Raises :class:`~gadgetpy.errors.ParameterError` for parameters without a
    multiphase regime. Attributes (physical cgs): ``u_sn``, ``u_c``, ``u4`` [erg/g],
    ``t_star0`` [s], ``rho_th`` [g/cm^3], ``nH_th`` [cm^-3], ``rho_th_internal``
    (GADGET-4's PhysDensThresh), ``x_th``, ``over_dens_thresh`` [g/cm^3, comoving;
    0 in other runs], ``derived`` (the threshold was derived).
    """

    def __init__(self, params, units, cooling_model: CoolingModel):
        where = getattr(params, "where", "parameters")
        self.cooling = cooling_model
        self.comoving = bool(params.ComovingIntegrationOn)
        self.gamma = gamma = float(cooling_model.gamma)
        self.hydrogen_massfrac = X = float(cooling_model.hydrogen_massfrac)
        h = units.hubble_param
        self.hubble_param = h
        self.rho_unit = units.physical_density_cgs      # internal density -> g/cm^3
        self.time_unit = units.physical_time_s          # internal time -> s
        self.u_unit = units.velocity_cm_s ** 2          # internal u -> erg/g
        self.G = units.G * units.length_cm ** 3 / (units.mass_g * units.time_s ** 2)

        mu_ionised = 4.0 / (8.0 - 5.0 * (1.0 - X))
        mu_neutral = 4.0 / (1.0 + 3.0 * X)
        self.mu_ionised = mu_ionised
        self.beta = float(params.FactorSN)
        self.A0 = float(params.FactorEVP)
        self.t_star0 = float(params.MaxSfrTimescale) * self.time_unit
        self.u_sn = _energy(float(params.TempSupernova), mu_ionised, gamma)
        self.u_c = _energy(float(params.TempClouds), mu_neutral, gamma)
        self.u4 = _energy(T4, mu_ionised, gamma)
        self._check(params, where)

        crit = 3.0 * units.hubble ** 2 / (8.0 * math.pi * units.G) * self.rho_unit
        self.over_dens_thresh = (float(params.CritOverDensity) * float(params.OmegaBaryon) * crit
                                 if self.comoving else 0.0)

        # GADGET-4 init_clouds: the threshold is derived without UV background, at z = 0
        self.cooling_zero = CoolingModel(None, comoving=cooling_model.comoving,
                                         hydrogen_massfrac=X, gamma=gamma,
                                         t_cmb0=cooling_model.t_cmb0, redshift=0.0)
        self.derived = float(params.CritPhysDensity) == 0.0
        if self.derived:
            rho_ref = 1.0e6 * (crit if self.comoving else 1.0e-29 * h * h)
            u_h = self.u_sn / self.A0
            lam = float(self.cooling_zero.net_rate(u_h, rho_ref))
            if not lam < 0.0:
                raise ParameterError(f"{where}: the hot phase at the threshold "
                                     f"(TempSupernova / FactorEVP) does not cool")
            nH = X * rho_ref / PROTONMASS_CGS
            coolrate = -nH * nH / rho_ref * lam / rho_ref
            self.x_th = (u_h - self.u4) / (u_h - self.u_c)
            self.rho_th = (self.x_th / (1.0 - self.x_th) ** 2 * self._feedback
                           / (self.t_star0 * coolrate))                          # SH03 eq. 23
        else:
            self.rho_th = float(params.CritPhysDensity) * PROTONMASS_CGS / X * h * h
        self.rho_th_internal = self.rho_th / self.rho_unit
        self.nH_th = X * self.rho_th / PROTONMASS_CGS
        self.q = model_vector(self.rho_th, self.t_star0, self.A0, self.beta, self.u_sn,
                              self.u_c, gamma)
        if not self.derived:
            self.x_th = float(self.state(self.rho_th, cooling=self.cooling_zero).x)
        self._runaway = None

    # --- set-up -------------------------------------------------------------------------
    @property
    def _feedback(self):
        """beta u_SN - (1 - beta) u_c: the net energy per unit mass of clouds consumed."""
        return self.beta * self.u_sn - (1.0 - self.beta) * self.u_c

    def _check(self, params, where):
        if not self._feedback > 0.0:
            raise ParameterError(
                f"{where}: FactorSN = {params.FactorSN:g} with TempSupernova = "
                f"{params.TempSupernova:g} K and TempClouds = {params.TempClouds:g} K: "
                "the supernovae must return more energy than the stars take out of the "
                "clouds (beta u_SN > (1 - beta) u_c)")
        if not self.u_c < self.u4:
            raise ParameterError(
                f"{where}: TempClouds = {params.TempClouds:g} K makes the clouds no colder "
                "than gas at 10^4 K (u_c >= u_4): there is no multiphase regime")
        if float(params.CritPhysDensity) == 0.0 and not self.u_sn / self.A0 > self.u4:
            raise ParameterError(
                f"{where}: TempSupernova / FactorEVP = "
                f"{params.TempSupernova / params.FactorEVP:g} K must exceed 10^4 K to derive "
                "the threshold (CritPhysDensity = 0): the hot phase at the threshold must "
                "be hotter than the gas at 10^4 K it continues")

    def _eos_cooling(self) -> CoolingModel:
        """The cooling model of eos.txt and sfrrate.txt (GADGET-4 integrate_sfr: the UV
        background of z = 0 in comoving runs; other runs have the model's own)."""
        if not self.comoving:
            return self.cooling
        at_z0 = copy.copy(self.cooling)
        at_z0.set_redshift(0.0)
        return at_z0

    # --- the state at a density ------------------------------------------------------------
    def star_forming(self, rho, a: float = 1.0):
        """Mask of the densities rho [g/cm^3, physical] above the threshold (and, in
        comoving runs at scale factor a, above the overdensity threshold)."""
        rho = np.asarray(rho, dtype=np.float64)
        ok = rho >= self.rho_th
        if self.comoving:
            ok &= rho * a ** 3 >= self.over_dens_thresh
        return ok

    def state(self, rho, ne=None, cooling: CoolingModel | None = None) -> MultiphaseState:
        """The steady multiphase state at densities rho >= rho_th [g/cm^3] (ne: guesses
        of n_e / n_H; the cooling model's current background unless ``cooling``)."""
        cm = self.cooling if cooling is None else cooling
        (rho_, ne_), shape = _flat(rho, 1.0 if ne is None else ne)
        out = [np.empty(rho_.size) for _ in range(6)]
        state_particles(rho_, ne_, self.q, cm.table, cm.par, *out)
        x, u_eff, u_h, t_star, A, ne_o = (_shaped(v, shape) for v in out)
        P = (self.gamma - 1.0) * _shaped(rho_, shape) * u_eff
        return MultiphaseState(x, u_eff, u_h, t_star, A, ne_o, P)

    def cold_fraction(self, rho, ne=None):
        """x: the mass fraction of cold clouds at rho [g/cm^3]."""
        return self.state(rho, ne).x

    def effective_energy(self, rho, ne=None):
        """u_eff [erg/g] of the effective equation of state at rho [g/cm^3]."""
        return self.state(rho, ne).u_eff

    def effective_pressure(self, rho, ne=None):
        """P_eff = (gamma - 1) rho u_eff [erg/cm^3] at rho [g/cm^3]."""
        return self.state(rho, ne).P_eff

    def effective_temperature(self, rho, ne=None, cooling=None):
        """T_eff = mu P_eff / (k rho) [K] (SH03), mu that of fully ionised gas as u_4's."""
        u = self.state(rho, ne, cooling).u_eff
        return (self.gamma - 1.0) * self.mu_ionised * PROTONMASS_CGS * u / BOLTZMANN_CGS

    def star_formation_rate(self, rho, mass, dt=0.0, ne=None):
        """(1 - beta) x m / max(t_*, dt) (GADGET-4's rate of a star-forming particle that
        sits on the effective equation of state), in the unit of ``mass`` per second;
        dt [s] the particle's step."""
        s = self.state(rho, ne)
        return (1.0 - self.beta) * s.x * np.asarray(mass) / np.maximum(s.t_star, dt)

    def update(self, u, rho, dt, mass, ne=None, u_min: float = 0.0):
        """GADGET-4's step of star-forming particles (kernels.star_forming_update):
        u [erg/g], rho [g/cm^3], dt [s], mass (any unit) -> (u_new [erg/g], ne (n_e / n_H
        of the hot phase), sfr [mass unit / s], x); u_min [erg/g] the floor."""
        (u_, rho_, dt_, m_, ne_), shape = _flat(u, rho, dt, mass, 1.0 if ne is None else ne)
        out = [np.empty(u_.size) for _ in range(4)]
        cm = self.cooling
        star_forming_particles(u_, rho_, dt_, m_, ne_, float(u_min), self.q, cm.table, cm.par,
                               *out)
        return tuple(_shaped(v, shape) for v in out)

    # --- start-up numbers ----------------------------------------------------------------
    @property
    def rho_runaway(self) -> float:
        """Density [g/cm^3] above which the effective equation of state is softer than
        rho^(4/3) (GADGET-4's "run-away sets in"), without UV background as rho_th."""
        if self._runaway is None:
            cz = self.cooling_zero
            self._runaway = float(runaway_density(self.q, cz.table, cz.par))
        return self._runaway

    def summary(self) -> dict:
        """The numbers of the start-up printout: the threshold (n_H [cm^-3, physical],
        n_H / h^2 (GADGET-4's printed unit), rho [g/cm^3], internal units), x at the
        threshold, T_eff there (on the equation of state without UV background, as the
        threshold), the run-away density, and the comoving overdensity threshold."""
        T_eff = float(self.effective_temperature(self.rho_th, cooling=self.cooling_zero))
        h2 = self.hubble_param ** 2
        return {"derived": self.derived, "nH_th": float(self.nH_th),
                "nH_th_h2": float(self.nH_th / h2), "rho_th": float(self.rho_th),
                "rho_th_internal": float(self.rho_th_internal), "x_th": float(self.x_th),
                "T_eff_th": T_eff, "rho_runaway": self.rho_runaway,
                "over_dens_thresh": float(self.over_dens_thresh)}

    def summary_lines(self) -> list:
        """:meth:`summary` as the lines a run prints."""
        s = self.summary()
        how = "derived" if s["derived"] else "CritPhysDensity"
        return [f"star formation threshold ({how}): n_H = {s['nH_th']:.4g} cm^-3 "
                f"({s['nH_th_h2']:.4g} h^2 cm^-3), rho = {s['rho_th']:.4g} g/cm^3 "
                f"({s['rho_th_internal']:.4g} internal)",
                f"cold gas fraction at the threshold x_th = {s['x_th']:.4g}, effective "
                f"temperature there {s['T_eff_th']:.4g} K",
                f"run-away star formation above rho = {s['rho_runaway']:.4g} g/cm^3 "
                f"({s['rho_runaway'] / s['rho_th']:.4g} rho_th)"]

    # --- GADGET-4's eos.txt and sfrrate.txt ----------------------------------------------------
    def _densities(self, factor, span):
        """GADGET-4's loop rho = rho_th, rho *= factor while rho <= span rho_th, in
        internal units."""
        out = []
        rho = self.rho_th_internal
        while rho <= span * self.rho_th_internal:
            out.append(rho)
            rho *= factor
        return np.array(out)

    def eos_table(self) -> np.ndarray:
        """eos.txt's columns: rho and P_eff in internal units (physical, h-scaled: rho
        UnitDensity h^2 g/cm^3), from rho_th to 1000 rho_th in steps of 10%."""
        rho = self._densities(EOS_STEP, 1000.0)
        P = self.state(rho * self.rho_unit, cooling=self._eos_cooling()).P_eff
        return np.column_stack([rho, P / (self.rho_unit * self.u_unit)])

    def sfrrate_table(self, dz: float | None = None) -> np.ndarray:
        """sfrrate.txt's columns, one row per mid-plane density of a self-gravitating
        sheet on the effective equation of state (kernels.sheet_column), rho_0 = rho_th
        ... 10^4 rho_th in steps of 2%: rho_0 (internal units), Sigma_gas [Msun/pc^2],
        Sigma_SFR [Msun/yr/kpc^2], Sigma_gas of the gas below rho_th [Msun/pc^2].

        dz [cm] is the Euler step, by default GADGET-4's 0.001 in its default length
        unit, 1 pc/h (GADGET-4 takes 0.001 internal length units, and writes Sigma_SFR
        per internal length unit squared, which are these for kpc/h)."""
        rho0 = self._densities(SHEET_STEP, 1.0e4)
        if dz is None:
            dz = 1.0e-3 * 1.0e3 * PARSEC_CM / self.hubble_param
        cm = self._eos_cooling()
        out = np.empty((rho0.size, 3))
        sheet_columns(rho0 * self.rho_unit, self.q, cm.table, cm.par, self.u4, self.G,
                      float(dz), out)
        per_pc2 = PARSEC_CM ** 2 / SOLAR_MASS
        per_kpc2_yr = (1.0e3 * PARSEC_CM) ** 2 * SEC_PER_YEAR / SOLAR_MASS
        return np.column_stack([rho0, out[:, 0] * per_pc2, out[:, 1] * per_kpc2_yr,
                                out[:, 2] * per_pc2])

    def write_eos(self, path) -> None:
        """GADGET-4's eos.txt: lines "rho P_eff" (%g, internal units), rho_th to 1000 rho_th."""
        rows = self.eos_table()
        write_text_file(path, "".join(f"{r:g} {p:g}\n" for r, p in rows))

    def write_sfrrate(self, path, dz: float | None = None) -> None:
        """GADGET-4's sfrrate.txt: lines "rho_0 Sigma_gas Sigma_SFR Sigma_gas(< rho_th)"
        (%g) of :meth:`sfrrate_table`."""
        rows = self.sfrrate_table(dz)
        write_text_file(path, "".join(" ".join(f"{v:g}" for v in row) + "\n" for row in rows))
