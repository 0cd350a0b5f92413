"""The gas pictures of ``gadgetpy plot``: projected surface density, mass-weighted
temperature and metallicity, the free-free (X-ray-like) surface brightness and the
temperature-density phase diagram.

They are made from the gas in chunks: a pass for the totals and the map's extent, one
for the maps' sums (:func:`gadgetpy.analysis.maps.projected_sums` adds up over parts
of the gas) and the phase diagram's ranges, one for its histogram; a snapshot of any
size is drawn in memory O(chunk + pixels) when the chunks are read from the files
(:func:`gadgetpy.io.snapshot_read.snapshot_chunks`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import OutputError
from ..io.safe_files import os_error_reason, write_text_file
from .maps import map_png, new_figure, projected_sums, save_png, weighted_mean

GAMMA = 5.0 / 3.0
PC_CM = 3.085678e18
MSUN_G = 1.989e33
#: the gas datasets the pictures use (those a snapshot has)
GAS_FIELDS = ("Coordinates", "Masses", "SmoothingLength", "InternalEnergy", "Density",
              "ElectronAbundance", "Metallicity", "CosmicRaySpecificEnergy")
PHASE_BINS = (120, 100)


@dataclass
class Frame:
    """What the pictures of one snapshot share."""
    axis: int
    npix: int
    box: float
    periodic: bool
    units: object
    comoving: bool
    time: float
    stamp: str
    unit_free: bool
    lunit: str
    params: dict

    @property
    def labels(self) -> dict:
        a, b = [("y", "z"), ("x", "z"), ("x", "y")][self.axis]
        return dict(xlabel=f"{a} [{self.lunit}]", ylabel=f"{b} [{self.lunit}]")


def free_free_emissivity(gas: dict, temp, units, a=1.0) -> np.ndarray:
    """Each gas particle's thermal bremsstrahlung luminosity [erg/s] above 1e6 K (zero
    below): V eps_ff with eps_ff = 1.42e-27 g_ff sqrt(T) n_e sum_i Z_i^2 n_i erg/s/cm^3,
    g_ff = 1.2 (Rybicki & Lightman 1979, eq. 5.15b), V = m / rho, primordial gas
    (X = 0.76) with the snapshot's ElectronAbundance, or fully ionised without one;
    ``a`` the scale factor of a comoving snapshot."""
    from ..units import HYDROGEN_MASSFRAC, PROTONMASS_CGS

    h = units.hubble_param
    rho = np.asarray(gas["Density"], np.float64) * units.density_cgs * h * h / a**3
    volume = np.asarray(gas["Masses"], np.float64) * units.mass_g / h / rho
    n_h = HYDROGEN_MASSFRAC * rho / PROTONMASS_CGS
    y = (1.0 - HYDROGEN_MASSFRAC) / (4.0 * HYDROGEN_MASSFRAC)
    ne = np.asarray(gas["ElectronAbundance"], np.float64) if "ElectronAbundance" in gas \
        else 1.0 + 2.0 * y
    # ions: H+ (Z = 1) and, hot enough to count here, He++ (Z = 2)
    ions = n_h * (1.0 + 4.0 * y)
    eps = 1.42e-27 * 1.2 * np.sqrt(temp) * ne * n_h * ions
    return np.where(np.asarray(temp) > 1e6, volume * eps, 0.0)


def gas_temperatures(gas: dict, units) -> np.ndarray:
    """Temperatures [K] of a snapshot's gas: with its ElectronAbundance where it has one
    (a run with cooling), else fully ionised primordial gas."""
    from .profiles import gas_temperature

    u = np.asarray(gas["InternalEnergy"], dtype=np.float64)
    if "ElectronAbundance" in gas:
        return gas_temperature(u, gas["ElectronAbundance"], units, GAMMA)
    return units.temperature_from_internal_energy(u, GAMMA)


def in_memory_chunks(gas: dict, rows: int):
    """Chunks of at most ``rows`` particles of a gas dict held in memory (the same
    pictures as from the files)."""
    n = len(gas["Coordinates"])

    def chunks():
        for start in range(0, n, rows):
            yield {k: v[start:start + rows] for k, v in gas.items() if k in GAS_FIELDS}
    return chunks


def _phase_x(chunk, frame, mean):
    """The phase diagram's density axis: overdensity over the mean baryon density
    (comoving), else physical n_H [cm^-3]."""
    from ..units import HYDROGEN_MASSFRAC, PROTONMASS_CGS

    rho = np.asarray(chunk["Density"], dtype=np.float64)
    if frame.comoving:
        return np.log10(np.maximum(rho / mean, 1e-300))
    u, h = frame.units, frame.units.hubble_param
    return np.log10(np.maximum(rho * u.density_cgs * h * h * HYDROGEN_MASSFRAC / PROTONMASS_CGS,
                               1e-300))


def gas_pictures(prefix, chunks, frame: Frame) -> tuple[list, list]:
    """Write the gas pictures of the gas ``chunks()`` yields (a callable: the gas is
    read three times, the phase diagram's pass only with thermal gas); returns (paths
    written, notes)."""
    written, notes = [], []
    f = frame
    # --- pass 1: what there is, the totals and the extent
    have, mass_total, n = set(), 0.0, 0
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    any_metal = False
    for c in chunks():
        if len(c.get("Coordinates", ())) == 0:
            continue
        have |= set(c)
        pos = np.asarray(c["Coordinates"], np.float64)
        h = np.asarray(c["SmoothingLength"], np.float64)
        n += len(pos)
        mass_total += float(np.sum(np.asarray(c["Masses"], np.float64)))
        lo = np.minimum(lo, (pos - h[:, None]).min(axis=0))
        hi = np.maximum(hi, (pos + h[:, None]).max(axis=0))
        if "Metallicity" in c:
            any_metal |= bool(np.any(np.asarray(c["Metallicity"]) > 0))
    if n == 0:
        return [], ["no gas (PartType0) in the snapshot: no density or temperature map"]
    ax1, ax2 = [(1, 2), (0, 2), (0, 1)][f.axis]
    ext = (0.0, f.box, 0.0, f.box) if f.periodic else (lo[ax1], hi[ax1], lo[ax2], hi[ax2])
    opts = dict(axis=f.axis, npix=f.npix, box=f.box, periodic=f.periodic, extent=ext)
    thermal = "InternalEnergy" in have and not f.unit_free
    phase = thermal and "Density" in have
    metals = thermal and any_metal
    mean = 0.0
    if phase and f.comoving:
        omega_b = float(f.params.get("OmegaBaryon", 0.0) or 0.0)
        u = f.units
        mean = (omega_b * 3.0 * u.hubble**2 / (8.0 * math.pi * u.G) if omega_b > 0
                else mass_total / f.box**3)
    # --- pass 2: the maps' sums and the phase diagram's ranges; the projected mass is
    # the surface density and the denominator of every weighted mean
    sums = {k: None for k in ("column", "t_w", "z_w", "xray", "cr_w", "u_w")}
    cosmic_rays = "CosmicRaySpecificEnergy" in have and "InternalEnergy" in have

    def add(key, value):
        sums[key] = value if sums[key] is None else sums[key] + value

    xr, yr = [np.inf, -np.inf], [np.inf, -np.inf]
    for c in chunks():
        if len(c.get("Coordinates", ())) == 0:
            continue
        pos, m, h = (np.asarray(c[k], np.float64) for k in ("Coordinates", "Masses",
                                                            "SmoothingLength"))
        temp = gas_temperatures(c, f.units) if thermal else None
        column, weighted = projected_sums(pos, m, h, temp, **opts)
        add("column", column)
        if thermal:
            add("t_w", weighted)
            if phase:
                x, y = _phase_x(c, f, mean), np.log10(np.maximum(temp, 1e-300))
                xr = [min(xr[0], x.min()), max(xr[1], x.max())]
                yr = [min(yr[0], y.min()), max(yr[1], y.max())]
                # the X-ray map projects only the gas above 1e6 K (the others emit 0)
                lum = free_free_emissivity(c, temp, f.units, f.time if f.comoving else 1.0)
                hot = lum > 0
                if hot.any():
                    add("xray", projected_sums(pos[hot], lum[hot], h[hot], **opts)[0])
            if metals:
                add("z_w", projected_sums(pos, m, h, c["Metallicity"], **opts)[1])
        if cosmic_rays:  # the projected CR and thermal energies
            add("cr_w", projected_sums(pos, m, h, c["CosmicRaySpecificEnergy"], **opts)[1])
            add("u_w", projected_sums(pos, m, h, c["InternalEnergy"], **opts)[1])
    xray = sums["xray"] is not None
    if cosmic_rays:
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(sums["u_w"] > 0, sums["cr_w"] / sums["u_w"], 0.0)
        if np.any(ratio > 0):
            written.append(map_png(f"{prefix}_cosmic_rays.png", ratio, ext, cmap="magma",
                                   label="log10 E_CR / E_th (projected energies)",
                                   title=f"cosmic-ray to thermal energy, {f.stamp}",
                                   decades=4, **f.labels))
        else:
            notes.append("no cosmic rays in the gas yet: no cosmic-ray map")
    written.append(_surface_density_png(prefix, sums["column"], ext, f))
    if f.unit_free:
        notes.append("the scene has no physical units (UnitLength_in_cm, UnitMass_in_g, "
                     "UnitVelocity_in_cm_per_s = 1): no temperature, metallicity or X-ray "
                     "map, no phase diagram")
        return written, notes
    if not thermal:
        return written, notes + ["no InternalEnergy in the snapshot: no temperature map"]
    written.append(map_png(f"{prefix}_temperature.png",
                           weighted_mean(sums["column"], sums["t_w"]), ext,
                           label="log10 T [K] (mass-weighted)",
                           title=f"projected gas temperature, {f.stamp}", cmap="inferno",
                           **f.labels))
    if phase:
        # --- pass 3: the phase diagram's histogram on the ranges of pass 2 (widened by
        # 0.5 where all the gas has one value, as numpy's own ranges are)
        xr, yr = ([a - 0.5, b + 0.5] if a == b else [a, b] for a, b in (xr, yr))
        hist = np.zeros(PHASE_BINS)
        edges = None
        for c in chunks():
            if len(c.get("Coordinates", ())) == 0:
                continue
            temp = gas_temperatures(c, f.units)
            part, xe, ye = np.histogram2d(_phase_x(c, f, mean), np.log10(np.maximum(temp, 1e-300)),
                                          bins=PHASE_BINS, range=[xr, yr],
                                          weights=np.asarray(c["Masses"], np.float64))
            hist += part
            edges = (xe, ye)
        xlabel = "log10 rho / <rho_b>" if f.comoving else "log10 n_H [cm^-3]"
        written += _phase_diagram_files(f"{prefix}_phase_diagram", hist, *edges, xlabel,
                                        f.stamp)
        if xray:
            # luminosity per internal area -> per physical cm^2
            lum = sums["xray"] / (f.units.length_cm / f.units.hubble_param
                                  * (f.time if f.comoving else 1.0)) ** 2
            written.append(map_png(
                f"{prefix}_xray.png", lum, ext, cmap="cividis",
                label="log10 free-free surface brightness, T > 1e6 K [erg/s/cm^2]",
                title=f"X-ray-like emission (bremsstrahlung), {f.stamp}", decades=6,
                **f.labels))
        else:
            notes.append("no gas above 1e6 K: no X-ray map")
    else:
        notes.append("no Density in the snapshot: no phase diagram, no X-ray map")
    if metals:
        written.append(map_png(f"{prefix}_metallicity.png",
                               weighted_mean(sums["column"], sums["z_w"]), ext,
                               label="log10 Z (metal mass fraction, mass-weighted)",
                               title=f"projected mean gas metallicity, {f.stamp}",
                               cmap="viridis", **f.labels))
    elif "Metallicity" in have:
        notes.append("no metals in the gas yet: no metallicity map")
    return written, notes


def _surface_density_png(prefix, sigma, ext, f: Frame) -> str:
    if f.unit_free:
        label = "log10 column density [the scene's mass / length^2]"
    else:  # (M / h) / (L / h)^2 = h M / L^2
        label = f"log10 gas surface density [Msun/pc^2{', comoving' if f.comoving else ''}]"
        sigma = sigma * (f.units.mass_g / MSUN_G) / (f.units.length_cm / PC_CM) ** 2 \
            * f.units.hubble_param
    return map_png(f"{prefix}_gas_density.png", sigma, ext, label=label,
                   title=f"projected gas density, {f.stamp}", cmap="magma", **f.labels)


def _phase_diagram_files(prefix, hist, xe, ye, xlabel, stamp) -> list:
    """The mass-weighted temperature-density plane as PNG and its histogram as CSV."""
    fig = new_figure()
    ax = fig.add_subplot(1, 1, 1)
    shown = np.where(hist > 0, hist / hist.sum(), np.nan)
    im = ax.pcolormesh(xe, ye, np.log10(shown).T, cmap="viridis", shading="flat")
    fig.colorbar(im, ax=ax, label="log10 gas mass fraction per pixel")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("log10 T [K]")
    ax.set_title(f"gas phase diagram, {stamp}")
    png = save_png(fig, f"{prefix}.png")
    table = f"{prefix}.csv"
    lines = [f"# mass-weighted gas histogram: rows {xlabel} bins, columns log10 T bins",
             "# x_lo,x_hi,y edges: " + " ".join(f"{v:.4g}" for v in ye)]
    lines += [f"{xe[i]:.4g},{xe[i + 1]:.4g}," + ",".join(f"{v:.6g}" for v in hist[i])
              for i in range(hist.shape[0])]
    try:
        write_text_file(table, "\n".join(lines) + "\n")
    except OSError as exc:
        raise OutputError(f"{table}: cannot write the phase-diagram table "
                          f"({os_error_reason(exc)})") from None
    return [png, table]
