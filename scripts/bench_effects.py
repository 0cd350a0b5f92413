#!/usr/bin/env python
"""Benchmark what conduction and the shock finder cost, and that a scene without them
pays nothing: the SPH step with and without each effect.

    NUMBA_NUM_THREADS=1 python scripts/bench_effects.py [--grid 20] [--steps 10] [--repeats 3]

The scene is the conduction slab (GridSize^3 gas particles at rest on a lattice, u = 2
in a slab, 1 outside; a constant conductivity where conduction is on, a CR pressure of
0.1 in the slab where cosmic_rays is), every particle active at every step
(MaxSizeTimestep below every criterion), run with Physics [hydro], with each effect, and
with all three. From each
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
           "hydro + cosmic_rays": ["hydro", "cosmic_rays"],
           "hydro + conduction + shock_finder + cosmic_rays":
               ["hydro", "conduction", "shock_finder", "cosmic_rays"]}


def one_run(physics, grid, steps, out):
    from gadgetpy.run import simulate

    from gadgetpy.ics.lattice import cubic_lattice

    dt = 2.5e-4
    scene = dict(Physics=physics, Periodic=True, BoxSize=1.0, UnitLength_in_cm=1.0,
                 UnitMass_in_g=1.0, UnitVelocity_in_cm_per_s=1.0, TimeBegin=0.0,
                 TimeMax=dt * steps, MaxSizeTimestep=dt, TimeOfFirstSnapshot=0.0,
                 TimeBetSnapshot=1.0, DesNumNgb=32, OutputDir=out, OverwriteOutput=True)
    pos = cubic_lattice(grid, grid, grid, (0, 0, 0), (1, 1, 1))
    n = len(pos)
    hot = np.abs(pos[:, 0] - 0.5) < 0.25  # the conduction slab: u = 2 inside, 1 outside
    gas = {"Coordinates": pos, "Masses": np.full(n, 1.0 / n),
           "InternalEnergy": np.where(hot, 2.0, 1.0)}
    if "conduction" in physics:
        scene.update(ConductionConductivity="constant", ConductionCoefficient=0.1)
    if "cosmic_rays" in physics:  # a CR pressure of 0.1 in the slab, no losses
        from gadgetpy.effects.cosmic_rays.losses import MP_C2
        from gadgetpy.effects.cosmic_rays.spectrum import Spectrum

        scene.update(CRLosses=False)
        gas.update(CR_C0=np.where(hot, 0.1 / (MP_C2 * Spectrum(2.5).pressure(1.0, 10.0)), 0.0),
                   CR_q0=np.full(n, 10.0))
    simulate(scene, particles={0: gas})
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
             f"{'Physics':>48} {'SPH us':>8} {'effects us':>11} {'step us':>8} {'/ hydro':>8}"
             "   (per gas particle per step)"]
    for name, r in results.items():
        lines.append(f"{name:>48} {r['SPH']:8.2f} {r['effects']:11.2f} {r['step']:8.2f} "
                     f"{r['step'] / base:8.3f}")
    text = "\n".join(lines) + "\n"
    print(text, end="")
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w", encoding="utf-8") as f:
        f.write(text)


if __name__ == "__main__":
    main()
