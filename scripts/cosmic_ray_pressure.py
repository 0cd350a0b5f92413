"""The seed's cosmic rays in a series box: the ratio of cosmic-ray to thermal pressure
against the gas density.

    python scripts/cosmic_ray_pressure.py              # Q1 at GridSize 24, into docs/cosmic_rays/
    python scripts/cosmic_ray_pressure.py --plots-only

The box (parameterfiles/<scene>.yml) runs with [gravity, hydro, shock_finder,
cosmic_rays] (cosmic rays from diffusive shock acceleration at the shocks the finder
reports, with their Coulomb and hadronic losses; no cooling or star formation, so that
the shocks of structure formation are their only source), to the series file's z_end.
The picture is the mass-weighted distribution of P_CR / P_th against the gas overdensity
at the last snapshot with its median per density bin, the table
OUT/pressure_ratio_<scene>.csv the median and quartiles per bin. The seed (Enßlin et al.
2007; Pfrommer et al. 2007): the ratio is large in low-density gas, where strong
accretion shocks inject CRs into cold gas, and small in haloes, where the shocks are
weak and the thermal pressure is high.

Runs go to OUT/runs/<scene>_G<grid>/ (not committed).
"""

from __future__ import annotations

import csv
import os
import sys

import numpy as np

from scene_runs import ROOT, series_box_snapshots

sys.path.insert(0, ROOT)
from gadgetpy.snapshot import Snapshot  # noqa: E402


def main(argv=None):
    args, snapshots = series_box_snapshots("cosmic_rays", "[gravity, hydro, shock_finder, cosmic_rays]", argv,
                                           __doc__.split("\n\n")[0])
    last = snapshots[-1]
    snap = Snapshot.read(last, types=(0,))
    gas = snap.gas
    a = float(snap.header["Time"])
    gamma = 5.0 / 3.0
    rho = np.asarray(gas["Density"], dtype=np.float64) / a**3  # physical, internal units
    u = np.asarray(gas["InternalEnergy"], dtype=np.float64)
    p_th = (gamma - 1.0) * rho * u
    p_cr = np.asarray(gas["CosmicRayPressure"], dtype=np.float64)
    mass = np.asarray(gas["Masses"], dtype=np.float64)
    delta = rho / np.average(rho, weights=mass / rho)  # overdensity (volume-weighted mean)
    ratio = p_cr / p_th
    edges = np.logspace(np.log10(max(delta.min(), 1e-2)), np.log10(delta.max()), 13)
    rows = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (delta >= lo) & (delta < hi)
        if sel.sum() < 10:
            continue
        q25, q50, q75 = np.percentile(ratio[sel], [25, 50, 75])
        rows.append({"delta_low": f"{lo:.4g}", "delta_high": f"{hi:.4g}",
                     "particles": int(sel.sum()), "ratio_p25": f"{q25:.4g}",
                     "ratio_median": f"{q50:.4g}", "ratio_p75": f"{q75:.4g}"})
    base = os.path.join(args.out, f"pressure_ratio_{args.scene}")
    with open(base + ".csv", "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    for r in rows:
        print(r)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4.8))
    pos = ratio > 0
    h = ax.hist2d(np.log10(delta[pos]), np.log10(ratio[pos]), bins=60, weights=mass[pos],
                  cmap="viridis", cmin=1e-30)
    fig.colorbar(h[3], ax=ax, label="gas mass per bin [1e10 Msun/h]")
    shown = [r for r in rows if float(r["ratio_median"]) > 0]
    mid = [np.sqrt(float(r["delta_low"]) * float(r["delta_high"])) for r in shown]
    ax.plot(np.log10(mid), np.log10([float(r["ratio_median"]) for r in shown]), "w-o", ms=3,
            label="median (of all gas in the bin, where it is > 0)")
    ax.set_xlabel("log10 gas overdensity rho / <rho>")
    ax.set_ylabel("log10 P_CR / P_th")
    z = 1.0 / a - 1.0
    ax.set_title(f"{args.scene} at GridSize {args.grid}, z = {z:.2f}: cosmic-ray / thermal pressure")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(base + ".png", dpi=120)


if __name__ == "__main__":
    main()
