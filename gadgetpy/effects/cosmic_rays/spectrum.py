"""The cosmic-ray population of a gas particle: a power law in momentum (Enßlin,
Pfrommer, Springel & Jubelgas 2007, "EPJS07", sec. 2; the seed's formalism),

    f(p) = C p^(-alpha) theta(p - q),

p the proton momentum in units of m_p c, C the normalisation (number per unit volume and
unit p), q the low-momentum cut and alpha the slope (2 < alpha < 3, fixed per run, as
Jubelgas et al. 2008 do). With x = 1 / (1 + q^2) and the incomplete beta function
B_x(a, b) = int_0^x t^(a-1) (1 - t)^(b-1) dt (scipy's betainc times beta):

- number density n = C q^(1 - alpha) / (alpha - 1);
- kinetic energy density eps = C m_p c^2 / (alpha - 1)
  [ (1/2) B_x((alpha - 2)/2, (3 - alpha)/2) + q^(1 - alpha) (sqrt(1 + q^2) - 1) ]
  (EPJS07 eq. 7; int_q^inf f(p) (sqrt(1 + p^2) - 1) m_p c^2 dp by parts);
- pressure P = C m_p c^2 / 6 B_x((alpha - 2)/2, (3 - alpha)/2)  (EPJS07 eq. 8);
- adiabatic index gamma_CR = d ln P / d ln rho along an adiabat,
  (alpha + 2)/3 - (2/3) q^(3 - alpha) / (sqrt(1 + q^2) B_x): 4/3 for q >> 1 (a
  relativistic gas), larger for small q (1.49 at q = 0.01 for alpha = 2.5).

Under adiabatic compression every momentum scales as rho^(1/3) and the number density
as rho, so q ~ rho^(1/3) and C ~ rho^((alpha + 2)/3) (EPJS07 eqs. 11-12): the adiabatic
invariants C0 = C rho^(-(alpha + 2)/3) and q0 = q rho^(-1/3) are what a particle
carries (GADGET-3's CR_C0 and CR_q0), and P ~ rho^(4/3) where q >> 1. A change of the
energy and number of the population (losses, injection) gives a new (C, q) by
inverting eps/n, a function of q alone (EPJS07 sec. 3.1), from a table in ln q.
"""

from __future__ import annotations

import numpy as np
from scipy.special import beta as _beta
from scipy.special import betainc

#: the range of the table of eps / n (q in units of m_p c)
Q_MIN, Q_MAX = 1.0e-4, 1.0e7


class Spectrum:
    """The spectral functions of a power law of slope ``alpha`` (2 < alpha < 3), per unit
    normalisation C and in units of m_p c^2 (energies) and m_p c (momenta)."""

    def __init__(self, alpha: float):
        if not 2.0 < alpha < 3.0:
            raise ValueError(f"the cosmic-ray slope alpha = {alpha:g} must lie in (2, 3)")
        self.alpha = float(alpha)
        self.a = 0.5 * (alpha - 2.0)
        self.b = 0.5 * (3.0 - alpha)
        self._beta_ab = float(_beta(self.a, self.b))
        lnq = np.linspace(np.log(Q_MIN), np.log(Q_MAX), 4001)
        q = np.exp(lnq)
        self._table_lnq = lnq
        self._table_lnratio = np.log(self.energy(1.0, q) / self.number(1.0, q))

    def incomplete_beta(self, q):
        """B_x((alpha - 2)/2, (3 - alpha)/2) at x = 1 / (1 + q^2)."""
        q = np.asarray(q, dtype=np.float64)
        return betainc(self.a, self.b, 1.0 / (1.0 + q * q)) * self._beta_ab

    def number(self, C, q):
        q = np.asarray(q, dtype=np.float64)
        return np.asarray(C) * q ** (1.0 - self.alpha) / (self.alpha - 1.0)

    def energy(self, C, q):
        """Kinetic energy density in units of m_p c^2 (times the units of C)."""
        q = np.asarray(q, dtype=np.float64)
        al = self.alpha
        return np.asarray(C) / (al - 1.0) * (0.5 * self.incomplete_beta(q)
                                             + q ** (1.0 - al) * (np.sqrt(1.0 + q * q) - 1.0))

    def pressure(self, C, q):
        """Pressure in units of m_p c^2 (times the units of C)."""
        return np.asarray(C) / 6.0 * self.incomplete_beta(q)

    def adiabatic_index(self, q):
        q = np.asarray(q, dtype=np.float64)
        al = self.alpha
        return (al + 2.0) / 3.0 - (2.0 / 3.0) * q ** (3.0 - al) / (
            np.sqrt(1.0 + q * q) * self.incomplete_beta(q))

    def cut_for(self, energy_per_particle):
        """The cut q whose population has the mean kinetic energy ``energy_per_particle``
        (eps / n, units of m_p c^2), inverting the table (clipped to its range)."""
        lnr = np.log(np.maximum(np.asarray(energy_per_particle, dtype=np.float64), 1e-300))
        return np.exp(np.interp(lnr, self._table_lnratio, self._table_lnq))

    def from_number_and_energy(self, n, eps):
        """(C, q) of the population with number density ``n`` and energy density ``eps``
        (units of m_p c^2), its energy exactly; C = 0, q = Q_MAX where there is none."""
        n = np.asarray(n, dtype=np.float64)
        eps = np.asarray(eps, dtype=np.float64)
        some = (n > 0) & (eps > 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            q = np.where(some, self.cut_for(np.where(some, eps / np.where(some, n, 1.0), 1.0)),
                         Q_MAX)
        # C from the energy, so that the energy is exact (the table's inversion leaves q,
        # and so the number, uncertain at the 1e-7 level)
        C = np.where(some, eps / self.energy(1.0, q), 0.0)
        return C, q
