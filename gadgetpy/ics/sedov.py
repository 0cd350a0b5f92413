"""Sedov–Taylor point explosion: energy E released at the centre of a uniform, cold,
periodic box (the seed's "strong point explosion"; Sedov 1959).

The gas sits on a cubic lattice of GridSize^3 particles; the energy goes into the
SedovInjectionNgb particles nearest the centre, weighted by the cubic-spline
kernel (a "smoothed explosion energy", as the seed's figure compares).
"""

from __future__ import annotations

import numpy as np

from ..config.param import Param
from ..errors import ParameterError
from ..particles import Particles
from .lattice import cubic_lattice

PARAMETERS = [
    Param("GridSize", "int", 32, "particles per dimension of the gas lattice", low=2,
          group="ics"),
    Param("SedovBlastEnergy", "float", 1.0, "explosion energy E", unit="energy", low=0.0,
          low_open=True, group="ics"),
    Param("SedovAmbientDensity", "float", 1.0, "density of the ambient gas", unit="density",
          low=0.0, low_open=True, group="ics"),
    Param("SedovAmbientPressure", "float", 1.0e-6, "pressure of the ambient gas", unit="pressure",
          low=0.0, low_open=True, group="ics"),
    Param("SedovInjectionNgb", "int", 32, "number of central particles that share E", low=1,
          group="ics"),
]


def generate(params):
    """(Particles, specific internal energies of the gas, header) of the explosion."""
    if not params.Periodic or params.BoxSize <= 0:
        raise ParameterError(f"{params.where}: ICGenerator sedov needs Periodic: true and BoxSize")
    n = params.GridSize
    box = params.BoxSize
    pos = cubic_lattice(n, n, n, (0, 0, 0), (box, box, box))
    npart = pos.shape[0]
    if params.SedovInjectionNgb > npart:
        raise ParameterError(f"{params.where}: SedovInjectionNgb = {params.SedovInjectionNgb} "
                             f"exceeds the {npart} particles")
    rho0 = params.SedovAmbientDensity
    gamma = params.AdiabaticIndex
    mass = np.full(npart, rho0 * box**3 / npart)
    u = np.full(npart, params.SedovAmbientPressure / ((gamma - 1.0) * rho0))
    r = np.linalg.norm(pos - 0.5 * box, axis=1)
    order = np.argsort(r, kind="stable")
    ninj = params.SedovInjectionNgb
    hinj = r[order[ninj - 1]] * 1.01 + 1e-12 * box
    q = r[order[:ninj]] / hinj
    w = np.where(q < 0.5, 1 - 6 * q**2 + 6 * q**3, 2 * (1 - q) ** 3)
    u[order[:ninj]] += params.SedovBlastEnergy * w / w.sum() / mass[order[:ninj]]
    parts = Particles(np.zeros(npart, np.int8), pos, np.zeros((npart, 3)), mass,
                      np.arange(1, npart + 1))
    return parts, u, {"Time": params.TimeBegin, "BoxSize": box}


def particle_counts(params):
    """(gas, other) particle numbers: the GridSize^3 lattice of gas."""
    return int(params.GridSize) ** 3, 0
