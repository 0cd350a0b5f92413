"""The star formation, winds and metals effects in runs (the model itself is tested in
tests/test_star_formation_model.py): a uniform box at n_H = 1 cm^-3 settles on the
effective equation of state and forms stars at the model's rate within the Poisson
scatter; mass is conserved to round-off through conversion and spawning, each ID once;
the winds carry the stated energy at the stated speed; metals follow the yield; the
same stars form after a SIGKILL-restart (and on 1, 2, 4 ranks: tests/test_mpi.py)."""

from __future__ import annotations

import math

import h5py
import numpy as np
import pytest

from gadgetpy.effects.winds import wind_speed
from gadgetpy.io.logs import read_energy
from gadgetpy.run import simulate
from gadgetpy.units import BOLTZMANN_CGS, HYDROGEN_MASSFRAC, PROTONMASS_CGS

# a uniform periodic box of gas at rest at n_H = 1 cm^-3: every particle star-forming
BOX = dict(ICGenerator="uniform_box", GridSize=6, UniformHydrogenDensity=1.0,
           InitGasTemp=1.0e4, Physics=["hydro", "cooling", "star_formation"], Periodic=True,
           BoxSize=2.0e4, HubbleParam=0.7, TimeBegin=0.0, TimeMax=0.5, MaxSizeTimestep=0.01,
           TimeOfFirstSnapshot=0.0, TimeBetSnapshot=0.25, DesNumNgb=32,
           UnitLength_in_cm=3.085678e21, UnitMass_in_g=1.989e43, UnitVelocity_in_cm_per_s=1e5)


def test_wind_speed_from_the_formula():
    """eta = 2, chi = 0.25 and the default multiphase parameters: 242 km/s (the seed)."""
    mu = 4.0 / (8.0 - 5.0 * (1.0 - HYDROGEN_MASSFRAC))
    u_sn = 1.5 * BOLTZMANN_CGS * 1.0e8 / (mu * PROTONMASS_CGS)
    v = wind_speed(0.25, 2.0, 0.1, u_sn) / 1e5
    assert v == pytest.approx(242.0, abs=1.0)
    assert wind_speed(0.25, 2.0, 0.1, 4 * u_sn) == pytest.approx(2 * wind_speed(0.25, 2.0, 0.1, u_sn))


@pytest.fixture(scope="module")
def box(tmp_path_factory):
    out = tmp_path_factory.mktemp("sfbox")
    sim = simulate(dict(BOX, OutputDir=str(out)), check_invariants=True)
    return sim, out


def test_box_settles_on_the_effective_equation_of_state(box):
    sim, out = box
    sf = sim.effect("star_formation")
    p = sim.p
    g = p.ngas
    rho = p.density * sim.hydro.a3inv * sf.rho_cgs
    u = sim.hydro.specific_energy(p, np.arange(g)) * sf.u_cgs
    u_eff = sf.model.effective_energy(rho, ne=p.electron_abundance)
    np.testing.assert_allclose(u, u_eff, rtol=0.02)
    assert (out / "eos.txt").is_file() and (out / "sfrrate.txt").is_file()


def test_box_forms_stars_at_the_model_rate(box):
    sim, out = box
    p = sim.p
    log = np.loadtxt(out / "sfr.txt", ndmin=2)
    expected, made = log[:, 1].sum(), log[:, 4].sum()
    m_star = float(np.median(p.mass[p.type_slice(4)])) if p.count_by_type()[4] else 1.0
    n_expected, n_made = expected / m_star, made / m_star
    assert n_expected > 30  # enough stars for the statistics
    assert abs(n_made - n_expected) < 3.0 * math.sqrt(n_expected)
    assert log[-1, 5] == pytest.approx(p.mass[p.type_slice(4)].sum(), rel=1e-6)  # %14e
    # the rate: (1 - beta) x m / t* of the model at the particles' density
    sf = sim.effect("star_formation")
    gas = np.arange(p.ngas)
    rho = p.density * sim.hydro.a3inv * sf.rho_cgs
    rate = sf.model.star_formation_rate(rho, p.mass[:p.ngas]) * sf.t_cgs
    forming = p.star_formation_rate[gas] > 0
    np.testing.assert_allclose(p.star_formation_rate[gas][forming], rate[forming], rtol=0.05)


def test_stars_in_snapshots(box):
    sim, out = box
    snaps = sorted(out.glob("snapshot_*.hdf5"))
    with h5py.File(snaps[-1]) as f:
        s4 = f["PartType4"]
        assert np.all(s4["StellarFormationTime"][()] <= f["Header"].attrs["Time"])
        assert "Metallicity" in s4 and "StarFormationRate" in f["PartType0"]
        sfr = f["PartType0/StarFormationRate"][()]
        assert sfr.max() > 0


