"""``gadgetpy analyse``: the science analyses of a snapshot, each writing a PNG and its
table beside the snapshot.

    gadgetpy analyse lya output/snapshot_005.hdf5 [--compare other/snapshot_005.hdf5]

``profile``: radial profiles of a halo about its shrinking-sphere centre
(:func:`gadgetpy.analysis.profiles.halo_profiles`): ``<base>_profile.png`` and
``<base>_profile.csv``.

``multiplicity``: the multiplicity function of cosmic star formation from FoF catalogues
with ``GroupSFR`` (:mod:`gadgetpy.analysis.multiplicity`), several boxes at one redshift
combined into one curve: ``<base>_multiplicity.png`` and ``.csv``.

``sfh``: the star formation rate density through time from a snapshot's stars and the
run's ``sfr.txt`` against the Hernquist & Springel (2003) fit
(:mod:`gadgetpy.analysis.star_formation_history`): ``<base>_sfh.png`` and ``.csv``.

``mach``: the distribution of shock Mach numbers weighted by the energy they dissipate
(:mod:`gadgetpy.analysis.shock_statistics`): ``<base>_mach.png`` and ``.csv`` per
snapshot, and one picture of several.

``lya``: the Lyman-alpha forest along sight lines (:mod:`gadgetpy.analysis.lyman_alpha`):
``<base>_lya.png`` (the transmission along the first lines; with ``--compare`` the
second run along the same lines and the difference, the seed's "identical lines of
sight" with and without winds), ``<base>_lya.csv`` (tau and flux per line and pixel),
``<base>_lya_stats.csv`` (the flux PDF and 1D flux power spectrum).
"""

from __future__ import annotations

import csv
import os

import numpy as np

from ..errors import CommandParser, UserError
from ..io.safe_files import replaced_file, writing_outputs

ANALYSES = {"lya": "the Lyman-alpha forest: optical depth and flux along sight lines, the "
            "flux PDF and 1D power spectrum (--compare: a second run on the same lines)",
            "profile": "radial profiles of a halo about its shrinking-sphere centre: gas, dark "
            "matter and star densities, temperature, entropy, enclosed masses, circular "
            "velocity",
            "multiplicity": "the multiplicity function of cosmic star formation from FoF "
            "catalogues with GroupSFR: g(M), s(M), g s, boxes at one redshift combined",
            "sfh": "the star formation rate density through time, from a snapshot's stars and "
            "the run's sfr.txt, against the Hernquist & Springel (2003) fit",
            "mach": "the distribution of shock Mach numbers weighted by the energy they "
            "dissipate, from a run with the shock_finder effect"}


