"""The distribution of shock strengths weighted by the energy they dissipate (the seed's
"shock strength distribution, weighted by dissipation rate"; Pfrommer et al. 2006,
fig. 8): from the ``MachNumber`` and ``EnergyDissipationRate`` of the gas in a snapshot
of a run with the ``shock_finder`` effect, the dissipation rate per logarithmic Mach
bin, dE/dt / d log10 M, summed over the shocked particles (MachNumber > 0), and the
number of particles per bin. The snapshot is read in chunks (bounded memory).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputFileError


@dataclass
class MachDistribution:
    edges: np.ndarray  # bin edges in M
    dissipation: np.ndarray  # dE/dt / d log10 M per bin (internal energy / time)
    particles: np.ndarray  # shocked particles per bin
    total_dissipation: float  # of all gas (internal units), shocked or not
    time: float
    redshift: float | None

    @property
    def centres(self) -> np.ndarray:
        return np.sqrt(self.edges[:-1] * self.edges[1:])

    @property
    def mean_log_mach(self) -> float:
        """The dissipation-weighted mean of log10 M (the characteristic Mach number is
        10 to this)."""
        w = self.dissipation
        return float(np.sum(w * np.log10(self.centres)) / w.sum()) if w.sum() > 0 else np.nan


def mach_distribution(path, *, mach_range=(1.0, 1.0e3), bins: int = 30,
                      rows: int = 1 << 21) -> MachDistribution:
    """The dissipation-weighted Mach-number distribution of a snapshot (file, set or
    snapdir): see the module docstring."""
    from ..io.snapshot_chunks import gas_has, snapshot_chunks, snapshot_header

    header, params, files = snapshot_header(path)
    for name in ("MachNumber", "EnergyDissipationRate"):
        if int(header["NumPart_Total"][0]) and not gas_has(files, name):
            raise InputFileError(f"{path}: the gas has no {name} (run with the shock_finder "
                                 f"effect in Physics)")
    edges = np.geomspace(mach_range[0], mach_range[1], bins + 1)
    dissipation = np.zeros(bins)
    particles = np.zeros(bins, dtype=np.int64)
    total = 0.0
    for chunk in snapshot_chunks(path, 0, ("MachNumber", "EnergyDissipationRate"), rows):
        m = np.asarray(chunk["MachNumber"], dtype=np.float64)
        rate = np.asarray(chunk["EnergyDissipationRate"], dtype=np.float64)
        total += float(rate.sum())
        shocked = m > 0
        dissipation += np.histogram(m[shocked], edges, weights=rate[shocked])[0]
        particles += np.histogram(m[shocked], edges)[0]
    dlog = np.diff(np.log10(edges))
    comoving = bool(params.get("ComovingIntegrationOn", 0))
    z = float(header["Redshift"]) if comoving else None
    return MachDistribution(edges, dissipation / dlog, particles, total,
                            float(header["Time"]), z)