def test_start_up_prints_the_derived_threshold(tmp_path):
    """The run says the threshold (n_H and g/cm^3), x_th and T_eff there, unless --quiet."""
    import io

    from gadgetpy.ics.load import initial_state
    from gadgetpy.parallel.comm import world
    from gadgetpy.run import parameters
    from gadgetpy.simulation import Simulation

    params = parameters(dict(BOX, GridSize=4, TimeMax=0.0, OutputDir=str(tmp_path),
                             OverwriteOutput=True))
    said = {}
    for quiet in (False, True):
        parts, u, header = initial_state(params, world())
        out = io.StringIO()
        Simulation(params, parts, initial_u=u, header=header, stdout=out, quiet=quiet).run()
        said[quiet] = out.getvalue()
    assert "n_H = 0.1287 cm^-3" in said[False] and "g/cm^3" in said[False]
    assert "x_th = 0.9044" in said[False] and "1.006e+04 K" in said[False]
    assert "threshold" not in said[True]


@pytest.fixture(scope="module")
def windy(tmp_path_factory):
    out = tmp_path_factory.mktemp("windbox")
    sim = simulate(dict(BOX, OutputDir=str(out), GridSize=8,
                        Physics=["hydro", "cooling", "star_formation", "winds", "metals"]),
                   check_invariants=True)
    return sim, out


def test_winds_carry_the_stated_energy_and_mass(windy):
    """Each wind particle is kicked by v_w (its kinetic energy grows by m v_w^2 / 2 plus
    the cross term of its old velocity, zero on average); the launched mass is eta times
    the stellar mass formed, within the Poisson scatter of the launches."""
    sim, out = windy
    winds = sim.effect("winds")
    sf = sim.effect("star_formation")
    v_w = winds.speed
    expected_v = wind_speed(0.25, 2.0, 0.1, sf.model.u_sn) / sim.units.velocity_cm_s
    assert v_w == pytest.approx(expected_v, rel=1e-12)
    assert v_w * sim.units.velocity_cm_s / 1e5 == pytest.approx(242.0, abs=1.0)
    launched = winds.launched_mass
    m_gas = float(np.median(sim.p.mass[:sim.p.ngas]))
    assert launched / m_gas > 20
    # the gas at rest: the energy added is exactly m v_w^2 / 2 per launch
    assert winds.energy == pytest.approx(0.5 * launched * v_w**2, rel=0.05)
    log = np.loadtxt(out / "sfr.txt", ndmin=2)
    formed = log[:, 1].sum()  # the expected stellar mass, summed over the steps
    n_launch, n_expected = launched / m_gas, 2.0 * formed / m_gas
    assert abs(n_launch - n_expected) < 3.0 * math.sqrt(n_expected) + 0.1 * n_expected
    e = read_energy(out)
    assert e["wind_energy"][-1] == pytest.approx(winds.energy, rel=1e-9)


def test_wind_particles_feel_no_hydro_force(windy):
    """Wind particles that were in free travel at the last force computation felt no SPH
    force and form no stars (the ones launched at the last step have the whole travel
    time left: they were ordinary gas when the forces were computed)."""
    sim, _ = windy
    p = sim.p
    winds = sim.effect("winds")
    full = winds.travel * sim.a / winds.speed
    flying = (p.wind_time_left > 0) & (p.wind_time_left < full * (1 - 1e-12))
    assert flying.sum() > 5
    np.testing.assert_array_equal(p.acc_hydro[flying], 0.0)
    np.testing.assert_array_equal(p.dentropy_dt[flying], 0.0)
    assert np.all(p.star_formation_rate[p.wind_time_left > 0] == 0)


def test_metals_follow_the_yield(windy):
    """The metal mass of gas and stars is the yield times the stellar mass expected from
    the rates (GADGET-4's instantaneous recycling: Z += y (1 - exp(-dm*/m)))."""
    sim, out = windy
    p = sim.p
    metals = float(np.sum(p.mass * p.metallicity))
    log = np.loadtxt(out / "sfr.txt", ndmin=2)
    assert metals == pytest.approx(0.02 * log[:, 1].sum(), rel=1e-5)
    stars = p.type_slice(4)
    assert np.all(p.metallicity[stars] > 0)


def test_restart_with_star_formation_and_winds_is_bitwise(windy, tmp_path):
    from gadgetpy.config import resolve
    from snapshot_compare import assert_same_snapshots, restarted

    sim, out = windy
    scene = dict(BOX, OutputDir=str(tmp_path / "restarted"), GridSize=8,
                 Physics=["hydro", "cooling", "star_formation", "winds", "metals"])
    restarted(resolve(scene), lambda first: (first.p.count_by_type()[4] == 0
                                             or first.step_count < sim.step_count // 2)).run()
    assert_same_snapshots(out, tmp_path / "restarted")
    for name in ("energy.txt", "sfr.txt"):
        assert (tmp_path / "restarted" / name).read_text() == (out / name).read_text(), name
