"""The ``gadgetpy`` command, run for real as a subprocess (``python -m gadgetpy``).

Contracts tested (DESIGN.md, "Command line"): ``check`` prints every resolved key with
its unit, default and origin; ``params`` (and ``--markdown``) list every declared key;
``--help`` works on the command and each subcommand. Bad input -- a bad parameter file,
a bad ``--set``, a bad command line, an initial-conditions file that is not HDF5 --
ends with exit status 2 and exactly one line ``gadgetpy: error: ...`` on stderr naming
the file or key, no traceback, and nothing written (no OutputDir). A run refuses to
replace an earlier run's snapshots unless OverwriteOutput is set, and leaves them
untouched. A tiny Sedov run prints progress lines and writes snapshots and the
energy/timings/cpu logs; ``gadgetpy ics`` writes an IC file that h5py reads and that a
run (without ICGenerator) starts from.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml

from gadgetpy.config import load_parameters
from gadgetpy.config.schema import CORE_PARAMETERS
from gadgetpy.ics import sedov, sod

ROOT = Path(__file__).resolve().parents[1]
GENERATOR_KEYS = ("ICGenerator", "GridSize", "SedovBlastEnergy", "SedovAmbientDensity",
                  "SedovAmbientPressure", "SedovInjectionNgb")


def gadgetpy(cwd, *args, timeout=300):
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.run([sys.executable, "-m", "gadgetpy", *map(str, args)], cwd=cwd,
                          env=env, capture_output=True, text=True, timeout=timeout)


def listing(d: Path) -> dict:
    """Every file under d with its size and mtime (to see that nothing was written)."""
    return {str(p.relative_to(d)): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in d.rglob("*")}


def assert_user_error(result, cwd, before, *needles, code=2):
    out = result.stdout + result.stderr
    assert "Traceback" not in out, out
    assert result.returncode == code, (result.returncode, out)
    lines = result.stderr.splitlines()
    assert len(lines) == 1, f"stderr is not one line: {result.stderr!r}"
    assert lines[0].startswith("gadgetpy: error: "), lines[0]
    for needle in needles:
        assert str(needle) in lines[0], f"{needle!r} not in {lines[0]!r}"
    assert not (cwd / "out").exists(), "OutputDir was created"
    assert listing(cwd) == before, "files were written or changed"
    return lines[0]


def file_scene(scene, **changes):
    """The tiny scene without its generator, reading InitCondFile instead."""
    data = {k: v for k, v in scene.items() if k not in GENERATOR_KEYS}
    data.update(changes)
    return data


# ----------------------------------------------------------------------- help, check, params
@pytest.mark.parametrize("args", [["--help"], ["-h"], ["check", "--help"], ["ics", "--help"],
                                  ["params", "--help"]], ids=" ".join)
def test_help(tmp_path, args):
    r = gadgetpy(tmp_path, *args)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("usage: gadgetpy") and r.stderr == ""
    if args[0] != "params":
        assert "--set" in r.stdout
    assert listing(tmp_path) == {}


def test_check_prints_every_key_with_unit_default_and_source(tmp_path, write_scene):
    path = write_scene()
    r = gadgetpy(tmp_path, "check", path.name, "--set", "CourantFac=0.2")
    assert r.returncode == 0, r.stderr
    assert r.stderr == ""
    expected = load_parameters(str(path), ["CourantFac=0.2"])
    lines = {ln.split()[0]: ln for ln in r.stdout.splitlines() if ln and not ln.startswith("#")}
    assert set(lines) == set(expected.definitions), "check must print exactly every key"
    for name, p in expected.definitions.items():
        line = lines[name]
        assert "=" in line and "(default " in line, line
        if p.unit:
            assert f"[{p.unit}]" in line, line
        assert line.rstrip().endswith(expected.sources[name] + ")"), line
    assert "(default 32; file)" in lines["GridSize"] and "= 8" in lines["GridSize"]
    assert "= 0.2" in lines["CourantFac"] and lines["CourantFac"].endswith("--set)")
    assert "= cubic_spline" in lines["SPHKernel"] and lines["SPHKernel"].endswith("default)")
    assert "(default (required); file)" in lines["TimeMax"] and "[time]" in lines["TimeMax"]
    verdict = r.stdout.splitlines()[-1]
    assert verdict.startswith(f"# {path.name}: valid, {len(expected.sources)} parameters")
    assert "1 from --set" in verdict and "Physics: [" in verdict
    assert not (tmp_path / "out").exists()


def _declared():
    return ([p.name for p in CORE_PARAMETERS] + [p.name for p in sedov.PARAMETERS]
            + [p.name for p in sod.PARAMETERS])


def test_params_lists_every_key(tmp_path):
    r = gadgetpy(tmp_path, "params")
    assert r.returncode == 0, r.stderr
    starts = {ln.split(" ", 1)[0] for ln in r.stdout.splitlines()}
    for name in _declared():
        assert name in starts, name
    assert "CourantFac (float, default 0.15; > 0, <= 1)" in r.stdout
    assert "# ICGenerator: sedov" in r.stdout and "# ICGenerator: sod" in r.stdout
    r = gadgetpy(tmp_path, "params", "--markdown")
    assert r.returncode == 0, r.stderr
    rows = [ln for ln in r.stdout.splitlines() if ln.startswith("| `")]
    assert {ln.split("`")[1] for ln in rows} >= set(_declared())
    assert all(ln.endswith(" |") for ln in rows)
    assert listing(tmp_path) == {}


def test_params_markdown_rows_have_six_cells():
    from gadgetpy.config.docs import format_all

    rows = [ln for ln in format_all(markdown=True).splitlines() if ln.startswith("| `")]
    # a cell boundary is a '|' not escaped as '\|'
    bad = [ln for ln in rows if ln.replace("\\|", "").count("|") != 7]
    assert not bad, bad


# ----------------------------------------------------------------------- bad input
BAD = [
    # (id, changes to the scene file or raw text, command line after `gadgetpy`, needles)
    ("unknown-key", {"DesNumNbg": 32}, ["scene.yml"], ["scene.yml", "DesNumNbg", "DesNumNgb"]),
    ("wrong-type", {"GridSize": 8.5}, ["scene.yml"], ["scene.yml", "GridSize", "integer"]),
    ("time-order", {"TimeMax": -1.0}, ["scene.yml"], ["scene.yml", "TimeMax", "TimeBegin"]),
    ("time-order-check", {"TimeMax": -1.0}, ["check", "scene.yml"], ["scene.yml", "TimeMax"]),
    ("not-available", {"Physics": ["hydro", "magnetic_fields"]}, ["scene.yml"],
     ["scene.yml", "magnetic_fields", "not available yet"]),
    ("malformed-yaml", "TimeBegin: 0.0\nPhysics: [hydro\n", ["scene.yml"],
     ["scene.yml", "not valid YAML", "line"]),
    ("duplicate-key", "TimeBegin: 0.0\nTimeMax: 1.0\nTimeMax: 2.0\n", ["check", "scene.yml"],
     ["scene.yml", "TimeMax", "lines 2 and 3"]),
    ("missing-file", None, ["nothere.yml"], ["nothere.yml", "not found"]),
    ("missing-file-check", None, ["check", "nothere.yml"], ["nothere.yml", "not found"]),
    ("set-without-equals", {}, ["scene.yml", "--set", "Foo"], ["--set", "Foo", "KEY=VALUE"]),
    ("set-unknown-key", {}, ["scene.yml", "--set", "Foo=1"], ["unknown key Foo"]),
    ("set-wrong-type", {}, ["scene.yml", "--set", "CourantFac=fast"],
     ["--set", "CourantFac", "not a number"]),
    ("second-positional", {}, ["scene.yml", "extra.yml"], ["extra.yml"]),
    ("second-positional-check", {}, ["check", "scene.yml", "extra.yml"], ["extra.yml"]),
    ("unknown-option", {}, ["scene.yml", "--bogus"], ["--bogus"]),
    ("check-without-file", {}, ["check"], ["params"]),
    ("ics-without-InitCondFile", {}, ["ics", "scene.yml"], ["scene.yml", "InitCondFile"]),
]


@pytest.mark.parametrize("content, args, needles", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_input_one_line_exit_2_nothing_written(tmp_path, write_scene, content, args,
                                                  needles):
    if isinstance(content, str):
        write_scene(text=content)
    elif content is not None:
        write_scene(content)
    before = listing(tmp_path)
    assert_user_error(gadgetpy(tmp_path, *args), tmp_path, before, *needles)


def test_list_as_key_is_a_user_error(tmp_path, write_scene):
    write_scene(text="[TimeBegin, TimeMax]: 0\nTimeMax: 1\n")
    before = listing(tmp_path)
    assert_user_error(gadgetpy(tmp_path, "scene.yml"), tmp_path, before, "scene.yml")


def test_huge_integer_is_a_user_error(tmp_path, write_scene):
    text = write_scene().read_text().replace("BoxSize: 1.0", "BoxSize: 1" + "0" * 400)
    write_scene(text=text)
    before = listing(tmp_path)
    assert_user_error(gadgetpy(tmp_path, "scene.yml"), tmp_path, before, "BoxSize")


def test_ic_file_not_hdf5(tmp_path, write_scene, scene):
    (tmp_path / "ics.hdf5").write_bytes(b"\x89GARBAGE, not HDF5\x00" * 64)
    write_scene(base=file_scene(scene, InitCondFile="ics.hdf5"))
    before = listing(tmp_path)
    assert_user_error(gadgetpy(tmp_path, "scene.yml"), tmp_path, before, "ics.hdf5",
                      "not an HDF5 file")


def test_ic_file_missing(tmp_path, write_scene, scene):
    write_scene(base=file_scene(scene, InitCondFile="nothere"))
    before = listing(tmp_path)
    assert_user_error(gadgetpy(tmp_path, "scene.yml"), tmp_path, before, "nothere")


def test_earlier_snapshots_are_not_replaced(tmp_path, write_scene):
    write_scene()
    (tmp_path / "out").mkdir()
    old = tmp_path / "out" / "snapshot_000.hdf5"
    old.write_bytes(b"an earlier run's snapshot")
    before = listing(tmp_path)
    r = gadgetpy(tmp_path, "scene.yml")
    out = r.stdout + r.stderr
    assert "Traceback" not in out
    assert r.returncode != 0
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("gadgetpy: error: "), r.stderr
    assert "OverwriteOutput" in lines[0] and "out" in lines[0] and "snapshot_000" in lines[0]
    assert old.read_bytes() == b"an earlier run's snapshot"
    assert listing(tmp_path) == before, "the earlier run's directory was changed"


# ----------------------------------------------------------------------- real runs
def _data_rows(path):
    rows = [ln.split() for ln in path.read_text().splitlines() if ln and not ln.startswith("#")]
    return [[float(x) for x in row] for row in rows]


def _check_run_outputs(out: Path, result, npart=512, nsnap=3):
    assert result.returncode == 0, result.stdout + result.stderr
    assert "Traceback" not in result.stdout + result.stderr
    snaps = sorted(out.glob("snapshot_*.hdf5"))
    assert [s.name for s in snaps] == [f"snapshot_{k:03d}.hdf5" for k in range(nsnap)]
    for s in snaps:
        with h5py.File(s, "r") as f:
            assert f["Header"].attrs["NumPart_ThisFile"][0] == npart
            assert f["PartType0/Coordinates"].shape == (npart, 3)
            assert np.all(np.isfinite(f["PartType0/Density"][...]))
    energy = _data_rows(out / "energy.txt")
    assert len(energy) >= 2 and all(len(row) == 12 for row in energy)
    assert energy[0][0] == 0.0 and energy[-1][0] == pytest.approx(0.002)
    assert np.all(np.isfinite(energy))
    timings = _data_rows(out / "timings.txt")
    assert len(timings) >= 1 and len({len(r) for r in timings}) == 1
    assert "Step 1" in (out / "cpu.txt").read_text()
    # memory.txt: after the first forces, at each snapshot, at the end; the peak is the
    # high-water mark, above the start and the current use; the particle fields of
    # 512 gas particles take a few hundred bytes each
    memory = np.array(_data_rows(out / "memory.txt"))
    assert memory.shape == (nsnap + 2, 8) and np.all(memory[:, 2] == npart)
    start, rss, peak = memory[:, 3], memory[:, 4], memory[:, 5]
    assert np.all(peak >= rss - 1e-9) and np.all(peak >= start) and np.all(np.diff(peak) >= 0)
    assert 100 < memory[-1, 7] / npart < 1000
    assert "bytes per particle" in result.stdout
    assert not list(out.glob("*.tmp*")), "temporary files left behind"


def test_tiny_run(tmp_path, write_scene):
    write_scene()
    r = gadgetpy(tmp_path, "scene.yml")
    progress = [ln for ln in r.stdout.splitlines() if ln.startswith("step")]
    assert progress, r.stdout
    for line in progress:
        assert "active" in line and "ETA" in line, line
    _check_run_outputs(tmp_path / "out", r)


def test_ics_then_run_from_the_file(tmp_path, write_scene, scene):
    write_scene({"InitCondFile": "ics/sedov_ics"})
    r = gadgetpy(tmp_path, "ics", "scene.yml")
    assert r.returncode == 0, r.stdout + r.stderr
    ic = tmp_path / "ics" / "sedov_ics.hdf5"
    assert str(Path("ics") / "sedov_ics.hdf5") in r.stdout
    assert not (tmp_path / "out").exists(), "`gadgetpy ics` must not create OutputDir"
    with h5py.File(ic, "r") as f:
        assert list(f["Header"].attrs["NumPart_Total"]) == [512, 0, 0, 0, 0, 0]
        assert f["PartType0/Coordinates"].shape == (512, 3)
        assert f["PartType0/ParticleIDs"].shape == (512,)
        u = f["PartType0/InternalEnergy"][...]
        assert np.all(u > 0) and u.max() > 1e3 * np.median(u)  # the blast is in the file
        assert f["Header"].attrs["BoxSize"] == 1.0
    (tmp_path / "run.yml").write_text(yaml.safe_dump(
        file_scene(scene, InitCondFile="ics/sedov_ics")))
    r = gadgetpy(tmp_path, "run.yml", "--quiet")
    _check_run_outputs(tmp_path / "out", r)
    assert not [ln for ln in r.stdout.splitlines() if ln.startswith("step")], "--quiet"


def test_the_first_run_after_installing_says_it_compiles(tmp_path):
    """The notice about the one-off numba compilation is printed only when numba's cache
    has no tree kernels yet."""
    from gadgetpy.cli import _kernels_compiled_before
    from gadgetpy.tree.octree import sort_order

    assert not _kernels_compiled_before(str(tmp_path))
    (tmp_path / "octree._build-36.py311.nbi").write_bytes(b"")
    assert _kernels_compiled_before(str(tmp_path))
    sort_order(np.random.default_rng(1).random((64, 3)))  # compiles (or loads) the tree
    assert _kernels_compiled_before()


@pytest.mark.parametrize("scene, small, large", [
    ("treepm_box", ["NumParticles=20000"], ["NumParticles=150000"]),
    ("halo_1e10", ["NumGasParticles=2000", "NumHaloParticles=2000"],
     ["NumGasParticles=15000", "NumHaloParticles=15000"]),
])
def test_check_predicts_the_memory_of_a_run(scene, small, large, tmp_path):
    """gadgetpy check's predicted peak against the peak the runs' memory.txt measure, in
    processes of their own: the growth from a small to a large run within 20 % (what the
    particles cost; the fixed part, the libraries' mapping, differs between installations:
    check measures it in its own process, and scripts/bench_memory.py finds the whole
    prediction within 0.92-1.13 of the peak here), and the large run's peak within a
    factor 1.5."""
    import re
    import subprocess
    import sys

    import numpy as np

    path = os.path.join(ROOT, "parameterfiles", f"{scene}.yml")
    env = dict(os.environ, NUMBA_NUM_THREADS="1")

    def predicted(sets):
        args = [a for s in sets + ["TimeMax=0.002"] for a in ("--set", s)]
        check = subprocess.run([sys.executable, "-m", "gadgetpy", "check", path, *args],
                               capture_output=True, text=True, env=env)
        assert check.returncode == 0, check.stderr
        return float(re.search(r"peak about (\d+) MiB on one rank", check.stdout).group(1))

    def measured(sets, out):
        args = [a for s in sets + ["TimeMax=0.002"] for a in ("--set", s)]
        run = subprocess.run([sys.executable, "-m", "gadgetpy", path, "--quiet", "--set",
                              f"OutputDir={out}", *args], capture_output=True, text=True,
                             env=env)
        assert run.returncode == 0, run.stderr
        return np.loadtxt(out / "memory.txt", ndmin=2)[:, 5].max()

    measured(small, tmp_path / "warm")  # compiles what is not cached (compiling raises the peak)
    low, high = measured(small, tmp_path / "small"), measured(large, tmp_path / "large")
    p_low, p_high = predicted(small), predicted(large)
    assert p_high - p_low == pytest.approx(high - low, rel=0.2)
    assert 1 / 1.5 < p_high / high < 1.5


def test_memory_peak_is_the_run_s_own_when_started_from_a_large_process(tmp_path):
    """Linux carries ru_maxrss over execve from the starting process: a run started from
    one holding 600 MiB must still report its own peak (VmHWM), not 600 MiB."""
    import subprocess
    import sys

    import numpy as np

    held = np.ones(80_000_000)  # 610 MiB in this process
    held[::4096] = 2.0  # touched: resident
    scene = os.path.join(ROOT, "parameterfiles", "sedov.yml")
    run = subprocess.run([sys.executable, "-m", "gadgetpy", scene, "--quiet", "--set",
                          f"OutputDir={tmp_path}", "--set", "GridSize=8", "--set",
                          "TimeMax=0.001"], capture_output=True, text=True,
                         env=dict(os.environ, NUMBA_NUM_THREADS="1"))
    assert run.returncode == 0, run.stderr
    peak = np.loadtxt(tmp_path / "memory.txt", ndmin=2)[:, 5].max()
    assert peak < 0.8 * held.nbytes / 2**20
    del held
