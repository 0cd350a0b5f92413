"""The on-the-fly shock finder (gadgetpy.effects.shock_finder, Pfrommer et al. 2006):
the Mach-number equation inverts the Rankine-Hugoniot entropy jump; planar shocks of
Mach 1.5, 3, 5 and 10 (colliding flows whose speed the jump conditions give) are
reported within 10 % (median over the particles in the shock zones) and nothing is
flagged in the smooth flow ahead of and behind them; a Sedov blast's Mach number
falls with radius as the similarity solution's; restarts are bitwise (1, 2, 4 ranks:
tests/test_mpi.py)."""

from __future__ import annotations

import numpy as np
import pytest

from gadgetpy.analysis.sedov import shock_radius, shock_velocity
from gadgetpy.config import resolve
from gadgetpy.effects.shock_finder import entropy_jump, mach_numbers
from gadgetpy.errors import ParameterError
from gadgetpy.run import simulate

GAMMA = 5.0 / 3.0


def colliding_flows(mach, gamma=GAMMA):
    """(inflow speed, speed of each shock in the box frame) of two streams of c_1 = 1
    that collide at x = 1/2 and make shocks of Mach number ``mach``: the post-shock gas
    is at rest, so u = M c_1 (1 - 1/r) with r the Rankine-Hugoniot compression."""
    r = (gamma + 1) * mach**2 / ((gamma - 1) * mach**2 + 2)
    u = 2.0 / (gamma + 1) * (mach - 1.0 / mach)
    return u, u / (r - 1)


def shock_scene(mach, grid, out, **extra):
    u, vs = colliding_flows(mach)
    t = 0.6 * 0.5 / (u + 1 + vs)  # well before the rarefaction from x = 0 reaches a shock
    scene = dict(ICGenerator="sod", GridSize=grid, ShockTubeLeft=[1.0, u, 0.6],
                 ShockTubeRight=[1.0, -u, 0.6], Physics=["hydro", "shock_finder"],
                 Periodic=True, BoxSize=1.0, TimeBegin=0.0, TimeMax=t, MaxSizeTimestep=t / 50,
                 CourantFac=0.15, DesNumNgb=64, ArtBulkViscConst=1.0, OutputDir=str(out),
                 TimeOfFirstSnapshot=0.0, TimeBetSnapshot=t, UnitLength_in_cm=1.0,
                 UnitMass_in_g=1.0, UnitVelocity_in_cm_per_s=1.0)
    scene.update(extra)
    return scene, vs * t


@pytest.mark.parametrize("mach", [1.01, 1.5, 3.0, 10.0, 100.0, 3000.0])
def test_mach_equation_inverts_the_entropy_jump(mach):
    """(f_A(M) - 1) M = f_h h_1 dA/dt / (A_1 c_1): feed the rate a shock of Mach M injects."""
    a1, c1, h1, width = 2.0, 3.0, 0.5, 1.0
    rate = a1 * (entropy_jump(mach, GAMMA) - 1.0) * mach * c1 / (width * h1)
    got = mach_numbers(np.array([rate]), np.array([a1]), np.array([c1]), np.array([h1]),
                       GAMMA, width)[0]
    assert got == pytest.approx(mach, rel=1e-10)


def test_entropy_jump_is_the_rankine_hugoniot_one():
    m = 4.0
    p_ratio = (2 * GAMMA * m**2 - (GAMMA - 1)) / (GAMMA + 1)
    rho_ratio = (GAMMA + 1) * m**2 / ((GAMMA - 1) * m**2 + 2)
    assert entropy_jump(m, GAMMA) == pytest.approx(p_ratio / rho_ratio**GAMMA, rel=1e-14)
    assert entropy_jump(1.0, GAMMA) == pytest.approx(1.0, rel=1e-14)


@pytest.mark.parametrize("mach", [1.5, 3.0, 5.0, 10.0])
def test_planar_shocks_are_found_with_their_mach_number(mach, tmp_path):
    scene, travelled = shock_scene(mach, 24, tmp_path)
    sim = simulate(scene)
    p = sim.p
    g = p.ngas
    x = p.pos[:g, 0]
    reported = p.mach_number[:g]
    front = np.minimum(np.abs(x - (0.5 + travelled)), np.abs(x - (0.5 - travelled)))
    h = float(np.max(p.smoothing_length))
    flagged = reported > 0
    assert flagged.sum() > 500
    # the SPH-broadened shock: a kernel either side of each front
    assert np.all(front[flagged] < 2.0 * h)
    assert np.median(reported[flagged]) == pytest.approx(mach, rel=0.1)
    # the dissipation is where the shock is
    rate = p.energy_dissipation_rate[:g]
    assert rate[flagged].sum() > 0.8 * rate.sum()


