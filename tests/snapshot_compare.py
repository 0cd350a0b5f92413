"""Bitwise comparison of two runs' snapshots, for the restart and effect tests."""

from __future__ import annotations

import os

import h5py
import numpy as np


def snapshot_content(path):
    """Every dataset and the Header of a snapshot (Parameters differ by OutputDir)."""
    out = {}
    with h5py.File(path) as f:
        for k, v in f["Header"].attrs.items():
            out[f"Header/{k}"] = np.asarray(v)
        for grp in f:
            if grp.startswith("PartType"):
                for name, ds in f[grp].items():
                    out[f"{grp}/{name}"] = ds[()]
    return out


def assert_same_snapshots(dir_a, dir_b):
    """The two directories hold the same snapshots, every dataset bit for bit."""
    snaps = sorted(f for f in os.listdir(dir_a) if f.startswith("snapshot_"))
    assert snaps and snaps == sorted(f for f in os.listdir(dir_b) if f.startswith("snapshot_"))
    for s in snaps:
        a, b = snapshot_content(os.path.join(dir_a, s)), snapshot_content(os.path.join(dir_b, s))
        assert a.keys() == b.keys(), s
        for k in a:
            assert a[k].dtype == b[k].dtype and a[k].tobytes() == b[k].tobytes(), (s, k)


def restarted(params, steps, fields=None):
    """The continuation of a run of ``params`` (from its initial conditions, or from the
    arrays ``fields``) stopped after ``steps`` steps (a number, or a function of the run
    that says whether to take another) with its restart set written: the
    :class:`~gadgetpy.simulation.Simulation` that ``--restart`` makes, not yet run."""
    from gadgetpy.ics.load import initial_state, state_from_fields
    from gadgetpy.simulation import Simulation

    parts, u, header = (initial_state(params) if fields is None
                        else state_from_fields(params, fields))
    first = Simulation(params, parts, initial_u=u, header=header, quiet=True)
    first.initialise()
    more = steps if callable(steps) else (lambda sim: sim.step_count < steps)
    while more(first):
        first.step()
    first.write_restart()
    first.logs.close()
    return Simulation.from_restart(params, quiet=True)
