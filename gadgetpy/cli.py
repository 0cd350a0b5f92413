"""The ``gadgetpy`` command.

    gadgetpy                       run the built-in demo (3D Sedov blast) into ./gadgetpy_demo/
    gadgetpy PARAMS.yml            run a scene (also under mpirun)
    gadgetpy check PARAMS.yml      validate and print every resolved parameter
    gadgetpy ics PARAMS.yml        write the scene's initial conditions to InitCondFile
    gadgetpy params                list every parameter gadgetpy knows
    gadgetpy fof SNAPSHOT          friends-of-friends groups -> fof_tab_NNN.hdf5
    gadgetpy plot SNAPSHOT         gas, temperature, metallicity, X-ray maps, phase diagram, mass function (PNG)

``--set KEY=VALUE`` overrides a key on any subcommand. Bad input ends with one
line on stderr and exit status 2; a failed output with 3; a run that became
unphysical with 4.
"""

from __future__ import annotations

import os
import sys

from . import __version__
from .errors import CommandParser, UserError

SUBCOMMANDS = ("check", "ics", "params", "convert", "fof", "plot", "analyse", "bench")
DEMO_PARAMS = os.path.join(os.path.dirname(__file__), "scenes", "demo_sedov.yml")


def _add_set(parser):
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="KEY=VALUE", help="override a parameter (repeatable)")
    parser.add_argument("--config", dest="config", action="append", default=[],
                        metavar="OPTIONS", help="GADGET-4 compile-time options for a GADGET "
                        "param.txt, e.g. \"PERIODIC PMGRID=128 SELFGRAVITY\" (instead of a "
                        "Config.sh beside it; repeatable)")


def _run_parser():
    p = CommandParser(prog="gadgetpy", description="Run a gadgetpy scene (with no PARAMS: the "
                "built-in demo). Subcommands: " + ", ".join(SUBCOMMANDS) + " (see "
                "`gadgetpy SUBCOMMAND --help`).")
    p.add_argument("params", nargs="?", help="parameter file (YAML, or GADGET's param.txt)")
    p.add_argument("--version", action="version", version=f"gadgetpy {__version__}")
    _add_set(p)
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument("--check-invariants", action="store_true",
                   help="check after every step that trees hold each particle once, masses are "
                        "conserved, time bins are consistent and no field is non-finite")
    start = p.add_mutually_exclusive_group()
    start.add_argument("--restart", action="store_true",
                       help="continue from the newest complete restart set in OutputDir")
    start.add_argument("--from-snapshot", type=int, metavar="N", default=None,
                       help="start from snapshot N in OutputDir (GADGET-4's restart flag 2)")
    return p


def _load(path, overrides, config=(), quiet=False):
    """The resolved parameters; every rank reads the file, and a rank's error is raised on
    all of them together (printed once, by rank 0), as are the notes on a GADGET
    param.txt (its Config.sh options, the keys ignored) unless ``quiet``."""
    from .config import load_parameters
    from .errors import agree_on_failure
    from .parallel.comm import world

    try:
        params, failure = load_parameters(path, overrides, config), None
    except UserError as e:
        params, failure = None, ((0,), e)
    agree_on_failure(world(), failure)
    if not quiet and _world_rank() == 0:
        for note in params.notes:
            print(f"gadgetpy: {note}", flush=True)
    return params


def _kernels_compiled_before(where: str | None = None) -> bool:
    """Whether numba's cache (directory ``where``, default the one numba uses for
    ``tree/octree.py``) holds the tree kernels that every run compiles: the first run
    after installing compiles all kernels (one to two minutes), later runs load them."""
    import glob

    if where is None:
        from .tree.octree import node_max

        try:
            where = node_max._cache._cache_path
        except AttributeError:  # a numba without this layout: say nothing
            return True
    return bool(glob.glob(os.path.join(where, "octree.*.nbi")))


