"""The effect seam (gadgetpy/effects/base.py): a do-nothing effect changes nothing, an
effect a scene does not name is never imported, and particles that change type or are
spawned keep mass, momentum and IDs through the run, --check-invariants and a restart."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from gadgetpy.config import resolve
from gadgetpy.effects import registry
from gadgetpy.effects.registry import EffectEntry
from gadgetpy.io.logs import read_energy
from gadgetpy.run import simulate
from snapshot_compare import assert_same_snapshots

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

# a small Evrard collapse: SPH and gravity, individual steps, wake-ups
EVRARD = dict(ICGenerator="evrard", GridSize=8, Physics=["hydro", "gravity"], Periodic=False,
              GravityConstantInternal=1.0, UnitLength_in_cm=1.0, UnitMass_in_g=1.0,
              UnitVelocity_in_cm_per_s=1.0, TimeBegin=0.0, TimeMax=0.25, MaxSizeTimestep=0.02,
              SofteningComovingClass0=0.04, TimeOfFirstSnapshot=0.0, TimeBetSnapshot=0.1,
              DesNumNgb=32)


@pytest.fixture
def register(monkeypatch):
    def add(name, module):
        monkeypatch.setitem(registry.EFFECTS, name, EffectEntry(name, module, "a test effect"))
    return add


def test_do_nothing_effect_leaves_the_run_bitwise_identical(tmp_path, register):
    plain = simulate(dict(EVRARD, OutputDir=str(tmp_path / "plain")))
    register("nothing", "effect_nothing")
    with_it = simulate(dict(EVRARD, OutputDir=str(tmp_path / "nothing"),
                            Physics=["hydro", "gravity", "nothing"]), check_invariants=True)
    assert plain.step_count == with_it.step_count > 10
    assert_same_snapshots(tmp_path / "plain", tmp_path / "nothing")
    ea, eb = read_energy(tmp_path / "plain"), read_energy(tmp_path / "nothing")
    assert set(eb) == set(ea) | {"nothing_energy"}
    for column, values in ea.items():
        np.testing.assert_array_equal(eb[column], values, err_msg=column)
    effect = with_it.effects[0]
    assert effect.calls["start"] == 1
    steps = with_it.step_count
    for hook in ("start_of_step", "source_terms", "timestep_limit", "change_particles"):
        assert effect.calls[hook] >= steps, hook
    assert effect.calls["end_of_step"] == steps
    assert effect.calls["energies"] == len(ea["time"])
    assert len((tmp_path / "nothing" / "nothing.txt").read_text().splitlines()) == steps + 1
    # the effect's particle fields followed the particles through every sort
    assert np.all(with_it.p.nothing_marker == 1.0)


def test_effects_a_scene_does_not_name_are_never_imported(tmp_path, write_scene):
    scene = write_scene({"OutputDir": str(tmp_path / "out")})
    code = f"""
