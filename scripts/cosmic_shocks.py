"""The seed's cosmic shock strengths: the Mach-number distribution weighted by the
energy dissipated, at three redshifts of a series box run with the shock finder.

    python scripts/cosmic_shocks.py                  # Q1 at GridSize 24, into docs/shocks/
    python scripts/cosmic_shocks.py --scene R1 --grid 16
    python scripts/cosmic_shocks.py --plots-only

The box (parameterfiles/<scene>.yml) runs adiabatically with [gravity, hydro,
shock_finder] (the shock finder measures the viscous dissipation; cooling and star
formation would add their own heating and cooling to the same gas), to the series
file's z_end, with its logarithmic snapshots; the distributions of the last three
snapshots are drawn together (``gadgetpy analyse mach``) and tabulated in
OUT/mach_<scene>.csv. The seed (Pfrommer et al. 2006): the characteristic Mach number
of the dissipation falls with time, as structures grow and the gas they accrete is
already hot, and most of the energy is dissipated in weak shocks inside haloes while
strong shocks at low density carry little of it.

Runs go to OUT/runs/<scene>_G<grid>/ (not committed).
"""

from __future__ import annotations

import csv
import os
import subprocess
import sys

import numpy as np

from scene_runs import ROOT, series_box_snapshots

sys.path.insert(0, ROOT)
from gadgetpy.analysis.shock_statistics import mach_distribution  # noqa: E402


def main(argv=None):
    args, snapshots = series_box_snapshots("shocks", "[gravity, hydro, shock_finder]", argv,
                                           __doc__.split("\n\n")[0])
    snaps = snapshots[-3:]
    base = os.path.join(args.out, f"mach_{args.scene}")
    subprocess.run([sys.executable, "-m", "gadgetpy", "analyse", "mach", *snaps, "--out", base],
                   check=True, cwd=ROOT)
    rows = []
    for s in snaps:
        d = mach_distribution(s)
        frac = d.dissipation / d.total_dissipation
        for lo, hi, f, n in zip(d.edges[:-1], d.edges[1:], frac, d.particles):
            rows.append({"redshift": f"{d.redshift:.3f}", "mach_low": f"{lo:.4g}",
                         "mach_high": f"{hi:.4g}", "fraction_per_dlog10_mach": f"{f:.5g}",
                         "particles": int(n)})
        print(f"z = {d.redshift:.2f}: dissipation-weighted <log10 M> = {d.mean_log_mach:.3f}, "
              f"shocked particles {int(d.particles.sum())}, "
              f"share of the dissipation {np.sum(frac) * np.mean(np.diff(np.log10(d.edges))):.3f}")
    with open(base + ".csv", "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


if __name__ == "__main__":
    main()