def cmd_run(args) -> int:
    from .simulation import Simulation

    demo = args.params is None
    if demo and (args.restart or args.from_snapshot is not None):
        raise UserError("--restart and --from-snapshot need a parameter file")
    params = _load(DEMO_PARAMS if demo else args.params, args.overrides, args.config,
                   args.quiet)
    if demo and _world_rank() == 0:
        print(f"gadgetpy: no parameter file given; running the built-in demo "
              f"({DEMO_PARAMS}) into {params.OutputDir}/", flush=True)
    if not args.quiet and _world_rank() == 0 and not _kernels_compiled_before():
        print("gadgetpy: compiling the numba kernels: the first run after installing takes "
              "one to two minutes longer (later runs load them from numba's cache)", flush=True)
    if args.restart:
        sim = Simulation.from_restart(params, quiet=args.quiet,
                                      check_invariants=args.check_invariants)
        summary = sim.run()
    elif args.from_snapshot is not None:
        from .ics.load import snapshot_state
        from .parallel.comm import world

        # each rank reads its share of the snapshot
        params, parts, u, header, number = snapshot_state(params, args.from_snapshot, world())
        sim = Simulation(params, parts, initial_u=u, header=header, quiet=args.quiet,
                         check_invariants=args.check_invariants)
        sim.continue_numbering(number + 1)
        summary = sim.run()
    else:
        from .run import simulate

        sim = simulate(params, quiet=args.quiet, check_invariants=args.check_invariants)
        summary = sim.summary
    gas = None
    if params.DemoImage and not summary["stopped_early"]:
        import numpy as np

        p = sim.p
        pieces = sim.comm.allgather((p.pos[:p.ngas], p.mass[:p.ngas], p.smoothing_length))
        gas = [np.concatenate(column) for column in zip(*pieces)]
    if sim.comm.rank != 0:  # one report per run, not per rank
        return 0
    if summary["stopped_early"]:
        print(f"gadgetpy: stopped at step {summary['steps']}, t = {sim.time:.6g}; restart files "
              f"in {params.OutputDir}/restartfiles (continue with --restart)", flush=True)
        return 0
    print(f"gadgetpy: finished {summary['steps']} steps in {summary['wall']:.1f} s; "
          f"{len(summary['snapshots'])} snapshots in {params.OutputDir}/, logs "
          f"energy.txt, timings.txt, cpu.txt, memory.txt", flush=True)
    if sim.last_memory is not None:
        m = sim.last_memory
        print(f"gadgetpy: memory: peak {m['peak_rss_mb']:.0f} MB resident over "
              f"{sim.comm.size} rank(s), {m['start_rss_mb']:.0f} MB at the start; "
              f"{m['peak_bytes_per_particle']:.0f} bytes per particle above it "
              f"({m['particle_field_bytes'] / max(m['particles'], 1):.0f} in particle "
              f"fields)", flush=True)
    if gas is not None:
        from .analysis.maps import save_density_slice_png

        path = os.path.join(params.OutputDir, params.DemoImage)
        save_density_slice_png(path, *gas, box=params.BoxSize, periodic=bool(params.Periodic),
                               title=f"gas density, z-slice, t = {sim.time:.4g}")
        print(f"gadgetpy: density slice of the final state: {path}", flush=True)
    return 0


def cmd_check(argv) -> int:
    p = CommandParser(prog="gadgetpy check", description="Validate a parameter file and print "
                "every resolved parameter with its unit and default.")
    p.add_argument("params")
    _add_set(p)
    args = p.parse_args(argv)
    params = _load(args.params, args.overrides, args.config, quiet=True)
    from .config.docs import format_resolved

    for note in params.notes:
        print(f"# {note}")
    print(format_resolved(params))
    sources = list(params.sources.values())
    counts = {s: sources.count(s) for s in ("file", "--set", "default")}
    derived = len(sources) - sum(counts.values())  # set from another key (e.g. PMGridPerICGrid)
    from . import simulation  # noqa: F401  (what a run imports: the base of the prediction)
    from .effects.registry import effect_modules
    from .io.memory import particle_counts, predicted_peak_mib, resident_bytes

    effect_modules(params.Physics)
    base = resident_bytes() / 2**20  # before particle_counts may make the ICs
    n = particle_counts(params)
    if n is None:
        print("# memory: the particle numbers are not known before the run (no initial "
              "conditions to read): no prediction")
    else:
        one = predicted_peak_mib(params, n, base)
        eight = predicted_peak_mib(params, n, base, ranks=8)
        print(f"# memory: {n[0]} gas and {n[1]} other particles: peak about {one:.0f} MiB on "
              f"one rank, {eight:.0f} MiB per rank on 8 "
              f"(a fit to this machine kind's runs, docs/speed/memory.txt; ghosts and "
              f"imbalance not counted)")
    print(f"# {args.params}: valid, {len(sources)} parameters ({counts['file']} from the file, "
          f"{counts['--set']} from --set, {derived} derived, {counts['default']} defaults); "
          f"Physics: [{', '.join(params.Physics)}]")
    return 0


