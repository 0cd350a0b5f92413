"""A periodic box of collisionless particles (type 1), uniform or clustered: a fraction
of the particles in Gaussian clumps, the rest uniform, all at rest. A test bed for
periodic TreePM gravity."""

from __future__ import annotations

import numpy as np

from ..config.param import Param
from ..errors import ParameterError
from ..particles import Particles

PARAMETERS = [
    Param("NumParticles", "int", 32768, "number of particles", low=1, group="ics"),
    Param("ClumpCount", "int", 16, "number of Gaussian clumps (0: uniform box)", low=0,
          group="ics"),
    Param("ClumpFraction", "float", 0.5, "fraction of the particles in clumps", low=0.0,
          high=1.0, group="ics"),
    Param("ClumpRadius", "float", 0.02, "Gaussian radius of a clump, in units of BoxSize",
          low=0.0, low_open=True, high=0.5, group="ics"),
    Param("BoxMass", "float", 1.0, "total mass in the box", unit="mass", low=0.0,
          low_open=True, group="ics"),
    Param("Seed", "int", 42, "random seed", low=0, group="ics"),
]


def generate(params):
    if not params.Periodic or params.BoxSize <= 0:
        raise ParameterError(f"{params.where}: ICGenerator clustered_box needs Periodic: true "
                             "and BoxSize")
    rng = np.random.default_rng(params.Seed)
    n = params.NumParticles
    box = params.BoxSize
    nclump = int(round(n * params.ClumpFraction)) if params.ClumpCount > 0 else 0
    centres = rng.random((max(params.ClumpCount, 1), 3)) * box
    which = rng.integers(0, max(params.ClumpCount, 1), nclump)
    clumped = centres[which] + params.ClumpRadius * box * rng.standard_normal((nclump, 3))
    pos = np.concatenate([clumped, rng.random((n - nclump, 3)) * box]) % box
    parts = Particles(np.ones(n, np.int8), pos, np.zeros((n, 3)),
                      np.full(n, params.BoxMass / n), np.arange(1, n + 1))
    return parts, np.zeros(0), {"Time": params.TimeBegin, "BoxSize": box}


def particle_counts(params):
    """(gas, other) particle numbers: NumParticles collisionless particles."""
    return 0, int(params.NumParticles)