def analyse_parser() -> CommandParser:
    p = CommandParser(prog="gadgetpy analyse", description="Science analyses of a snapshot "
                      "(PNG and a table beside it). Analyses: " + "; ".join(
                          f"{k}: {v}" for k, v in ANALYSES.items()))
    sub = p.add_subparsers(dest="analysis", metavar="ANALYSIS")
    lya = sub.add_parser("lya", help=ANALYSES["lya"], description=ANALYSES["lya"])
    lya.error = p.error  # one line, exit 2
    lya.add_argument("snapshot", help="snapshot file, set or snapdir (HDF5 or GADGET binary)")
    lya.add_argument("--compare", metavar="SNAPSHOT", help="a second run's snapshot at the "
                     "same time, along the same lines")
    lya.add_argument("--lines", type=int, default=16, help="number of sight lines "
                     "(default %(default)s)")
    lya.add_argument("--pixels", type=int, default=1024, help="velocity pixels per line "
                     "(default %(default)s)")
    lya.add_argument("--axis", choices=("x", "y", "z"), default="z")
    lya.add_argument("--seed", type=int, default=42, help="of the line positions")
    lya.add_argument("--rescale", action="store_true", help="scale tau to the observed "
                     "mean flux (Kim et al. 2007: tau_eff = 0.0023 (1+z)^3.65)")
    lya.add_argument("--out", metavar="BASE", help="prefix of the outputs (default: the "
                     "snapshot's path without .hdf5)")
    prof = sub.add_parser("profile", help=ANALYSES["profile"], description=ANALYSES["profile"])
    prof.error = p.error
    prof.add_argument("snapshot", help="snapshot file, set or snapdir (HDF5 or GADGET binary)")
    where = prof.add_mutually_exclusive_group()
    where.add_argument("--group", type=int, default=None, metavar="N", help="start from FoF "
                       "group N of the fof_tab beside the snapshot (default: group 0 if there "
                       "is one, else the centre of mass)")
    where.add_argument("--centre", type=float, nargs=3, metavar=("X", "Y", "Z"),
                       help="start from this point (internal length units)")
    prof.add_argument("--rmin", type=float, default=None, help="innermost radius (default: "
                      "rmax / 300)")
    prof.add_argument("--rmax", type=float, default=None, help="outermost radius (default: "
                      "the group's or the particles' extent)")
    prof.add_argument("--bins", type=int, default=20)
    prof.add_argument("--out", metavar="BASE", help="prefix of the outputs")
    mult = sub.add_parser("multiplicity", help=ANALYSES["multiplicity"],
                          description=ANALYSES["multiplicity"])
    mult.error = p.error
    mult.add_argument("catalogues", nargs="+", metavar="FOF_TAB", help="fof_tab files or sets "
                      "(several boxes, several redshifts)")
    mult.add_argument("--dlog", type=float, default=0.25, help="bin width in log10 M "
                      "(default %(default)s)")
    mult.add_argument("--min-particles", type=float, default=100, help="a bin is taken from "
                      "a box whose haloes there have at least this many particles (default "
                      "%(default)s)")
    mult.add_argument("--min-groups", type=int, default=1, help="... and at least this many "
                      "groups (default %(default)s)")
    mult.add_argument("--dz", type=float, default=0.1, help="catalogues within this in "
                      "ln(1 + z) are one redshift (default %(default)s)")
    mult.add_argument("--out", metavar="BASE", help="prefix of the outputs (default: the "
                      "first catalogue's path without .hdf5)")
    sfh = sub.add_parser("sfh", help=ANALYSES["sfh"], description=ANALYSES["sfh"])
    sfh.error = p.error
    sfh.add_argument("snapshot", help="snapshot file, set or snapdir (HDF5 or GADGET binary)")
    sfh.add_argument("--sfr-txt", metavar="PATH", help="the run's sfr.txt (default: the one "
                     "beside the snapshot, if there is one)")
    sfh.add_argument("--dlog", type=float, default=0.1, help="bin width in ln(1 + z), "
                     "comoving runs (default %(default)s)")
    sfh.add_argument("--bins", type=int, default=20, help="bins in time, other runs "
                     "(default %(default)s)")
    sfh.add_argument("--out", metavar="BASE", help="prefix of the outputs")
    mach = sub.add_parser("mach", help=ANALYSES["mach"], description=ANALYSES["mach"])
    mach.error = p.error
    mach.add_argument("snapshots", nargs="+", metavar="SNAPSHOT", help="snapshot files, sets "
                      "or snapdirs of a run with shock_finder (one table and picture each)")
    mach.add_argument("--mmin", type=float, default=1.0, help="lowest Mach number (default "
                      "%(default)s)")
    mach.add_argument("--mmax", type=float, default=1000.0, help="highest (default "
                      "%(default)s)")
    mach.add_argument("--bins", type=int, default=30, help="logarithmic bins (default "
                      "%(default)s)")
    mach.add_argument("--out", metavar="BASE", help="prefix of the picture of several "
                      "snapshots together")
    return p


def analyse_command(argv) -> int:
    args = analyse_parser().parse_args(argv)
    if args.analysis is None:
        raise UserError("gadgetpy analyse: name an analysis: " + ", ".join(ANALYSES))
    if args.analysis == "profile":
        return _profile(args)
    if args.analysis == "multiplicity":
        from .multiplicity_command import multiplicity_command

        return multiplicity_command(args)
    if args.analysis == "sfh":
        from .sfh_command import sfh_command

        return sfh_command(args)
    if args.analysis == "mach":
        from .mach_command import mach_command

        return mach_command(args)
    if args.lines < 1 or args.pixels < 16:
        raise UserError("gadgetpy analyse lya: --lines must be >= 1 and --pixels >= 16")
    return _lya(args)


