"""The seed's isolated rotating halo ("a wind in a 10^10 Msun/h halo"; Springel &
Hernquist 2003): dark matter and gas in one NFW profile, rotating with spin
parameter lambda, in equilibrium; cooling, star formation and winds then build a disk.

The seed's halo: M_tot = 10^10 h^-1 Msun, R_vir = 35 h^-1 kpc, c = 15, lambda = 0.1,
f_gas = 10 %, v_esc ~ 130 km/s. R_vir is R200 (mean density 200 rho_crit at z = 0: 35.0
h^-1 kpc for 10^10 h^-1 Msun); HaloM200 = 10^12 gives the seed's 10^12 Msun/h halo
(R200 = 163 h^-1 kpc). The choices the seed leaves open, made here:

- Profile: NFW (Navarro, Frenk & White 1997) of concentration c truncated at R200, mass
  M200 in all; dark matter (type 1) holds 1 - f_gas of it, gas (type 0) f_gas, both with
  the same profile (sampled independently).
- Spin: the Peebles parameter lambda = J |E|^(1/2) / (G M^(5/2)), with the halo's energy
  E = -f_c G M200^2 / (2 R200) (Mo, Mao & White 1998, eq. 23; the model's E = W / 2
  exactly, as it is in virial equilibrium with no surface pressure), so
  J = lambda sqrt(2 / f_c) M200 V200 R200. Dark matter and gas carry the same specific
  angular momentum.
- Angular-momentum distribution: every spherical shell rotates rigidly about z,
  v_phi(r, theta) = s w(r) sin(theta), with w the shell's velocity dispersion sigma(r), or
  its circular speed where that is lower (the cusp inside 0.19 r_s, where the isotropic
  sigma of an NFW halo exceeds v_c), and one factor s for the whole halo, fixed by J
  (s = 0.86 for the seed's halo; s >= 1, more spin than the isotropic dispersions can
  carry, is refused). A shell's mean specific angular momentum, (2/3) s w(r) r, grows
  about as r (Bullock et al. 2001 find j(r) ~ r^1.1).
- Dark-matter velocities: the spherical isotropic Jeans equation (Binney & Tremaine
  2008) in the potential of dark matter and gas, sigma^2(r) = (1/rho) int_r^R200 rho G
  M / r'^2 dr'; the rotation is carved out of the azimuthal motion, v_phi = s w sin theta
  + N(0, sigma_phi) with sigma_phi^2 = sigma^2 - (s w sin theta)^2, v_R, v_z ~ N(0, sigma):
  the second moments, and so the Jeans equations and the virial ratio, stay those of
  the isotropic halo. The Gaussians are not cut at the escape speed (1 % of the dark
  matter, the Gaussians' tail, starts unbound; cutting it would lower the kinetic energy
  below the Jeans value).
- Gas: in hydrostatic equilibrium (not at a single virial temperature), rotating with
  the mean v_phi of the dark matter; its pressure solves the shell-averaged equation
  dP/dr = -rho G M(r) / r^2 + rho (2/3) s^2 w^2 / r (the centrifugal term averaged
  over the shell, <sin^2 theta> = 2/3), P(R200) = 0; u = P / ((gamma - 1) rho). So the
  gas is in radial balance on every shell on average, but not at every polar angle (a
  spherical gas cannot rotate in exact equilibrium).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import cumulative_trapezoid

from ..config.param import Param
from ..errors import ParameterError
from ..io.fields import SOLAR_MASS
from ..particles import Particles
from ..units import Units
from . import spheroids as sph

PARAMETERS = [
    Param("HaloM200", "float", 1.0e10, "mass M200 of the halo (dark matter and gas) inside "
          "R200, where the mean density is 200 rho_crit", unit="Msun/h", low=0.0,
          low_open=True, group="ics"),
    Param("HaloConcentration", "float", 15.0, "NFW concentration c = R200 / r_s", low=1.0,
          group="ics"),
    Param("HaloSpinParameter", "float", 0.1, "Peebles spin lambda = J |E|^(1/2) / (G "
          "M^(5/2)) of dark matter and gas", low=0.0, high=0.5, group="ics"),
    Param("HaloGasFraction", "float", 0.1, "the gas's share of M200", low=0.0,
          allowed=lambda v: v < 1.0, allowed_text="< 1", group="ics"),
    Param("NumHaloParticles", "int", 20000, "dark-matter particles (type 1)", low=1,
          group="ics"),
    Param("NumGasParticles", "int", 20000, "gas particles (type 0)", low=0, group="ics"),
    Param("Seed", "int", 42, "random seed", low=0, group="ics"),
]


class RotatingHalo:
    """The model in internal units: radii in r_s on ``x``, sigma^2 and the gas's P/rho."""

    def __init__(self, m200, c, spin, G, units, gas_fraction=0.0, where="parameters"):
        self.m200, self.c, self.spin, self.G = m200, c, spin, G
        self.gas_fraction = gas_fraction
        self.v200, self.r200 = sph.halo_from_m200(m200, units)
        self.rs = self.r200 / c
        x = np.geomspace(1e-5, c, 4000)
        self.x = x
        mass = self.enclosed_mass(x * self.rs)
        rho = 1.0 / (x * (1.0 + x) ** 2)  # the shape suffices: sigma^2 is a ratio
        self.sigma2 = sph.jeans_dispersion(x * self.rs, rho, mass, G)
        # the shells' equatorial speed per unit s: the dispersion, or the circular speed
        # where that is lower (the cusp, x < 0.01, where the isotropic sigma exceeds v_c)
        self.w = np.minimum(np.sqrt(self.sigma2), np.sqrt(G * mass / (x * self.rs)))
        # J = (2/3) s int rho w r dV for both components together (see the docstring)
        dv = 4.0 * math.pi * (x * self.rs) ** 3 * rho  # rho r^2 dr / dln r, unnormalised
        norm = self.m200 / np.trapezoid(dv, np.log(x))
        j_unit = (2.0 / 3.0) * norm * np.trapezoid(dv * self.w * x * self.rs, np.log(x))
        self.j_target = sph.peebles_angular_momentum(spin, m200, self.v200, self.r200, c)
        self.s = self.j_target / j_unit
        if self.s >= 1.0:
            raise ParameterError(f"{where}: HaloSpinParameter = {spin:g} needs the shells "
                                 f"to rotate at {self.s:.2f} times their velocity dispersion; "
                                 "an isotropic halo allows < 1")
        # the gas's P / rho: sigma^2 less the shell-averaged centrifugal support
        lnx = np.log(x)
        cent = rho * self.w**2  # rho w^2 / r times dr / dln r = r
        outer = cumulative_trapezoid(cent[::-1], -lnx[::-1], initial=0.0)[::-1] / rho
        self.gas_p_over_rho = self.sigma2 - (2.0 / 3.0) * self.s**2 * outer
        if gas_fraction > 0 and np.any(self.gas_p_over_rho[:-1] <= 0.0):
            raise ParameterError(f"{where}: HaloSpinParameter = {spin:g} spins the gas "
                                 "faster than its pressure allows")  # pragma: no cover

    def enclosed_mass(self, r):
        """M(<r) of dark matter and gas, M200 m(r/r_s) / m(c), constant beyond R200."""
        x = np.minimum(np.asarray(r, dtype=np.float64) / self.rs, self.c)
        return self.m200 * sph.nfw_mass_profile(x) / sph.nfw_mass_profile(self.c)

    def dispersion2(self, r):
        return np.interp(np.log(np.maximum(r / self.rs, self.x[0])), np.log(self.x),
                         self.sigma2)

    def rotation(self, r):
        """The equatorial rotation speed s w(r) of the shell of radius r."""
        return self.s * np.interp(np.log(np.maximum(r / self.rs, self.x[0])), np.log(self.x),
                                  self.w)

    def gas_p_rho(self, r):
        return np.interp(np.log(np.maximum(r / self.rs, self.x[0])), np.log(self.x),
                         self.gas_p_over_rho)

    def escape_speed_centre(self):
        """sqrt(2 |Phi(0)|) of the truncated halo (Phi = 0 at infinity)."""
        r = self.x * self.rs
        return float(sph.escape_speed(r, self.enclosed_mass(r), self.G)[0])


