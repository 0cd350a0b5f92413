"""Thermal conduction (gadgetpy.effects.conduction, Jubelgas, Springel & Dolag 2004):
the Spitzer conductivity and mean free path against Sarazin's (1988) numbers; kappa ~
T^(5/2); saturation bounds the flux by the saturated one; the SPH temperature gradient;
a hot slab diffuses as the erf solution with an L1 error that falls with resolution;
the heat exchanged sums to zero to round-off with several time bins; star-forming gas
does not conduct; restarts are bitwise (1, 2, 4 ranks: tests/test_mpi.py)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from gadgetpy.config import resolve
from gadgetpy.effects.conduction import spitzer
from gadgetpy.effects.conduction.kernels import gradient_magnitude
from gadgetpy.ics.conduction_slab import slab_solution
from gadgetpy.ics.lattice import cubic_lattice
from gadgetpy.ics.load import initial_state
from gadgetpy.run import simulate
from gadgetpy.simulation import Simulation
from sph_helpers import gas_setup

KPC_CM = 3.085678e21

# the slab in cluster units (kpc/h, 1e10 Msun/h, km/s, h = 0.7): n_e = 1e-3 cm^-3, the
# slab at 1e8 K in gas of 1e7 K, Spitzer conduction: the hot gas takes steps ~300 times
# shorter than the cold (kappa ~ T^(5/2)), so several time bins are active
CLUSTER_SLAB = dict(ICGenerator="conduction_slab", GridSize=12, SlabDensity=5.7e-6,
                    SlabColdEnergy=2.1e5, SlabHotEnergy=2.1e6, Physics=["hydro", "conduction"],
                    Periodic=True, BoxSize=100.0, HubbleParam=0.7, TimeBegin=0.0,
                    TimeMax=0.005, MaxSizeTimestep=0.001, TimeOfFirstSnapshot=0.0,
                    TimeBetSnapshot=0.0025, DesNumNgb=32, UnitLength_in_cm=KPC_CM,
                    UnitMass_in_g=1.989e43, UnitVelocity_in_cm_per_s=1e5)


def test_spitzer_conductivity_and_mean_free_path_match_sarazin():
    """Sarazin (1988) eqs. 5.35-5.37: kappa_sp = 4.6e13 (T/1e8 K)^(5/2) (ln Lambda/40)^-1
    erg/s/cm/K and lambda_e = 23 kpc (T/1e8 K)^2 (n_e/1e-3 cm^-3)^-1 (ln Lambda ~ 38)."""
    T, n_e = 1.0e8, 1.0e-3
    lnl = float(spitzer.coulomb_logarithm(T, n_e))
    assert lnl == pytest.approx(37.8)
    assert float(spitzer.spitzer_conductivity(T, n_e)) == pytest.approx(4.6e13 * 40 / lnl,
                                                                        rel=0.01)
    assert float(spitzer.electron_mean_free_path(T, n_e)) / KPC_CM == pytest.approx(23.0,
                                                                                    rel=0.03)


def test_conductivity_grows_as_t_to_the_five_halves():
    T = np.array([1e6, 1e7, 1e8])
    kappa = spitzer.spitzer_conductivity(T, 1e-3) * spitzer.coulomb_logarithm(T, 1e-3)
    np.testing.assert_allclose(kappa / kappa[0], (T / T[0]) ** 2.5, rtol=1e-12)


def test_sph_gradient_of_a_sine_on_a_lattice():
    n = 24
    pos = cubic_lattice(n, n, n, (0, 0, 0), (1, 1, 1))
    u = 2.0 + np.sin(2 * np.pi * pos[:, 0])
    hydro, p, active = gas_setup(pos, np.zeros_like(pos), np.full(n**3, 1.0 / n**3), u,
                                 DesNumNgb=64)
    x = p.pos[:, 0]
    value = 2.0 + np.sin(2 * np.pi * x)
    grad = gradient_magnitude(hydro.tree, active, np.ascontiguousarray(p.pos), p.smoothing_length,
                              np.ascontiguousarray(p.mass), p.density, value, hydro.node_h,
                              kernel=hydro.kernel, periodic=True, box=1.0)
    exact = 2 * np.pi * np.abs(np.cos(2 * np.pi * x))
    steep = exact > 3.0
    # the kernel average of a sine of wavelength ~6 h: a few per cent below the slope
    np.testing.assert_allclose(grad[steep], exact[steep], rtol=0.06)


def _started(scene):
    params = resolve(scene)
    parts, u, header = initial_state(params)
    sim = Simulation(params, parts, initial_u=u, header=header, quiet=True)
    sim.initialise()
    return sim


def test_saturation_bounds_the_flux_by_the_saturated_one(tmp_path):
    """kappa_eff |grad T| <= kappa T / (4.2 lambda_e): reached where lambda_e >> l_T (dilute
    gas), while dense gas (lambda_e << l_T) keeps the Spitzer value."""
    sim = _started(dict(CLUSTER_SLAB, OutputDir=str(tmp_path)))
    effect = sim.effect("conduction")
    p = sim.p
    gas = np.arange(p.ngas)
    u = sim.hydro.internal_energy(p)
    T = spitzer.temperature(u * effect.u_cgs, effect.gamma)
    for n_e, lo, hi in ((1e-8, 0.999, 1.0), (1e2, 0.0, 1e-3)):
        p.density[:] = n_e * spitzer.PROTONMASS_CGS / spitzer.ELECTRONS_PER_MP / effect.rho_cgs
        sim.hydro.initialise_thermal(p, u)  # the same temperatures at the new density
        scale = 10.0  # l_T = 10 kpc/h
        sat = effect.conductivity(sim, gas, u / scale)
        effect.saturation = False
        unsat = effect.conductivity(sim, gas, u / scale)
        effect.saturation = True
        lam = spitzer.electron_mean_free_path(T, n_e) / effect.length_cgs
        flux = sat * u / scale
        saturated_flux = unsat * u / (spitzer.SATURATION * lam)
        assert np.all(sat < unsat)
        assert np.all(flux <= saturated_flux * (1 + 1e-12))
        assert lo <= float(np.min(flux / saturated_flux)) <= hi
    # no gradient, no saturation
    assert np.array_equal(effect.conductivity(sim, gas, np.zeros(p.ngas)),
                          _unsaturated(effect, sim, gas))


def _unsaturated(effect, sim, gas):
    effect.saturation = False
    try:
        return effect.conductivity(sim, gas, np.zeros(gas.size))
    finally:
        effect.saturation = True


def test_star_forming_gas_does_not_conduct(tmp_path):
    sim = _started(dict(CLUSTER_SLAB, OutputDir=str(tmp_path)))
    p = sim.p
    p.add_field("star_forming", np.int8)
    p.star_forming[::2] = 1
    gas = np.arange(p.ngas)
    k = sim.effect("conduction").conductivity(sim, gas, np.zeros(p.ngas))
    assert np.all(k[::2] == 0) and np.all(k[1::2] > 0)


def _slab_error(tmp_path, n):
    """L1 error of u / (u_hot - u_cold) at t = 0.005, and the diffusivity that fits best."""
    sim = simulate("parameterfiles/conduction_slab.yml", GridSize=n, SlabColdEnergy=0.01,
                   SlabHotEnergy=0.02, OutputDir=str(tmp_path / f"slab{n}"))
    p = sim.p
    u = sim.hydro.internal_energy(p)
    x = p.pos[:p.ngas, 0]

    def l1(d):
        return float(np.mean(np.abs(u - slab_solution(x, sim.time, 1.0, d, 0.01, 0.02)))) / 0.01

    best = minimize_scalar(l1, bounds=(0.5, 1.5), method="bounded")
    return l1(1.0), best.x, sim


def test_slab_follows_the_erf_solution_and_converges(tmp_path):
    """A constant conductivity (D = 1): the L1 error falls from 5.5e-3 at 16^3 to 1.7e-3 at
    32^3 (measured), the best-fitting diffusivity from 0.92 to 0.98; thermal energy is
    exchanged, not made (to round-off)."""
    err16, d16, _ = _slab_error(tmp_path, 16)
    err32, d32, sim = _slab_error(tmp_path, 32)
    assert err32 < 0.5 * err16
    assert err32 < 3e-3
    assert abs(d32 - 1.0) < 0.03 and abs(d32 - 1.0) < abs(d16 - 1.0)
    effect = sim.effect("conduction")
    assert effect.exchanged > 0
    assert abs(effect.net_energy) < 1e-12 * effect.exchanged


def test_energy_is_exchanged_to_round_off_with_individual_timesteps(tmp_path):
    """Spitzer conduction from a 1e8 K slab into 1e7 K gas: three time bins take part,
    and the thermal energy the conduction updates change sums to 1e-14 of the energy
    conducted (measured)."""
    sim = _started(dict(CLUSTER_SLAB, OutputDir=str(tmp_path)))
    bins = set()
    while sim.time < CLUSTER_SLAB["TimeMax"]:
        sim.step()
        bins.update(np.unique(sim.p.time_bin[:sim.p.ngas]).tolist())
    effect = sim.effect("conduction")
    assert len(bins) >= 3
    assert effect.exchanged > 0
    assert abs(effect.net_energy) < 1e-12 * effect.exchanged
    assert sim.hydro.clamp_count == 0


def test_restart_with_conduction_is_bitwise(tmp_path):
    from snapshot_compare import assert_same_snapshots, restarted

    out = tmp_path / "straight"
    simulate(dict(CLUSTER_SLAB, OutputDir=str(out)))
    restarted(resolve(dict(CLUSTER_SLAB, OutputDir=str(tmp_path / "restarted"))), 7).run()
    assert_same_snapshots(out, tmp_path / "restarted")
    assert (tmp_path / "restarted" / "energy.txt").read_text() == (out / "energy.txt").read_text()