def _profile(args) -> int:
    from ..snapshot import Snapshot
    from .fof_command import default_fof_path
    from .profiles import halo_profiles, shrinking_sphere_centre

    start, extent, what = None, None, "the centre of mass"
    if args.centre is not None:
        start, what = np.asarray(args.centre), "the given point"
    else:
        tab = default_fof_path(args.snapshot)
        number = 0 if args.group is None else args.group
        if os.path.exists(tab) or args.group is not None:
            import h5py

            try:
                with h5py.File(tab, "r") as f:
                    groups = int(f["Header"].attrs["Ngroups_Total"])
                    if number >= groups:
                        raise UserError(f"{tab}: has {groups} groups, no group {number}")
                    start = np.asarray(f["Group/GroupPos"][number], dtype=np.float64)
                    extent = float(f["Group/Group_R_Crit200"][number]) \
                        if "Group_R_Crit200" in f["Group"] else None
            except (OSError, KeyError) as exc:
                raise UserError(f"{tab}: cannot read FoF group {number} ({exc})") from None
            what = f"FoF group {number} of {tab}"
    rmax = args.rmax or extent
    if start is not None and rmax:
        # the shrinking spheres stay inside the first one: every particle within rmax of
        # the final centre is within 2 rmax of the start, read in chunks
        snap = Snapshot.read_sphere(args.snapshot, start, 2.0 * rmax)
    else:
        snap = Snapshot.read(args.snapshot)
    if not snap.types:
        raise UserError(f"{args.snapshot}: no particles within {2.0 * rmax:g} of "
                        f"{np.round(start, 4).tolist()}")
    pos = np.concatenate([np.asarray(snap[t]["Coordinates"], float) for t in snap.types])
    mass = np.concatenate([np.asarray(snap[t]["Masses"], float) for t in snap.types])
    box = float(snap.header.get("BoxSize", 0.0))
    periodic_box = box if box > 0 and snap.comoving else 0.0
    if start is None:
        start = (pos * mass[:, None]).sum(axis=0) / mass.sum()
    rmax = rmax or float(np.percentile(np.linalg.norm(pos - start, axis=1), 90))
    centre = shrinking_sphere_centre(pos, mass, start, rmax, box=periodic_box)
    rmin = args.rmin or rmax / 300.0
    if not 0 < rmin < rmax or args.bins < 2:
        raise UserError("gadgetpy analyse profile: need 0 < rmin < rmax and --bins >= 2")
    prof = halo_profiles(snap, centre, r_range=(rmin, rmax), bins=args.bins)
    base = args.out or (args.snapshot[:-5] if args.snapshot.endswith(".hdf5") else args.snapshot)
    with writing_outputs(base):
        with replaced_file(base + "_profile.csv") as tmp, open(tmp, "w", newline="") as f:
            w = csv.writer(f)
            keys = list(prof)
            w.writerow(keys)
            for k in range(args.bins):
                w.writerow([f"{prof[key][k]:.6g}" for key in keys])
        _plot_profile(base + "_profile.png", prof, snap.comoving)
    print(f"gadgetpy: {args.snapshot}: centre {np.round(centre, 4).tolist()} (shrinking spheres "
          f"from {what}); M(<{rmax:g}) = {prof['total_mass_below'][-1]:.4g} Msun, v_circ "
          f"{prof['circular_velocity'][-1]:.4g} km/s; wrote {base}_profile.png, "
          f"{base}_profile.csv")
    return 0


