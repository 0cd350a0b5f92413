"""Tree gravity against softened direct summation (isolated systems)."""

import numpy as np
import pytest

from gadgetpy.gravity.solver import TreeGravity
from gadgetpy.gravity.softening import softened_force_factor, softened_potential_factor
from gadgetpy.gravity.tree import direct_sum
from gadgetpy.ics.plummer import plummer_positions_velocities

EPS = 0.01


def force_errors(pos, mass, soft, alphas, quadrupole=True):
    n = len(pos)
    idx = np.arange(n)
    ref = np.zeros((n, 3))
    ref_pot = np.zeros(n)
    direct_sum(pos, soft, pos, mass, soft, 1.0, ref, ref_pot)
    g = TreeGravity(pos, mass, soft)
    # the first force evaluation uses the geometric criterion (as GADGET), the next the
    # relative one with |a_old| from it
    a0, _, _ = g.accelerations(pos, soft, target_index=idx, criterion=0, theta=0.5)
    aold = np.linalg.norm(a0, axis=1)
    out = {}
    for alpha in alphas:
        a, pot, ninter = g.accelerations(pos, soft, target_index=idx, aold=aold, criterion=1,
                                         alpha=alpha, quadrupole=quadrupole)
        err = np.linalg.norm(a - ref, axis=1) / np.linalg.norm(ref, axis=1)
        out[alpha] = (np.median(err), np.percentile(err, 99), np.median(np.abs(pot / ref_pot - 1)),
                      ninter.mean())
    return out


@pytest.fixture(scope="module")
def plummer():
    pos, _ = plummer_positions_velocities(4000, seed=1)
    n = len(pos)
    return pos, np.full(n, 1.0 / n), np.full(n, 2.8 * EPS)


def test_plummer_errors_at_least_as_small_as_gadget4(plummer):
    errs = force_errors(*plummer, [0.005])
    median, p99, pot_err, _ = errs[0.005]
    # GADGET-4, Plummer sphere of 4000 particles, ErrTolForceAcc 0.005: 2.1e-3 and 6.2e-3
    assert median < 2.1e-3 and p99 < 6.2e-3
    assert p99 < 0.01
    assert pot_err < 1e-3


def test_errors_fall_monotonically_as_the_criterion_tightens(plummer):
    alphas = [0.04, 0.02, 0.01, 0.005, 0.0025, 0.001]
    errs = force_errors(*plummer, alphas)
    p99 = [errs[a][1] for a in alphas]
    med = [errs[a][0] for a in alphas]
    work = [errs[a][3] for a in alphas]
    assert all(b < a for a, b in zip(p99, p99[1:]))
    assert all(b < a for a, b in zip(med, med[1:]))
    assert all(b > a for a, b in zip(work, work[1:]))


def test_quadrupoles_reduce_the_error(plummer):
    quad = force_errors(*plummer, [0.01])[0.01]
    mono = force_errors(*plummer, [0.01], quadrupole=False)[0.01]
    assert quad[0] < 0.6 * mono[0]


def test_clustered_distribution():
    rng = np.random.default_rng(5)
    clumps = rng.random((8, 3))
    pos = np.concatenate([c + 0.02 * rng.standard_normal((400, 3)) for c in clumps]
                         + [rng.random((800, 3))])
    n = len(pos)
    errs = force_errors(pos, np.full(n, 1.0 / n), np.full(n, 2.8 * 0.002), [0.005])[0.005]
    assert errs[1] < 0.01


def test_softening_kernel_is_continuous_and_newtonian_beyond_h():
    h = 0.3
    r = np.linspace(1e-4, 2 * h, 2000)
    f = np.array([softened_force_factor(x, h) for x in r])
    w = np.array([softened_potential_factor(x, h) for x in r])
    out = r >= h
    assert np.allclose(f[out], 1 / r[out] ** 3) and np.allclose(w[out], -1 / r[out])
    assert np.all(np.abs(np.diff(w)) < 1e-2 / h)  # no jumps
    # -dw/dr = r f (the force is the potential's gradient)
    dw = np.gradient(w, r)
    assert np.allclose(dw[5:-5], (r * f)[5:-5], rtol=1e-3)
    # Plummer-equivalent: phi(0) = -G m / eps with h = 2.8 eps
    assert softened_potential_factor(0.0, h) == pytest.approx(-2.8 / h)


@pytest.mark.parametrize("case", ["plummer geometric", "plummer relative", "periodic treepm",
                                  "isolated treepm"])
def test_grouped_walk_uses_exactly_the_nodes_of_each_targets_own_walk(plummer, case):
    """Groups of one target take every decision alone (the per-target walk); the default
    groups of up to GROUP_SIZE neighbours must give the same interactions per target
    and the same forces up to the order of the sums."""
    from gadgetpy.gravity.tree import walk_groups, walk_settings

    pos, mass, soft = plummer
    periodic = case == "periodic treepm"
    if periodic:
        pos = np.random.default_rng(2).random((len(pos), 3))
        soft = soft * 0.1
    g = TreeGravity(pos, mass, soft, periodic=periodic, box=1.0 if periodic else 0.0)
    n = len(pos)
    idx = np.arange(n)
    a0, _, _ = g.accelerations(pos, soft, target_index=idx, criterion=0, theta=0.5)
    settings = walk_settings(criterion=0 if case == "plummer geometric" else 1,
                             alpha=0.005, rs=0.02 if "treepm" in case else 0.0)
    aold = np.linalg.norm(a0, axis=1)
    tself = g.index_of[idx]
    out = {}
    for name, key in (("grouped", g.group_keys(tself)), ("alone", np.arange(n))):
        acc, pot, ninter, _, _ = walk_groups(g, pos, soft, aold, tself, np.zeros(n, np.int64),
                                             key, settings)
        out[name] = acc, pot, ninter
    assert np.bincount(g.group_keys(tself)).max() > 16  # the groups are groups
    assert np.array_equal(out["grouped"][2], out["alone"][2])
    scale = np.abs(out["alone"][0]).max()
    assert np.abs(out["grouped"][0] - out["alone"][0]).max() < 1e-12 * scale
    assert np.abs(out["grouped"][1] - out["alone"][1]).max() < 1e-12 * np.abs(out["alone"][1]).max()