def cmd_ics(argv) -> int:
    p = CommandParser(prog="gadgetpy ics", description="Create the initial conditions of a scene "
                "with its ICGenerator and write them to InitCondFile (GADGET-4 HDF5).")
    p.add_argument("params")
    _add_set(p)
    args = p.parse_args(argv)
    params = _load(args.params, args.overrides, args.config)
    from .ics.write import write_initial_conditions

    from .parallel.comm import world

    comm = world()  # under mpirun every rank makes its share and groups of ranks write
    paths = write_initial_conditions(params, comm)
    if comm.rank == 0:
        print(f"gadgetpy: wrote initial conditions {', '.join(paths)}")
    return 0


def cmd_params(argv) -> int:
    p = CommandParser(prog="gadgetpy params", description="List every parameter gadgetpy knows.")
    p.add_argument("--markdown", action="store_true", help="as docs/parameters.md")
    args = p.parse_args(argv)
    from .config.docs import format_all

    print(format_all(markdown=args.markdown), end="")
    return 0


def cmd_convert(argv) -> int:
    p = CommandParser(prog="gadgetpy convert", description="Write a GADGET parameter file "
                "(param.txt, with the Config.sh beside it or --config) as a gadgetpy YAML "
                "file on stdout, each key with its help line.")
    p.add_argument("params", help="GADGET parameter file (Key value lines)")
    _add_set(p)
    args = p.parse_args(argv)
    from .config.gadget_text import looks_like_gadget_text, yaml_text
    from .config.load import parse_overrides, read_parameter_file, resolve

    raw, notes = read_parameter_file(args.params, args.config)
    with open(args.params, encoding="utf-8") as f:
        if not looks_like_gadget_text(f.read()):
            raise UserError(f"{args.params}: not a GADGET Key-value parameter file (YAML "
                            f"already?)")
    raw.update(parse_overrides(args.overrides))
    params = resolve(raw, where=args.params, path=args.params)  # the YAML must be valid
    print(yaml_text(args.params, raw, notes, params.definitions), end="")
    return 0


def cmd_analyse(argv) -> int:
    from .analysis.analyse_command import analyse_command

    return analyse_command(argv)


def cmd_fof(argv) -> int:
    from .analysis.fof_command import fof_command

    return fof_command(argv)


def cmd_plot(argv) -> int:
    from .analysis.plots import plot_command

    return plot_command(argv)


def cmd_bench(argv) -> int:
    if argv and argv[0] == "accuracy":
        from .bench.accuracy import accuracy_command

        return accuracy_command(argv[1:])
    raise UserError("gadgetpy bench: the only benchmark is `gadgetpy bench accuracy`")


def _world_rank() -> int:
    """This process's rank (0 without MPI): an error every rank raised together
    (``collective``) is printed by rank 0 only."""
    from .parallel.comm import world

    return world().rank


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        if argv and argv[0] in SUBCOMMANDS:
            return {"check": cmd_check, "ics": cmd_ics, "params": cmd_params,
                    "convert": cmd_convert, "fof": cmd_fof, "plot": cmd_plot,
                    "analyse": cmd_analyse, "bench": cmd_bench}[argv[0]](argv[1:])
        return cmd_run(_run_parser().parse_args(argv))
    except UserError as e:
        if not getattr(e, "collective", False) or _world_rank() == 0:
            print(f"gadgetpy: error: {e}", file=sys.stderr, flush=True)
        return e.exit_code
    except KeyboardInterrupt:
        print("gadgetpy: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `gadgetpy check x.yml | head`
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        return 0
