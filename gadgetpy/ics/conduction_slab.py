"""A slab of hot gas in a uniform periodic box at rest: the scene of the conduction test
(JSD04 sec. 4.1, the seed's "thermal conduction in a slab").

GridSize^3 gas particles on a cubic lattice fill the box BoxSize^3 with density
SlabDensity; the gas with |x - BoxSize/2| < BoxSize/4 has the specific energy
SlabHotEnergy, the rest SlabColdEnergy (internal units). With a constant conductivity K
the energy diffuses as u(x, t) = sum over the two faces and their periodic images of
the erf profiles of D = K / rho, while the gas barely moves if D >> c^2 t (the sound
crossing of a diffusion length takes longer than the diffusion).
"""

from __future__ import annotations

import numpy as np

from ..config.param import Param
from ..errors import ParameterError
from ..particles import Particles
from .lattice import cubic_lattice

PARAMETERS = [
    Param("GridSize", "int", 16, "particles per dimension of the gas lattice", low=2,
          group="ics"),
    Param("SlabDensity", "float", 1.0, "density of the gas", unit="mass / length^3", low=0.0,
          low_open=True, group="ics"),
    Param("SlabColdEnergy", "float", 1.0, "specific internal energy outside the slab",
          unit="velocity^2", low=0.0, low_open=True, group="ics"),
    Param("SlabHotEnergy", "float", 2.0, "specific internal energy inside the slab "
          "|x - BoxSize/2| < BoxSize/4", unit="velocity^2", low=0.0, low_open=True,
          group="ics"),
]


def generate(params):
    """(Particles, specific internal energies, header) of the slab."""
    if not params.Periodic or params.BoxSize <= 0:
        raise ParameterError(f"{params.where}: ICGenerator conduction_slab needs Periodic: "
                             "true and BoxSize")
    n = params.GridSize
    box = params.BoxSize
    pos = cubic_lattice(n, n, n, (0, 0, 0), (box, box, box))
    npart = pos.shape[0]
    mass = np.full(npart, params.SlabDensity * box**3 / npart)
    hot = np.abs(pos[:, 0] - 0.5 * box) < 0.25 * box
    u = np.where(hot, params.SlabHotEnergy, params.SlabColdEnergy)
    parts = Particles(np.zeros(npart, np.int8), pos, np.zeros((npart, 3)), mass,
                      np.arange(1, npart + 1))
    return parts, u, {"Time": params.TimeBegin, "BoxSize": box}


def slab_solution(x, t, box, diffusivity, u_cold, u_hot, images=3):
    """u(x, t) of the slab for a constant diffusivity: the two faces at box/4 and 3 box/4
    and their periodic images, each an erf step of width sqrt(4 D t)."""
    from scipy.special import erf

    x = np.asarray(x, dtype=np.float64)
    if t <= 0:
        return np.where(np.abs(x - 0.5 * box) < 0.25 * box, u_hot, u_cold)
    width = np.sqrt(4.0 * diffusivity * t)
    u = np.full(x.shape, u_cold)
    for k in range(-images, images + 1):
        lo = 0.25 * box + k * box
        hi = 0.75 * box + k * box
        u += 0.5 * (u_hot - u_cold) * (erf((x - lo) / width) - erf((x - hi) / width))
    return u


def particle_counts(params):
    """(gas, other) particle numbers: the GridSize^3 lattice of gas."""
    return int(params.GridSize) ** 3, 0
