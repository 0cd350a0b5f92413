#!/usr/bin/env python
"""Benchmark what conduction and the shock finder cost, and that a scene without them
pays nothing: the SPH step with and without each effect.

    NUMBA_NUM_THREADS=1 python scripts/bench_effects.py [--grid 20] [--steps 10] [--repeats 3]

The scene is the conduction slab (ICGenerator conduction_slab: GridSize^3 gas particles
at rest, a hot slab; a constant conductivity where conduction is on), every particle active at every
step (MaxSizeTimestep below every criterion), run with Physics [hydro], [hydro,
conduction], [hydro, shock_finder] and [hydro, conduction, shock_finder]. From each
run's timings.txt: the SPH step (density + hydro forces), the effects' hooks, and the
whole step, in microseconds per gas particle per step; medians of --repeats runs, after
one run of each that compiles the kernels. Without an effect its module is never
imported, so [hydro] runs the core loop exactly.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile

import numpy as np

from scene_runs import ROOT

sys.path.insert(0, ROOT)

PHYSICS = {"hydro": ["hydro"], "hydro + conduction": ["hydro", "conduction"],
           "hydro + shock_finder": ["hydro", "shock_finder"],
           "hydro + conduction + shock_finder": ["hydro", "conduction", "shock_finder"]}


def one_run(physics, grid, steps, out):
    from gadgetpy.run import simulate

    dt = 2.5e-4
    scene = dict(ICGenerator="conduction_slab", GridSize=grid, Physics=physics,
                 Periodic=True, BoxSize=1.0, UnitLength_in_cm=1.0, UnitMass_in_g=1.0,
                 UnitVelocity_in_cm_per_s=1.0, TimeBegin=0.0, TimeMax=dt * steps,
                 MaxSizeTimestep=dt, TimeOfFirstSnapshot=0.0, TimeBetSnapshot=1.0,
                 DesNumNgb=32, OutputDir=out, OverwriteOutput=True)
    if "conduction" in physics:
        scene.update(ConductionConductivity="constant", ConductionCoefficient=0.1)
    simulate(scene)
    rows = np.loadtxt(os.path.join(out, "timings.txt"), ndmin=2)
    with open(os.path.join(out, "timings.txt"), encoding="utf-8") as f:
        names = f.readline().lstrip("#").split()
    col = {n: k for k, n in enumerate(names)}
    psteps = float(rows[:, col["active"]].sum())
    assert psteps == len(rows) * grid**3, "not every particle was active at every step"
    us = 1e6 / psteps
    return {"SPH": us * float((rows[:, col["density"]] + rows[:, col["hydro"]]).sum()),
            "effects": us * float(rows[:, col["effects"]].sum()),
            "step": us * float(rows[:, col["wall"]].sum())}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--grid", type=int, default=20)
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default=os.path.join(ROOT, "docs", "speed", "bench_effects.txt"))
    args = ap.parse_args(argv)
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, physics in PHYSICS.items():
            one_run(physics, 8, 2, os.path.join(tmp, "warmup"))
            runs = [one_run(physics, args.grid, args.steps, os.path.join(tmp, f"r{k}"))
                    for k in range(args.repeats)]
            results[name] = {k: float(np.median([r[k] for r in runs])) for k in runs[0]}
    base = results["hydro"]["step"]
    lines = [f"conduction slab, {args.grid}^3 = {args.grid**3} gas particles, all active, "
             f"{args.steps}+ steps, median of {args.repeats} (NUMBA_NUM_THREADS="
             f"{os.environ.get('NUMBA_NUM_THREADS', 'default')})",
             f"{'Physics':>34} {'SPH us':>8} {'effects us':>11} {'step us':>8} {'/ hydro':>8}"
             "   (per gas particle per step)"]
    for name, r in results.items():
        lines.append(f"{name:>34} {r['SPH']:8.2f} {r['effects']:11.2f} {r['step']:8.2f} "
                     f"{r['step'] / base:8.3f}")
    text = "\n".join(lines) + "\n"
    print(text, end="")
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w", encoding="utf-8") as f:
        f.write(text)


if __name__ == "__main__":
    main()