def test_sedov_mach_number_falls_with_radius_as_the_similarity_solution(tmp_path):
    """Ambient P = 0.01 (c_1 = 0.129): M = v_s / c_1 from 30 at R = 0.29 to 18 at R = 0.39,
    M ~ R^(-3/2); the median Mach number of the shock zone at three times follows it."""
    rho0, p0, energy = 1.0, 0.01, 1.0
    c1 = np.sqrt(GAMMA * p0 / rho0)
    times = (0.03, 0.045, 0.065)
    sim = simulate("parameterfiles/sedov.yml", OutputDir=str(tmp_path), GridSize=24,
                   SedovAmbientPressure=p0, Physics=["hydro", "shock_finder"],
                   TimeMax=times[-1], OutputListOn=1,
                   OutputListFilename=_output_list(tmp_path, times), OverwriteOutput=True)
    assert sim.time == pytest.approx(times[-1])
    from gadgetpy.snapshot import Snapshot

    found, exact = [], []
    for k, t in enumerate(times):
        snap = Snapshot.read(tmp_path / f"snapshot_{k:03d}.hdf5")
        m = np.asarray(snap.gas["MachNumber"])
        pos = np.asarray(snap.gas["Coordinates"]) - 0.5
        r = np.sqrt(np.einsum("ij,ij->i", pos, pos))
        shell = (m > 0) & (np.abs(r - shock_radius(energy, t, rho0, GAMMA)) < 0.1)
        found.append(np.median(m[shell]))
        exact.append(shock_velocity(energy, t, rho0, GAMMA) / c1)
    found, exact = np.array(found), np.array(exact)
    assert np.all(np.diff(found) < 0)
    np.testing.assert_allclose(found, exact, rtol=0.2)


def _output_list(tmp_path, times):
    path = tmp_path / "outputs.txt"
    path.write_text("".join(f"{t}\n" for t in times))
    return str(path)


def test_shock_finder_needs_the_entropy_formulation(tmp_path):
    scene, _ = shock_scene(3.0, 8, tmp_path, SPHFormulation="energy")
    with pytest.raises(ParameterError, match="entropy"):
        simulate(scene)


def test_restart_with_the_shock_finder_is_bitwise(tmp_path):
    from snapshot_compare import assert_same_snapshots, restarted

    scene, _ = shock_scene(3.0, 12, tmp_path / "straight")
    simulate(scene)
    restarted(resolve(dict(scene, OutputDir=str(tmp_path / "restarted"))), 20).run()
    assert_same_snapshots(tmp_path / "straight", tmp_path / "restarted")


def test_mach_distribution_sums_the_dissipation_of_the_shocked_gas(tmp_path):
    """gadgetpy analyse mach on a Mach-3 run: the table's dissipation per d log10 M,
    integrated, is the dissipation of the gas with MachNumber > 0 (summed from the file),
    and it peaks in the bin of M = 3."""
    import csv
    import subprocess
    import sys

    import h5py

    scene, _ = shock_scene(3.0, 16, tmp_path)
    simulate(scene)
    snap = str(tmp_path / "snapshot_001.hdf5")
    res = subprocess.run([sys.executable, "-m", "gadgetpy", "analyse", "mach", snap],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    with h5py.File(snap) as f:
        m = f["PartType0/MachNumber"][...]
        rate = f["PartType0/EnergyDissipationRate"][...]
    with open(tmp_path / "snapshot_001_mach.csv") as f:
        rows = list(csv.DictReader(f))
    lo = np.array([float(r["mach_low"]) for r in rows])
    hi = np.array([float(r["mach_high"]) for r in rows])
    per = np.array([float(r["dissipation_per_dlog10_mach"]) for r in rows])
    assert np.sum(per * np.log10(hi / lo)) == pytest.approx(float(rate[m > 0].sum()), rel=1e-5)
    peak = int(np.argmax(per))
    assert lo[peak] <= 3.3 and hi[peak] >= 2.7
    assert (tmp_path / "snapshot_001_mach.png").stat().st_size > 10000
