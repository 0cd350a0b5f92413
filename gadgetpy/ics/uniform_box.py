"""A uniform periodic box of gas at rest: the scene of isochoric cooling (the gas keeps
its density and cools, or is photo-heated, at constant volume).

GridSize^3 gas particles on a cubic lattice fill the box BoxSize^3 with the hydrogen
number density UniformHydrogenDensity (physical, cm^-3, hydrogen mass fraction 0.76)
and the temperature InitGasTemp (fully ionised above 1e4 K, neutral below, as
GADGET-4 converts InitGasTemp). A lattice at rest feels no SPH force, so each particle
evolves as a closed parcel of constant density.
"""

from __future__ import annotations

import numpy as np

from ..config.param import Param
from ..errors import ParameterError
from ..particles import Particles
from ..units import HYDROGEN_MASSFRAC, PROTONMASS_CGS, Units
from .lattice import cubic_lattice

PARAMETERS = [
    Param("GridSize", "int", 16, "particles per dimension of the gas lattice", low=2,
          group="ics"),
    Param("UniformHydrogenDensity", "float", 0.1, "hydrogen number density of the gas "
          "(physical, at TimeBegin)", unit="cm^-3", low=0.0, low_open=True, group="ics"),
]


def generate(params):
    """(Particles, specific internal energies, header) of the uniform box."""
    if not params.Periodic or params.BoxSize <= 0:
        raise ParameterError(f"{params.where}: ICGenerator uniform_box needs Periodic: true "
                             "and BoxSize")
    if not params.InitGasTemp > 0:
        raise ParameterError(f"{params.where}: ICGenerator uniform_box needs InitGasTemp > 0")
    units = Units.from_params(params)
    h = params.HubbleParam
    a = params.TimeBegin if params.ComovingIntegrationOn else 1.0
    rho_cgs = params.UniformHydrogenDensity * PROTONMASS_CGS / HYDROGEN_MASSFRAC
    rho = rho_cgs / (units.density_cgs * h * h) * a**3  # internal (comoving) density
    n = params.GridSize
    box = params.BoxSize
    pos = cubic_lattice(n, n, n, (0, 0, 0), (box, box, box))
    npart = pos.shape[0]
    mass = np.full(npart, rho * box**3 / npart)
    u = np.full(npart, units.internal_energy_from_temperature(params.InitGasTemp,
                                                              params.AdiabaticIndex))
    parts = Particles(np.zeros(npart, np.int8), pos, np.zeros((npart, 3)), mass,
                      np.arange(1, npart + 1))
    return parts, u, {"Time": params.TimeBegin, "BoxSize": box}


def particle_counts(params):
    """(gas, other) particle numbers: the GridSize^3 lattice of gas."""
    return int(params.GridSize) ** 3, 0
