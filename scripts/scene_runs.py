"""Running scenes for the figure scripts (cooling_sphere.py, galaxy_sf.py, run_series.py,
cosmic_sfh.py, bench_star_formation.py): each run is a ``gadgetpy`` process of its own
into a directory of its own, marked DONE with its wall time when it finished, so that a
script run again reuses the runs that finished, continues those stopped early from their
restart set, and redoes the others."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time

import h5py

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SOLAR_MASS_G = 1.989e33
YEAR_S = 3.15576e7


def scene_path(name: str) -> str:
    """parameterfiles/<name> (``.yml`` added when missing)."""
    return os.path.join(ROOT, "parameterfiles", name if name.endswith(".yml") else name + ".yml")


def count_steps(out_dir: str) -> int:
    with open(os.path.join(out_dir, "timings.txt"), encoding="utf-8") as f:
        return sum(1 for line in f if not line.startswith("#"))


def steps_wall(out_dir: str) -> float:
    """The wall seconds of the steps in ``out_dir``'s timings.txt (0 when there is none)."""
    path = os.path.join(out_dir, "timings.txt")
    if not os.path.exists(path):
        return 0.0
    with open(path, encoding="utf-8") as f:
        column = f.readline().split()[1:].index("wall")
        return sum(float(line.split()[column]) for line in f if not line.startswith("#"))


def finished(out_dir: str) -> tuple[float, int] | None:
    """(wall seconds, steps) of the run in ``out_dir`` if it finished, else None."""
    done = os.path.join(out_dir, "DONE")
    if not os.path.exists(done):
        return None
    with open(done, encoding="utf-8") as f:
        wall = float(re.match(r"\s*([0-9.]+)", f.read()).group(1))
    return wall, count_steps(out_dir)


def run_scene(scene: str, out_dir: str, overrides: dict | None = None, *, threads: int = 1,
              quiet: bool = True, log: str | None = None) -> tuple[float, int]:
    """Run ``scene`` (a file under parameterfiles/) into ``out_dir`` with ``--set``
    overrides, unless a run there finished before; returns (wall seconds, steps).
    The run's stdout and stderr go to ``log`` when given; a failed run raises with the
    end of its stderr."""
    if finished(out_dir) is None:
        cmd = [sys.executable, "-m", "gadgetpy", scene_path(scene), "--set",
               f"OutputDir={out_dir}", "--set", "OverwriteOutput=true"]
        # a run stopped before its end (SIGTERM, a time limit) continues from its restart
        # set; the wall time of its earlier steps is taken from its timings.txt
        resumed = os.path.isdir(os.path.join(out_dir, "restartfiles"))
        earlier = steps_wall(out_dir) if resumed else 0.0
        if resumed:
            cmd.append("--restart")
        if quiet:
            cmd.append("--quiet")
        for key, value in (overrides or {}).items():
            cmd += ["--set", f"{key}={value}"]
        env = dict(os.environ, NUMBA_NUM_THREADS=str(threads), OMP_NUM_THREADS=str(threads))
        t0 = time.perf_counter()
        if log is not None:
            os.makedirs(os.path.dirname(os.path.abspath(log)), exist_ok=True)
            with open(log, "w", encoding="utf-8") as f:
                res = subprocess.run(cmd, cwd=ROOT, env=env, stdout=f, stderr=subprocess.STDOUT)
            tail = open(log, encoding="utf-8").read()[-2000:] if res.returncode else ""
        else:
            res = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
            tail = res.stderr[-2000:]
        if res.returncode != 0:
            raise RuntimeError(f"{scene} into {out_dir}: exit {res.returncode}: {tail.strip()}")
        output = open(log, encoding="utf-8").read() if log is not None else res.stdout
        if "gadgetpy: finished" not in output:  # stopped early: not DONE, resumable
            raise RuntimeError(f"{scene} into {out_dir} stopped before its end; run again "
                               "to continue from its restart set")
        with open(os.path.join(out_dir, "DONE"), "w", encoding="utf-8") as f:
            f.write(f"{earlier + time.perf_counter() - t0:.1f}\n")
    return finished(out_dir)


def file_units(snapshot: str) -> dict:
    """The units and cosmology a run wrote into its snapshot's /Parameters."""
    with h5py.File(snapshot) as f:
        p = f["Parameters"].attrs
        return {k: float(p[k]) for k in ("UnitLength_in_cm", "UnitMass_in_g",
                                         "UnitVelocity_in_cm_per_s", "HubbleParam",
                                         "Omega0", "OmegaLambda") if k in p}


def series_box_snapshots(doc, physics, argv=None, description=""):
    """The command line of a figure script that runs one series box with ``physics`` (a
    Physics list as text) into OUT/runs/<scene>_G<grid>/ (``--out`` defaults to
    docs/<doc>; ``--scene``, ``--grid``, ``--plots-only``); returns (args, the run's
    snapshots in order)."""
    import argparse
    import glob

    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--out", default=os.path.join(ROOT, "docs", doc))
    ap.add_argument("--scene", default="Q1")
    ap.add_argument("--grid", type=int, default=24)
    ap.add_argument("--plots-only", action="store_true")
    args = ap.parse_args(argv)
    run_dir = os.path.join(args.out, "runs", f"{args.scene}_G{args.grid}")
    if not args.plots_only:
        wall, steps = run_scene(args.scene, run_dir, {
            "GridSize": args.grid, "Physics": physics,
            "FoFAtSnapshots": "false", "PowerSpectrumAtSnapshots": "false"})
        print(f"{args.scene} G{args.grid}: {wall:.0f} s, {steps} steps")
    os.makedirs(args.out, exist_ok=True)
    return args, sorted(glob.glob(os.path.join(run_dir, "snapshot_*.hdf5")))
