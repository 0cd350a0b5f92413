"""What a run's processes hold in memory, for ``memory.txt``: the resident set now
(``/proc/self/statm``) and its high-water mark (``VmHWM``, else ``getrusage``'s
``ru_maxrss``), as the operating system counts them, which is what a batch system's
memory limit is held to."""

from __future__ import annotations

import os

try:
    import resource
except ImportError:  # not on Windows
    resource = None


def resident_bytes() -> float:
    """The resident set size of this process now, in bytes (0 where unknown)."""
    try:
        with open("/proc/self/statm", encoding="ascii") as f:
            return float(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError, AttributeError):
        return 0.0


def peak_resident_bytes() -> float:
    """The largest resident set size of this process so far, in bytes: the high-water
    mark of its own address space (``VmHWM`` of /proc/self/status). Not ``ru_maxrss``
    where there is a choice: Linux carries that over ``execve`` from the process that
    started this one, so a run started from a large process (a notebook, a test runner)
    would report that process's memory as its own peak."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return max(float(line.split()[1]) * 1024.0, resident_bytes())
    except (OSError, ValueError, IndexError):
        pass
    if resource is None:
        return resident_bytes()
    return max(float(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) * 1024.0,
               resident_bytes())


def memory_report(sim) -> dict:
    """memory.txt's columns now, summed over ranks (collective). The bytes per particle
    are those of the peak above the resident set at the run's start (the interpreter,
    numpy, numba, MPI and HDF5 libraries: about 240 MB per rank here, whatever the run's
    size)."""
    import numpy as np

    local = np.array([sim.start_resident_bytes, resident_bytes(), peak_resident_bytes(),
                      sim.p.n, sim.p.nbytes], float)
    start, rss, peak, n, nbytes = sim.comm.allreduce_sum(local)
    return {"time": sim.time, "step": sim.step_count, "particles": int(n),
            "start_rss_mb": start / 2**20, "rss_mb": rss / 2**20, "peak_rss_mb": peak / 2**20,
            "peak_bytes_per_particle": (peak - start) / max(n, 1.0),
            "particle_field_bytes": nbytes}


# --- the prediction before a run (``gadgetpy check``) ---------------------------------
# Peak resident memory of one rank: what the process holds once it has imported the
# run's modules (measured by the predicting process itself, as libraries map
# differently on different machines and installations), plus a fit to runs on this
# machine kind (Linux x86-64, the pinned stack, NUMBA_NUM_THREADS=1;
# scripts/bench_memory.py, docs/speed/memory.txt): a fixed part by the solvers a run uses
# (the compiled kernels it loads, FFT plans, first work arrays), bytes per particle by
# type, bytes per PM cell. Here the imports hold 119 MiB.
OVERHEAD_MIB = {"hydro": 69.0, "gravity": 83.0, "both": 101.0}
BYTES_PER_GAS = {"hydro": 599.0, "both": 715.0}  # with SPH alone; with SPH and gravity
BYTES_PER_OTHER = 633.0  # dark matter, stars, sinks under gravity
BYTES_PER_EFFECTS_GAS = 330.0  # cooling, star formation, winds: their fields and work
BYTES_PER_MESH_CELL = 52.7  # the PM mesh: density, its transform, potential, forces
# the cosmological IC generator (Zel'dovich / 2LPT displacement fields on the particle
# grid) leaves its high-water mark behind: per gas particle and fixed
COSMOLOGICAL_ICS_BYTES_PER_GAS = 910.0
COSMOLOGICAL_ICS_MIB = 37.0


def particle_counts(params):
    """(gas, other, peak) for a run of ``params``: the particle numbers it starts with,
    from InitCondFile's header or from the ICGenerator (its ``particle_counts`` where it
    has one, otherwise by making the initial conditions here, whose high-water mark in MiB
    is then ``peak``, else None); None where the numbers cannot be known."""
    import importlib

    from ..errors import UserError

    try:
        if params.ICGenerator is not None:
            from ..ics.registry import GENERATORS

            module = importlib.import_module(GENERATORS[params.ICGenerator])
            if hasattr(module, "particle_counts"):
                return (*module.particle_counts(params), None)
            parts = module.generate(params)[0]
            counts = parts.count_by_type()
            return int(counts[0]), int(counts[1:].sum()), peak_resident_bytes() / 2**20
        from .snapshot_chunks import snapshot_header

        header, _, _ = snapshot_header(params.InitCondFile)
        total = header["NumPart_Total"]
        return int(total[0]), int(sum(total[1:])), None
    except (UserError, OSError, KeyError, ValueError):
        return None


def predicted_peak_mib(params, counts, base_mib: float, ranks: int = 1) -> float:
    """The peak resident memory (MiB) of each of ``ranks`` ranks for a run of ``params``
    with ``counts`` = (gas, other, peak) from :func:`particle_counts`: the model above,
    or on one rank the high-water mark of making the initial conditions where that was
    measured and is higher (an IC generator's own tables can set a run's peak); ghosts
    and imbalance not counted. ``base_mib``: the memory of a process that has imported the
    run's modules (``gadgetpy check`` measures its own)."""
    physics = set(params.Physics)
    hydro, gravity = "hydro" in physics, "gravity" in physics
    kind = "both" if hydro and gravity else ("hydro" if hydro else "gravity")
    gas, other = counts[0], counts[1]
    ics_peak = counts[2] if len(counts) > 2 and ranks == 1 else None
    per_rank = (base_mib + OVERHEAD_MIB[kind]) * 2**20
    if hydro:
        per_gas = BYTES_PER_GAS[kind]
        if physics & {"cooling", "star_formation", "winds", "metals", "cosmic_rays",
                      "conduction", "shock_finder"}:
            per_gas += BYTES_PER_EFFECTS_GAS
        per_rank += gas * per_gas / ranks
    per_rank += other * BYTES_PER_OTHER / ranks
    if params.ICGenerator == "cosmological":
        per_rank += COSMOLOGICAL_ICS_MIB * 2**20 + gas * COSMOLOGICAL_ICS_BYTES_PER_GAS / ranks
    if gravity and params.PMGRID > 0:
        per_rank += params.PMGRID**3 * BYTES_PER_MESH_CELL / ranks
    return max(per_rank / 2**20, ics_peak or 0.0)
