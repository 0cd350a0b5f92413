"""The seed's conduction in clusters: radial temperature and entropy profiles of a hot
cluster-like halo and a poor group, each run with and without thermal conduction.

    python scripts/conduction_halo.py                  # into docs/conduction/
    python scripts/conduction_halo.py --particles 5000 --tmax 0.5
    python scripts/conduction_halo.py --plots-only

Halos (parameterfiles/cluster_halo.yml): dark matter and gas in one NFW profile, the
gas in hydrostatic equilibrium, adiabatic; the cluster M200 = 1e15 Msun/h (c = 5,
T ~ 1e8 K), the group 1e13 Msun/h (c = 8, T ~ 1e7 K), 15 % gas. With conduction at the
Spitzer value (ConductionEfficiency 1, saturated), the runs start from the same
particles. The seed: "due to its sensitive temperature dependence, conduction changes
the radial temperature profile of hot systems strongly, but leaves poor systems
unaffected"; "the entropy profiles are only mildly affected by conduction, even for
massive systems". The table gives, per halo and radius, T and the entropy
K = kT/n_e^(2/3) with and without conduction and their ratios.

Runs go to OUT/runs/<name>/ (not committed), two at a time, one numba thread each.
"""

from __future__ import annotations

import argparse
import csv
import glob
import os
import sys
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from scene_runs import ROOT, run_scene

sys.path.insert(0, ROOT)
from gadgetpy.analysis.profiles import halo_profiles, shrinking_sphere_centre  # noqa: E402
from gadgetpy.snapshot import Snapshot  # noqa: E402

# name: (M200 [Msun/h], concentration, softening [kpc/h] = R200 / 180)
HALOS = {"cluster": (1.0e15, 5.0, 9.0), "group": (1.0e13, 8.0, 1.95)}
R200_1E15 = 1626.0  # kpc/h, R200 of 1e15 Msun/h (200 rho_crit, z = 0)


def r200(mass):
    return R200_1E15 * (mass / 1.0e15) ** (1.0 / 3.0)


def run(out, halo, conduction, particles, tmax):
    mass, c, eps = HALOS[halo]
    name = f"{halo}_{'conduction' if conduction else 'adiabatic'}"
    overrides = {"HaloM200": mass, "HaloConcentration": c, "SofteningComovingClass0": eps,
                 "NumGasParticles": particles, "NumHaloParticles": particles,
                 "TimeMax": tmax, "TimeBetSnapshot": tmax / 4}
    if conduction:
        overrides.update({"Physics": "[gravity, hydro, conduction]",
                          "ConductionEfficiency": 1.0})
    wall, steps = run_scene("cluster_halo", os.path.join(out, "runs", name), overrides)
    return name, wall, steps


def profiles(out, halo, conduction, bins=12):
    name = f"{halo}_{'conduction' if conduction else 'adiabatic'}"
    last = sorted(glob.glob(os.path.join(out, "runs", name, "snapshot_*.hdf5")))[-1]
    snap = Snapshot.read(last)
    dm = snap[1]
    pos = np.asarray(dm["Coordinates"], dtype=np.float64)
    m = np.asarray(dm["Masses"], dtype=np.float64)
    rv = r200(HALOS[halo][0])
    centre = shrinking_sphere_centre(pos, m, pos.mean(axis=0), rv)
    prof = halo_profiles(snap, centre, r_range=(0.02 * rv, rv), bins=bins)
    return prof, float(snap.header["Time"])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=os.path.join(ROOT, "docs", "conduction"))
    ap.add_argument("--particles", type=int, default=10000, help="gas and dark-matter "
                    "particles each")
    ap.add_argument("--tmax", type=float, default=1.0, help="internal time (0.978 Gyr/h)")
    ap.add_argument("--plots-only", action="store_true")
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    cases = [(h, c) for h in HALOS for c in (False, True)]
    if not args.plots_only:
        with ThreadPoolExecutor(2) as pool:
            for name, wall, steps in pool.map(
                    lambda hc: run(args.out, hc[0], hc[1], args.particles, args.tmax), cases):
                print(f"{name}: {wall:.0f} s, {steps} steps")
    results = {hc: profiles(args.out, *hc) for hc in cases}
    rows = []
    for halo in HALOS:
        (off, t), (on, _) = results[(halo, False)], results[(halo, True)]
        for k in range(len(off["r"])):
            rows.append({"halo": halo, "time": t, "r_over_r200": off["r"][k] / r200(HALOS[halo][0]),
                         "T_adiabatic_K": off["temperature"][k],
                         "T_conduction_K": on["temperature"][k],
                         "T_ratio": on["temperature"][k] / off["temperature"][k],
                         "K_adiabatic_keV_cm2": off["entropy"][k],
                         "K_conduction_keV_cm2": on["entropy"][k],
                         "K_ratio": on["entropy"][k] / off["entropy"][k]})
    with open(os.path.join(args.out, "profiles.csv"), "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        for row in rows:
            w.writerow({k: (f"{v:.5g}" if isinstance(v, float) else v) for k, v in row.items()})
    plot(args.out, rows)


def plot(out, rows):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    colours = {"cluster": "C3", "group": "C0"}
    for halo in HALOS:
        sel = [r for r in rows if r["halo"] == halo]
        x = [r["r_over_r200"] for r in sel]
        for ax, key, label in ((axes[0], "T", "T [K]"), (axes[1], "K", "K = kT / n_e^(2/3) [keV cm^2]")):
            unit = "_K" if key == "T" else "_keV_cm2"
            ax.loglog(x, [r[f"{key}_adiabatic{unit}"] for r in sel], "--", color=colours[halo],
                      label=f"{halo}, adiabatic")
            ax.loglog(x, [r[f"{key}_conduction{unit}"] for r in sel], "-", color=colours[halo],
                      label=f"{halo}, conduction (kappa_sp)")
            ax.set_xlabel("r / R200")
            ax.set_ylabel(label)
    t = rows[0]["time"]
    axes[0].set_title(f"mass-weighted temperature, t = {t:.2f} (0.978 Gyr/h)")
    axes[1].set_title("median entropy")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "profiles.png"), dpi=120)


if __name__ == "__main__":
    main()
