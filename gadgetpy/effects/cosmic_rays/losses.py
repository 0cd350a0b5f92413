"""The losses of a cosmic-ray population (EPJS07 sec. 4), as rates of change of its
energy and number density, in physical cgs units.

- Coulomb losses (EPJS07 sec. 4.2, the Bethe-Bloch loss of a proton of momentum p,
  velocity beta c, in a fully ionised plasma; Mannheim & Schlickeiser 1994):

      -dE/dt = 4 pi e^4 n_e / (m_e c beta) [ln(2 m_e c^2 beta p / (hbar omega_pl)) - beta^2/2],

  omega_pl = sqrt(4 pi e^2 n_e / m_e). The energy lost heats the thermal gas; protons
  at the cut q lose momentum at dp/dt = (dE/dt) / (m_p c^2 beta) and leave the
  population to the thermal pool, so dn/dt = -f(q) |dp/dt|(q).
- Hadronic losses (EPJS07 sec. 4.3): a proton above the pion-production threshold
  p_th = 0.83 m_p c collides with a target nucleon at the rate n_N sigma_pp c
  (sigma_pp = 32 mbarn, n_N = rho / m_p) and leaves the population with all its
  kinetic energy (catastrophic losses); a fraction of that energy (the secondary
  electrons', ``CRHadronicHeatingFraction``, 1/6) heats the thermal gas, the rest
  leaves as gamma rays and neutrinos.

Integrals over the spectrum that have no closed form are tabulated in ln q at start-up.
"""

from __future__ import annotations

import math

import numpy as np
from astropy import constants as _c
from scipy.integrate import cumulative_trapezoid

from ...units import PROTONMASS_CGS
from .spectrum import Q_MAX, Q_MIN, Spectrum

ELECTRON_MASS = _c.m_e.cgs.value
ELECTRON_CHARGE = _c.e.esu.value
HBAR = _c.hbar.cgs.value
LIGHT_SPEED = _c.c.cgs.value
SIGMA_PP = 32.0e-27  # cm^2, 32 mbarn
P_THRESHOLD = 0.83  # m_p c
MP_C2 = PROTONMASS_CGS * LIGHT_SPEED**2


def velocity(p):
    """beta of a proton of momentum p (units of m_p c)."""
    p = np.asarray(p, dtype=np.float64)
    return p / np.sqrt(1.0 + p * p)


def coulomb_loss(p, n_e):
    """-dE/dt (erg/s, > 0) of one proton of momentum p by Coulomb interactions."""
    p = np.asarray(p, dtype=np.float64)
    b = velocity(p)
    return (4.0 * math.pi * ELECTRON_CHARGE**4 * np.asarray(n_e) / (ELECTRON_MASS * LIGHT_SPEED * b)
            * (_coulomb_log0(n_e) + np.log(b * p) - 0.5 * b * b))


def _coulomb_log0(n_e):
    """ln(2 m_e c^2 / (hbar omega_pl))."""
    omega_pl = np.sqrt(4.0 * math.pi * ELECTRON_CHARGE**2 * np.asarray(n_e) / ELECTRON_MASS)
    return np.log(2.0 * ELECTRON_MASS * LIGHT_SPEED**2 / (HBAR * omega_pl))


class Losses:
    """Loss rates of populations of slope ``spectrum.alpha``."""

    def __init__(self, spectrum: Spectrum):
        self.spectrum = spectrum
        al = spectrum.alpha
        # int_q^inf p^-alpha / beta dp and int_q^inf p^-alpha (ln(beta p) - beta^2/2) / beta dp,
        # from the top of a fine grid in ln p down (the tail above 1e9 is below 1e-13)
        lnp = np.linspace(np.log(Q_MIN), np.log(1.0e9), 20001)
        p = np.exp(lnp)
        b = velocity(p)
        g1 = p ** (-al) / b * p  # d p = p d ln p
        g2 = p ** (-al) * (np.log(b * p) - 0.5 * b * b) / b * p
        self._lnq = lnp
        self._i1 = -cumulative_trapezoid(g1[::-1], lnp[::-1], initial=0.0)[::-1]
        self._i2 = -cumulative_trapezoid(g2[::-1], lnp[::-1], initial=0.0)[::-1]

    def _integrals(self, q):
        lnq = np.log(np.clip(np.asarray(q, dtype=np.float64), Q_MIN, Q_MAX))
        return np.interp(lnq, self._lnq, self._i1), np.interp(lnq, self._lnq, self._i2)

    def coulomb_rates(self, q, n_e):
        """(d ln eps/dt, d ln n/dt) [1/s] of Coulomb losses of a population cut at q."""
        s = self.spectrum
        i1, i2 = self._integrals(q)
        # eps-dot = -int f(p) |dE/dt| dp; eps = C m_p c^2 E(q)
        k = 4.0 * math.pi * ELECTRON_CHARGE**4 * np.asarray(n_e) / (ELECTRON_MASS * LIGHT_SPEED)
        energy_rate = -k * (_coulomb_log0(n_e) * i1 + i2) / (MP_C2 * s.energy(1.0, q))
        # n-dot = -f(q) |dp/dt|(q), n = C q^(1-alpha) / (alpha - 1)
        pdot = coulomb_loss(q, n_e) / (MP_C2 * velocity(q))
        number_rate = -(s.alpha - 1.0) * pdot / np.asarray(q)
        return energy_rate, number_rate

    def hadronic_rates(self, q, n_nucleon):
        """(d ln eps/dt, d ln n/dt) [1/s] of hadronic losses of a population cut at q."""
        s = self.spectrum
        q = np.asarray(q, dtype=np.float64)
        gamma = np.asarray(n_nucleon) * SIGMA_PP * LIGHT_SPEED
        above = np.maximum(q, P_THRESHOLD)
        return (-gamma * s.energy(1.0, above) / s.energy(1.0, q),
                -gamma * (above / q) ** (1.0 - s.alpha))
