"""``gadgetpy analyse mach SNAPSHOT [SNAPSHOT ...]``: the dissipation-weighted
distribution of shock Mach numbers (:mod:`gadgetpy.analysis.shock_statistics`) of each
snapshot, ``<base>_mach.csv`` and ``<base>_mach.png`` beside it, and with several
snapshots one picture of them all (``--out``, default the first's base plus
``_all``), the seed's characteristic Mach number falling with time."""

from __future__ import annotations

import csv

import numpy as np

from ..errors import UserError
from ..io.safe_files import replaced_file, writing_outputs
from .shock_statistics import mach_distribution


def _base(path: str) -> str:
    return path[:-5] if path.endswith(".hdf5") else path


def _label(d) -> str:
    return f"z = {d.redshift:.2f}" if d.redshift is not None else f"t = {d.time:.4g}"


def mach_command(args) -> int:
    if args.bins < 1 or not 1.0 <= args.mmin < args.mmax:
        raise UserError("gadgetpy analyse mach: need --bins >= 1 and 1 <= --mmin < --mmax")
    results = []
    for path in args.snapshots:
        d = mach_distribution(path, mach_range=(args.mmin, args.mmax), bins=args.bins)
        base = _base(path)
        with writing_outputs(base):
            with replaced_file(base + "_mach.csv") as tmp, open(tmp, "w", newline="") as f:
                w = csv.writer(f)
                w.writerow(["mach_low", "mach_high", "dissipation_per_dlog10_mach",
                            "fraction_per_dlog10_mach", "particles"])
                frac = d.dissipation / d.total_dissipation if d.total_dissipation > 0 else \
                    np.zeros_like(d.dissipation)
                w.writerows([f"{lo:.6g}", f"{hi:.6g}", f"{q:.6g}", f"{fr:.6g}", int(n)]
                            for lo, hi, q, fr, n in zip(d.edges[:-1], d.edges[1:],
                                                        d.dissipation, frac, d.particles))
            _plot(base + "_mach.png", [d])
        results.append(d)
        shocked = d.dissipation.sum() * np.mean(np.diff(np.log10(d.edges)))
        share = shocked / d.total_dissipation if d.total_dissipation > 0 else 0.0
        print(f"gadgetpy: {path}: {_label(d)}: {int(d.particles.sum())} shocked particles "
              f"carry {100 * share:.1f}% of the dissipation; dissipation-weighted "
              f"<log10 M> = {d.mean_log_mach:.3f}; wrote {base}_mach.png, {base}_mach.csv")
    if len(results) > 1:
        out = args.out or _base(args.snapshots[0]) + "_all"
        with writing_outputs(out):
            _plot(out + "_mach.png", results)
        print(f"gadgetpy: wrote {out}_mach.png")
    return 0


def _plot(path, results) -> None:
    from .maps import new_figure, save_png

    fig = new_figure((6.5, 4.5))
    ax = fig.add_subplot(1, 1, 1)
    for d in results:
        norm = d.total_dissipation if d.total_dissipation > 0 else 1.0
        ax.step(d.centres, d.dissipation / norm, where="mid", label=_label(d))
    ax.set_xscale("log")
    ax.set_xlabel("Mach number M")
    ax.set_ylabel("(dE/dt) / d log10 M / total dE/dt")
    ax.set_title("shock strengths weighted by their energy dissipation")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_png(fig, path)