def _plot_profile(path, prof, comoving) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    r = prof["r"]
    unit = "comoving internal length" if comoving else "internal length"
    fig, ax = plt.subplots(2, 2, figsize=(9, 7), sharex=True)
    for name in ("gas", "dark_matter", "stars"):
        rho = prof[f"{name}_density"]
        if np.any(rho > 0):
            ax[0, 0].loglog(r, np.where(rho > 0, rho, np.nan), label=name.replace("_", " "))
    ax[0, 0].set_ylabel("density [g/cm^3]")
    ax[0, 0].legend(fontsize=8)
    if "temperature" in prof:
        ax[0, 1].loglog(r, prof["temperature"], "r-", label="T [K] (mass-weighted)")
    if "entropy" in prof:
        ax[0, 1].loglog(r, prof["entropy"], "b--", label="K = kT/n_e^(2/3) [keV cm^2] (median)")
    ax[0, 1].legend(fontsize=8)
    for name in ("gas", "dark_matter", "stars", "total"):
        m = prof[f"{name}_mass_below"]
        if np.any(m > 0):
            ax[1, 0].loglog(prof["r_hi"], np.where(m > 0, m, np.nan), label=name.replace("_", " "))
    ax[1, 0].set_ylabel("M(<r) [Msun]")
    ax[1, 0].legend(fontsize=8)
    ax[1, 1].semilogx(prof["r_hi"], prof["circular_velocity"], "k-")
    ax[1, 1].set_ylabel("v_circ = sqrt(G M(<r) / r) [km/s]")
    for a in ax[1]:
        a.set_xlabel(f"r [{unit}]")
    fig.tight_layout()
    with replaced_file(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


LYA_FIELDS = ("Coordinates", "Masses", "SmoothingLength", "InternalEnergy", "Velocities",
              "Density", "NeutralHydrogenAbundance", "ElectronAbundance")
LYA_CHUNK = 1 << 21


def _lya(args) -> int:
    from ..io.snapshot_chunks import gas_has, snapshot_chunks
    from ..io.snapshot_read import snapshot_files
    from ..snapshot import Snapshot
    from .lyman_alpha import kim_tau_eff, rescale_to_mean_flux, sight_lines, spectra

    axis = "xyz".index(args.axis)
    paths = [p for p in (args.snapshot, args.compare) if p]
    # the header and units only; the gas is read in chunks of LYA_CHUNK particles
    snaps = [Snapshot.read(path, types=()) for path in paths]
    for path, snap in zip(paths, snaps):
        files = snapshot_files(path)
        missing = [n for n in ("Coordinates", "SmoothingLength", "InternalEnergy",
                               "Velocities") if not gas_has(files, n)]  # Masses: MassTable
        if int(np.asarray(snap.header["NumPart_Total"])[0]) == 0:
            missing = ["particles"]
        if missing:
            raise UserError(f"{path}: no gas with {', '.join(missing)} (the forest needs SPH "
                            f"gas)")
    box = float(snaps[0].header["BoxSize"])
    lines = sight_lines(args.lines, box, args.seed)
    results = [spectra(s, lines, axis=axis, npix=args.pixels,
                       chunks=lambda path=path: snapshot_chunks(path, 0, LYA_FIELDS, LYA_CHUNK))
               for s, path in zip(snaps, paths)]
    scales = [1.0] * len(results)
    if args.rescale:
        target = kim_tau_eff(results[0].redshift)
        for k, r in enumerate(results):
            r.tau, scales[k] = rescale_to_mean_flux(r.tau, target)
    base = args.out or (args.snapshot[:-5] if args.snapshot.endswith(".hdf5") else args.snapshot)
    with writing_outputs(base):
        _write_tables(base, results)
        _plot(base + "_lya.png", results, [args.snapshot, args.compare])
    for path, r, scale in zip([args.snapshot, args.compare], results, scales):
        note = f" (tau scaled by {scale:.4g} to Kim et al.)" if args.rescale else ""
        print(f"gadgetpy: {path}: z = {r.redshift:.3f}, {len(lines)} lines of {args.pixels} "
              f"pixels over {r.vbox:.1f} km/s, tau_eff = {r.tau_eff:.4f}, mean flux "
              f"{np.mean(r.flux):.4f}{note}")
    print(f"gadgetpy: wrote {base}_lya.png, {base}_lya.csv, {base}_lya_stats.csv")
    return 0


def _write_tables(base, results) -> None:
    from .lyman_alpha import flux_statistics

    with replaced_file(base + "_lya.csv") as tmp, open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        head = ["line", "y", "z", "velocity_km_s", "tau", "flux"]
        if len(results) > 1:
            head += ["tau_compare", "flux_compare"]
        w.writerow(head)
        r0 = results[0]
        for n, (y, z) in enumerate(r0.lines):
            for j, v in enumerate(r0.velocity):
                row = [n, f"{y:.6g}", f"{z:.6g}", f"{v:.6g}", f"{r0.tau[n, j]:.6g}",
                       f"{r0.flux[n, j]:.6g}"]
                if len(results) > 1:
                    row += [f"{results[1].tau[n, j]:.6g}", f"{results[1].flux[n, j]:.6g}"]
                w.writerow(row)
    with replaced_file(base + "_lya_stats.csv") as tmp, open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["run", "quantity", "x", "value"])
        for k, r in enumerate(results):
            centres, pdf, kk, power = flux_statistics(r.flux, r.vbox)
            w.writerows([k, "flux_pdf", f"{c:.4g}", f"{p:.6g}"] for c, p in zip(centres, pdf))
            w.writerows([k, "flux_power_km_s", f"{x:.6g}", f"{p:.6g}"] for x, p in zip(kk, power))


def _plot(path, results, names) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shown = min(3, results[0].tau.shape[0])
    rows = shown * (2 if len(results) > 1 else 1)
    fig, axes = plt.subplots(rows, 1, figsize=(8, 1.8 * rows), sharex=True, squeeze=False)
    v = results[0].velocity
    for n in range(shown):
        ax = axes[n * (rows // shown), 0]
        for k, r in enumerate(results):
            ax.plot(v, r.flux[n], lw=0.8, label=os.path.basename(str(names[k])))
        ax.set_ylim(-0.05, 1.05)
        ax.set_ylabel("F = exp(-tau)")
        y, z = results[0].lines[n]
        ax.set_title(f"line {n} at ({y:.4g}, {z:.4g}) [box units]", fontsize=8)
        if n == 0:
            ax.legend(fontsize=7, loc="lower right")
        if len(results) > 1:
            d = axes[n * 2 + 1, 0]
            d.plot(v, results[1].flux[n] - results[0].flux[n], lw=0.8, color="k")
            d.set_ylabel("difference")
    axes[-1, 0].set_xlabel("velocity along the line [km/s]")
    fig.suptitle(f"Lyman-alpha transmission, z = {results[0].redshift:.2f}", fontsize=10)
    fig.tight_layout()
    with replaced_file(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)
