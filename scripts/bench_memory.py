#!/usr/bin/env python
"""The memory `gadgetpy check` predicts against the peak a run measures.

    python scripts/bench_memory.py            # into docs/speed/memory_prediction.txt

Each scene runs for a few steps on one rank (NUMBA_NUM_THREADS=1) in a process of its
own; its peak resident memory is the largest ``peak_rss_mb`` of its memory.txt (the
process's high-water mark, initial conditions included). The prediction is
``gadgetpy check``'s (:func:`gadgetpy.io.memory.predicted_peak_mib`: the imports' memory
of the checking process plus a fit), whose coefficients were fitted to the first
runs of this list marked "yes" (treepm_box at 32768 and 262144 particles and with
PMGRID 128; sod at 32 and 48; Q1 at 16 and 32 with [gravity, hydro] and at 32 with its
full physics; the two haloes); the others test it. A first run that compiles kernels
peaks higher (Q1 G16 measured 316 MiB once, 269 MiB with the kernels cached).
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np

from scene_runs import ROOT

sys.path.insert(0, ROOT)

RUNS = [  # (name, scene, --set overrides, used in the fit)
    ("treepm_box 32768", "treepm_box", ["NumParticles=32768", "TimeMax=0.002"], True),
    ("treepm_box 262144", "treepm_box", ["NumParticles=262144", "TimeMax=0.002"], True),
    ("treepm_box 32768 PMGRID 128", "treepm_box", ["NumParticles=32768", "TimeMax=0.002",
                                                   "PMGRID=128"], True),
    ("sod 32", "sod", ["GridSize=32", "TimeMax=0.005"], True),
    ("sod 48", "sod", ["GridSize=48", "TimeMax=0.005"], True),
    ("Q1 G16 [gravity, hydro]", "Q1", ["GridSize=16", "TimeMax=0.0075",
                                       "Physics=[gravity, hydro]"], True),
    ("Q1 G32 [gravity, hydro]", "Q1", ["GridSize=32", "TimeMax=0.0075",
                                       "Physics=[gravity, hydro]"], True),
    ("Q1 G32 full physics", "Q1", ["GridSize=32", "TimeMax=0.0075"], True),
    ("treepm_box 100000", "treepm_box", ["NumParticles=100000", "TimeMax=0.002"], False),
    ("sedov 40", "sedov", ["GridSize=40", "TimeMax=0.002"], False),
    ("cooling_box G24", "cooling_box", ["GridSize=24", "TimeMax=0.001"], False),
    ("Q1 G40 full physics", "Q1", ["GridSize=40", "TimeMax=0.0075"], False),
    ("R1 G24 full physics", "R1", ["GridSize=24", "TimeMax=0.02"], False),
    ("halo_1e12 (20000 + 20000)", "halo_1e12", ["TimeMax=0.002"], True),
    ("halo_1e10 5000 + 5000", "halo_1e10", ["NumGasParticles=5000", "NumHaloParticles=5000",
                                            "TimeMax=0.002"], True),
    ("halo_1e12 50000 + 50000", "halo_1e12", ["NumGasParticles=50000",
                                              "NumHaloParticles=50000", "TimeMax=0.001"], False),
    ("evrard", "evrard", ["TimeMax=0.01"], False),
    ("disk_galaxy", "disk_galaxy", ["TimeMax=0.001"], False),
]


def measured_peak(scene, sets, out):
    cmd = [sys.executable, "-m", "gadgetpy", os.path.join(ROOT, "parameterfiles", scene + ".yml"),
           "--quiet", "--set", f"OutputDir={out}", "--set", "OverwriteOutput=true"]
    for s in sets:
        cmd += ["--set", s]
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT)
    if res.returncode:
        raise RuntimeError(f"{scene}: {res.stderr[-500:]}")
    rows = np.loadtxt(os.path.join(out, "memory.txt"), ndmin=2)
    return float(rows[:, 5].max()), int(rows[-1, 2])


def predicted(scene, sets):
    """gadgetpy check's prediction, in a process of its own (it measures its imports)."""
    import re

    cmd = [sys.executable, "-m", "gadgetpy", "check",
           os.path.join(ROOT, "parameterfiles", scene + ".yml")]
    for s in sets:
        cmd += ["--set", s]
    res = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT,
                         env=dict(os.environ, NUMBA_NUM_THREADS="1"))
    return float(re.search(r"peak about (\d+) MiB on one rank", res.stdout).group(1))


def main(argv=None):
    import tempfile

    lines = ["# gadgetpy check's memory prediction against the measured peak (one rank, "
             "NUMBA_NUM_THREADS=1, MiB)",
             f"# {'scene':<30} {'particles':>9} {'measured':>9} {'predicted':>9} "
             f"{'ratio':>6}  fit"]
    with tempfile.TemporaryDirectory() as tmp:
        for k, (name, scene, sets, fit) in enumerate(RUNS):
            peak, n = measured_peak(scene, sets, os.path.join(tmp, f"r{k}"))
            guess = predicted(scene, sets)
            lines.append(f"{name:<32} {n:>9} {peak:9.1f} {guess:9.1f} {guess / peak:6.3f}  "
                         f"{'yes' if fit else 'no'}")
            print(lines[-1], flush=True)
    out = os.path.join(ROOT, "docs", "speed", "memory_prediction.txt")
    with open(out, "w", encoding="utf-8") as f:
        f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
