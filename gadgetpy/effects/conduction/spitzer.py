"""The conductivity of a fully ionised plasma (Spitzer 1962), as Jubelgas, Springel &
Dolag (2004, MNRAS 351, 423; "JSD04", sec. 2) use it, in physical cgs units.

- Spitzer: kappa_sp = 1.31 n_e lambda_e k (k T / m_e)^(1/2) with the electron mean free
  path lambda_e n_e = 3^(3/2) (k T)^2 / (4 sqrt(pi) e^4 ln Lambda) (the seed's two
  formulae), i.e. kappa_sp = 0.96 k^(7/2) T^(5/2) / (m_e^(1/2) e^4 ln Lambda)
  = 1.84e-5 T^(5/2) / ln Lambda erg/s/cm/K;
- the Coulomb logarithm of hot cluster gas (Sarazin 1988, eq. 5.37, the one JSD04 use):
  ln Lambda = 37.8 + ln[(T / 1e8 K) (n_e / 1e-3 cm^-3)^(-1/2)], so that kappa grows as
  T^(5/2) up to the slow change of ln Lambda;
- saturation where the mean free path approaches the temperature scale length
  l_T = T / |grad T| (Cowie & McKee 1977; JSD04 eq. 9):
  kappa_eff = kappa / (1 + 4.2 lambda_e / l_T).

The gas is taken fully ionised primordial gas (hydrogen mass fraction 0.76): conduction
matters only in hot gas, and kappa ~ T^(5/2) makes it negligible in cold gas anyway.
"""

from __future__ import annotations

import math

import numpy as np
from astropy import constants as _c

from ...units import BOLTZMANN_CGS, ELECTRONS_PER_MP, MU_IONISED, PROTONMASS_CGS

ELECTRON_MASS_CGS = _c.m_e.cgs.value
ELECTRON_CHARGE_CGS = _c.e.esu.value
#: the saturation constant of JSD04 eq. 9
SATURATION = 4.2
#: kappa_sp T^(-5/2) ln Lambda: 1.31 3^(3/2) / (4 sqrt(pi)) k^(7/2) / (m_e^(1/2) e^4)
SPITZER_COEFFICIENT = (1.31 * 3.0**1.5 / (4.0 * math.sqrt(math.pi)) * BOLTZMANN_CGS**3.5
                       / (math.sqrt(ELECTRON_MASS_CGS) * ELECTRON_CHARGE_CGS**4))


def electron_density(rho_cgs):
    """n_e (cm^-3) of fully ionised primordial gas of density rho (g/cm^3)."""
    return np.asarray(rho_cgs) * (ELECTRONS_PER_MP / PROTONMASS_CGS)


def temperature(u_cgs, gamma: float):
    """T (K) of fully ionised gas with specific energy u (erg/g)."""
    return (gamma - 1.0) * MU_IONISED * PROTONMASS_CGS / BOLTZMANN_CGS * np.asarray(u_cgs)


def coulomb_logarithm(T, n_e):
    """ln Lambda = 37.8 + ln[(T / 1e8 K) (n_e / 1e-3 cm^-3)^(-1/2)] (Sarazin 1988)."""
    T = np.asarray(T, dtype=np.float64)
    n_e = np.asarray(n_e, dtype=np.float64)
    return 37.8 + np.log(T / 1.0e8) - 0.5 * np.log(n_e / 1.0e-3)


def spitzer_conductivity(T, n_e):
    """kappa_sp (erg/s/cm/K) at temperature T (K) and electron density n_e (cm^-3)."""
    T = np.asarray(T, dtype=np.float64)
    return SPITZER_COEFFICIENT * T**2.5 / coulomb_logarithm(T, n_e)


def electron_mean_free_path(T, n_e):
    """lambda_e (cm) = 3^(3/2) (k T)^2 / (4 sqrt(pi) n_e e^4 ln Lambda)."""
    T = np.asarray(T, dtype=np.float64)
    n_e = np.asarray(n_e, dtype=np.float64)
    kT = BOLTZMANN_CGS * T
    return (3.0**1.5 * kT * kT
            / (4.0 * math.sqrt(math.pi) * n_e * ELECTRON_CHARGE_CGS**4 * coulomb_logarithm(T, n_e)))


def saturation_factor(mean_free_path, gradient_over_value):
    """1 / (1 + 4.2 lambda_e / l_T): the reduction of the conductivity (JSD04 eq. 9), from
    ``gradient_over_value`` = 1 / l_T = |grad T| / T (0 where the gas is isothermal)."""
    return 1.0 / (1.0 + SATURATION * np.asarray(mean_free_path) * np.asarray(gradient_over_value))