def halo_model(params) -> RotatingHalo:
    units = Units.from_params(params)
    m200 = params.HaloM200 * SOLAR_MASS / params.UnitMass_in_g  # Msun/h -> internal
    return RotatingHalo(m200, params.HaloConcentration, params.HaloSpinParameter, units.G,
                        units, params.HaloGasFraction, params.where)


def _sample(rng, halo, n, dark):
    """Positions and velocities of ``n`` particles: dark matter (random motions) or gas."""
    r = sph.nfw_radii(rng, n, halo.rs, halo.c)
    pos = r[:, None] * sph.isotropic_directions(rng, n)
    R = np.hypot(pos[:, 0], pos[:, 1])
    sin_theta = R / np.maximum(r, 1e-300)
    sigma = np.sqrt(halo.dispersion2(r))
    vphi = halo.rotation(r) * sin_theta
    vR = np.zeros(n)
    vz = np.zeros(n)
    if dark:
        vR = rng.standard_normal(n) * sigma
        vz = rng.standard_normal(n) * sigma
        vphi = vphi + rng.standard_normal(n) * np.sqrt(np.maximum(sigma**2 - vphi**2, 0.0))
    phi = np.arctan2(pos[:, 1], pos[:, 0])
    c, s = np.cos(phi), np.sin(phi)
    vel = np.column_stack([vR * c - vphi * s, vR * s + vphi * c, vz])
    return pos, vel, r


def generate(params):
    if params.Periodic or params.ComovingIntegrationOn:
        raise ParameterError(f"{params.where}: ICGenerator rotating_halo is an isolated halo "
                             "(Periodic: false, ComovingIntegrationOn: 0)")
    fgas = params.HaloGasFraction
    if fgas > 0 and params.NumGasParticles == 0:
        raise ParameterError(f"{params.where}: HaloGasFraction = {fgas:g} needs "
                             "NumGasParticles > 0")
    halo = halo_model(params)
    rng = np.random.default_rng(params.Seed)
    ndm = params.NumHaloParticles
    pos, vel, _ = _sample(rng, halo, ndm, dark=True)
    vel -= vel.mean(axis=0)
    kinds = [(1, pos, vel, (1.0 - fgas) * halo.m200 / ndm)]
    u = np.zeros(0)
    if fgas > 0:
        ngas = params.NumGasParticles
        gpos, gvel, r = _sample(rng, halo, ngas, dark=False)
        kinds.insert(0, (0, gpos, gvel, fgas * halo.m200 / ngas))
        u = halo.gas_p_rho(r) / (params.AdiabaticIndex - 1.0)
    ptype = np.concatenate([np.full(len(p), t, np.int8) for t, p, _, _ in kinds])
    parts = Particles(ptype, np.concatenate([p for _, p, _, _ in kinds]),
                      np.concatenate([v for _, _, v, _ in kinds]),
                      np.concatenate([np.full(len(p), m) for _, p, _, m in kinds]),
                      np.arange(1, ptype.size + 1))
    return parts, u, {"Time": params.TimeBegin, "BoxSize": 0.0}


def particle_counts(params):
    """(gas, dark matter) particle numbers."""
    return int(params.NumGasParticles), int(params.NumHaloParticles)