import sys
sys.path.insert(0, {str(HERE)!r})
from gadgetpy.effects import registry
from gadgetpy.effects.registry import EffectEntry
from gadgetpy.run import simulate
registry.EFFECTS["nothing"] = EffectEntry("nothing", "effect_nothing", "test")
simulate({str(scene)!r})
modules = [e.module for e in registry.EFFECTS.values() if e.module]
print("imported:", [m for m in modules if m in sys.modules])
simulate({str(scene)!r}, Physics=["hydro", "nothing"], OverwriteOutput=True)
print("then:", [m for m in modules if m in sys.modules])
"""
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, timeout=600)
    assert run.returncode == 0, run.stderr
    lines = run.stdout.splitlines()
    assert "imported: []" in lines
    assert "then: ['effect_nothing']" in lines


def _totals_close(before, after):
    mass0, mom0, _, scale = before
    mass1, mom1, _, _ = after
    assert mass1 == pytest.approx(mass0, rel=1e-15)
    # the same momenta summed in another order: equal to round-off of sum |m v|
    np.testing.assert_allclose(mom1, mom0, rtol=0, atol=1e-14 * scale)


def test_gas_that_changes_type_keeps_mass_momentum_ids_and_restarts_bitwise(tmp_path, register):
    register("convert", "effect_convert")
    scene = dict(EVRARD, Physics=["hydro", "gravity", "convert"])
    ref = simulate(dict(scene, OutputDir=str(tmp_path / "ref")), check_invariants=True)
    effect = ref.effects[0]
    assert effect.changes == 2 and len(effect.checks) == 2
    (b0, a0, _), (b1, a1, new_ids) = effect.checks
    _totals_close(b0, a0)
    np.testing.assert_array_equal(a0[2], b0[2])  # a conversion keeps every ID
    _totals_close(b1, a1)
    np.testing.assert_array_equal(a1[2], np.sort(np.concatenate([b1[2], new_ids])))
    p = ref.p
    counts = p.count_by_type()
    assert counts[5] > 0 and counts[4] > 0 and counts[0] == p.ngas
    assert np.all(p.ids[p.type_slice(5)] % 7 == 0)
    np.testing.assert_array_equal(p.ids[p.type_slice(4)], p.parent_id + (1 << 40))
    last = sorted(f for f in os.listdir(tmp_path / "ref") if f.startswith("snapshot_"))[-1]
    with h5py.File(tmp_path / "ref" / last) as f:
        assert np.all(f["PartType5/BirthStep"][()] == 3)
        np.testing.assert_array_equal(f["PartType4/ParticleIDs"][()],
                                      f["PartType4/ParentID"][()] + (1 << 40))
        assert "BirthStep" not in f["PartType0"] and "ParentID" not in f["PartType5"]

    # stop after the changes, restart from the restart set: the same snapshots
    from snapshot_compare import restarted

    again = restarted(resolve(dict(scene, OutputDir=str(tmp_path / "restarted"))), 7)
    assert again.effects[0].changes == 2
    again.run()
    assert_same_snapshots(tmp_path / "ref", tmp_path / "restarted")
    assert (tmp_path / "restarted" / "energy.txt").read_text() == \
        (tmp_path / "ref" / "energy.txt").read_text()


def test_pair_terms_are_compiled_into_the_force_loop(tmp_path, register):
    """An effect's pair terms (gadgetpy.hydro.pair_terms) see every neighbour pair the
    force loop sums: a direct sum over all pairs gives the same totals; the SPH forces
    themselves are bitwise those of the loop without the effect; the generated loop is a
    file in the kernel cache (compiled once, then cached by numba like any kernel)."""
    from gadgetpy.hydro import pair_terms

    register("pairs", "effect_pairs")
    scene = dict(EVRARD, TimeMax=0.04)
    plain = simulate(dict(scene, OutputDir=str(tmp_path / "plain")))
    sim = simulate(dict(scene, OutputDir=str(tmp_path / "pairs"),
                        Physics=["hydro", "gravity", "pairs"]))
    assert sim.hydro.force_kernel is not plain.hydro.force_kernel
    generated = sim.hydro.force_kernel.py_func.__code__.co_filename
    assert os.path.dirname(generated) == pair_terms.cache_dir()
    order = np.argsort(sim.p.ids[:sim.p.ngas])
    plain_order = np.argsort(plain.p.ids[:plain.p.ngas])
    np.testing.assert_array_equal(sim.p.acc_hydro[order], plain.p.acc_hydro[plain_order])
    # the last force computation: all gas particles active at TimeMax
    p = sim.p
    g = p.ngas
    assert np.all(p.ti_begin[:g] == p.ti_begin[0])
    pos, h = p.pos[:g], p.smoothing_length
    # positions at the last force computation: before the opening half-kick drifted nothing
    d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=2)
    near = (d < np.maximum(h[:, None], h[None, :])) & (d > 0)
    np.testing.assert_array_equal(p.pair_count, near.sum(axis=1))
    np.testing.assert_allclose(p.pair_wsum, (near * d * p.pair_weight[None, :]).sum(axis=1),
                               rtol=1e-12)
    assert pair_terms.force_kernel(()) is pair_terms.forces.force_groups
