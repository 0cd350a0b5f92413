"""Internal units (GADGET's: from UnitLength_in_cm, UnitMass_in_g, UnitVelocity_in_cm_per_s).

Physical constants come from astropy (CODATA 2018).
"""

from __future__ import annotations

from dataclasses import dataclass

from astropy import constants as _c

G_CGS = _c.G.cgs.value
BOLTZMANN_CGS = _c.k_B.cgs.value
PROTONMASS_CGS = _c.m_p.cgs.value
HUBBLE_CGS = 1.0e7 / 3.085678e24  # 100 km/s/Mpc in 1/s (h = 1), GADGET's HUBBLE
HYDROGEN_MASSFRAC = 0.76  # X, GADGET's HYDROGEN_MASSFRAC
#: mean molecular weight of fully ionised primordial gas
MU_IONISED = 4.0 / (8.0 - 5.0 * (1.0 - HYDROGEN_MASSFRAC))
#: free electrons of fully ionised primordial gas per proton mass of gas
#: (n_e = rho ELECTRONS_PER_MP / m_p)
ELECTRONS_PER_MP = HYDROGEN_MASSFRAC + 0.5 * (1.0 - HYDROGEN_MASSFRAC)


@dataclass(frozen=True)
class Units:
    length_cm: float
    mass_g: float
    velocity_cm_s: float
    gravity_constant_internal: float = 0.0  # GravityConstantInternal (0: from the units)
    hubble_param: float = 1.0

    @classmethod
    def from_params(cls, params) -> "Units":
        return cls(params.UnitLength_in_cm, params.UnitMass_in_g,
                   params.UnitVelocity_in_cm_per_s, params.GravityConstantInternal,
                   params.HubbleParam)

    @property
    def time_s(self) -> float:
        return self.length_cm / self.velocity_cm_s

    @property
    def energy_cgs(self) -> float:
        return self.mass_g * self.velocity_cm_s**2

    @property
    def density_cgs(self) -> float:
        return self.mass_g / self.length_cm**3

    # One internal unit of a physical quantity in cgs with GADGET's h included (lengths,
    # masses and times carry h^-1: kpc/h, 1e10 Msun/h, (kpc/h)/(km/s)), as the rates of
    # cooling, star formation, conduction and cosmic rays need it, also in runs that
    # are not comoving (GADGET-4's convention).
    @property
    def physical_density_cgs(self) -> float:
        """g/cm^3 of one internal (physical) density unit: density_cgs h^2."""
        h = self.hubble_param
        return self.density_cgs * h * h

    @property
    def physical_time_s(self) -> float:
        """Seconds of one internal time unit: time_s / h."""
        return self.time_s / self.hubble_param

    @property
    def physical_length_cm(self) -> float:
        """Centimetres of one internal (physical) length unit: length_cm / h."""
        return self.length_cm / self.hubble_param

    @property
    def G(self) -> float:
        """Gravitational constant in internal units."""
        if self.gravity_constant_internal > 0:
            return self.gravity_constant_internal
        return G_CGS * self.mass_g * self.time_s**2 / self.length_cm**3

    @property
    def hubble(self) -> float:
        """H0 / h in internal units (GADGET's All.Hubble)."""
        return HUBBLE_CGS * self.time_s

    def internal_energy_from_temperature(self, temperature: float, gamma: float) -> float:
        """Specific internal energy of primordial gas at ``temperature`` (K).

        As GADGET-4's InitGasTemp: fully ionised above 1e4 K, neutral below.
        """
        X = HYDROGEN_MASSFRAC
        mu = 4.0 / (8.0 - 5.0 * (1.0 - X)) if temperature > 1.0e4 else 4.0 / (1.0 + 3.0 * X)
        u_cgs = temperature * BOLTZMANN_CGS / (mu * PROTONMASS_CGS * (gamma - 1.0))
        return u_cgs / self.velocity_cm_s**2

    def temperature_from_internal_energy(self, u, gamma: float, mu: float | None = None):
        """Temperature (K) of gas with specific internal energy ``u`` (internal units)."""
        if mu is None:
            mu = MU_IONISED
        return (gamma - 1.0) * u * self.velocity_cm_s**2 * mu * PROTONMASS_CGS / BOLTZMANN_CGS
