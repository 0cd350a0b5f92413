"""The same answer on 1, 2 and 4 MPI ranks (run under the venv's mpiexec; 4 ranks are
oversubscribed on this 2-core machine, which is fine).

What makes the answers agree: the domains are Peano-Hilbert segments and every SPH
sum runs over the local particles plus ghosts in global key order (ties broken by ID),
so densities and hydro forces are bitwise the same as on one rank; the gravity tree is
the same global tree on every rank (moments combined child by child in key order), so
every opening decision is the same, and only the partial forces that other ranks
return for exported targets are added in a different order (a few units of the last
digit). The PM mass mesh is summed over ranks (also last-digit differences). Global
sums (the next synchronisation point, energies) are reductions.
"""

import os
import subprocess
import sys

import numpy as np
import pytest

from gadgetpy.io.logs import read_energy

HERE = os.path.dirname(__file__)
MPIEXEC = os.path.join(os.path.dirname(sys.executable), "mpiexec")
pytestmark = pytest.mark.skipif(not os.path.exists(MPIEXEC), reason="no mpiexec in the venv")

SCENES = {
    "sod": ("parameterfiles/sod.yml", "dict(GridSize=16, TimeMax=0.05)"),
    "sedov": ("parameterfiles/sedov.yml", "dict(GridSize=16, TimeMax=0.01)"),
    "gravity_box": ("parameterfiles/treepm_box.yml", "dict(NumParticles=4096, TimeMax=0.03)"),
    "cosmological": ("parameterfiles/Q3.yml",
                     "dict(GridSize=10, Physics=['gravity', 'hydro'], TimeMax=0.015)"),
    # cooling and sinks: gas cools and the cold dense centre becomes sinks (type 5) on
    # every rank count alike (the same gas IDs are left: the gas fields are compared ID
    # by ID). A cold collapse through 1400 steps amplifies the last-digit differences of
    # the gravity sums, so positions agree to 1e-8 here (measured 3e-10), not 1e-10.
    "cooling_sinks": ("parameterfiles/cooling_sphere.yml",
                      "dict(GridSize=10, SofteningComovingClass0=16.0, TimeMax=2.5)"),
}
# star formation, winds and metals in a uniform box at n_H = 1 cm^-3: the same stars and
# winds on every rank count (decisions from the hash of ID and tick)
SCENES["star_formation"] = ("parameterfiles/cooling_box.yml",
                            "dict(GridSize=6, UniformHydrogenDensity=1.0, InitGasTemp=1.0e4, "
                            "BoxSize=2.0e4, TimeMax=0.25, MaxSizeTimestep=0.01, DesNumNgb=32, "
                            "Physics=['hydro', 'cooling', 'star_formation', 'winds', 'metals'])")
# Spitzer conduction from a 1e8 K slab into 1e7 K gas (n_e = 1e-3 cm^-3, saturated at the
# faces): heat exchanged with inactive neighbours across ranks, three time bins
SCENES["conduction"] = ("parameterfiles/conduction_slab.yml",
                        "dict(GridSize=10, SlabDensity=5.7e-6, SlabColdEnergy=2.1e5, "
                        "SlabHotEnergy=2.1e6, ConductionConductivity='spitzer', BoxSize=100.0, "
                        "HubbleParam=0.7, TimeMax=0.004, MaxSizeTimestep=0.001, DesNumNgb=32, "
                        "UnitLength_in_cm=3.085678e21, UnitMass_in_g=1.989e43, "
                        "UnitVelocity_in_cm_per_s=1e5, TimeBetSnapshot=0.002)")
# the shock finder on two colliding streams (Mach 3 shocks): the pre-shock state each
# particle carries and the largest estimate during its passage
SCENES["shock_finder"] = ("parameterfiles/sod.yml",
                          "dict(GridSize=12, ShockTubeLeft=[1.0, 2.0, 0.6], "
                          "ShockTubeRight=[1.0, -2.0, 0.6], Physics=['hydro', 'shock_finder'], "
                          "TimeMax=0.04, TimeBetSnapshot=0.02)")
# cosmic rays from the supernovae of that box: the CR pressure in the forces, losses
SCENES["cosmic_rays"] = ("parameterfiles/cooling_box.yml",
                         "dict(GridSize=6, UniformHydrogenDensity=1.0, InitGasTemp=1.0e4, "
                         "BoxSize=2.0e4, TimeMax=0.1, MaxSizeTimestep=0.01, DesNumNgb=32, "
                         "Physics=['hydro', 'cooling', 'star_formation', 'cosmic_rays'])")
TOLERANCE = {"cooling_sinks": 1e-8}



ENERGIES = ("time", "thermal", "kinetic", "potential", "total")
MOMENTUM = ("px", "py", "pz")


def columns(e, names):
    return np.stack([e[n] for n in names], axis=1)

def run(scene, overrides, ranks, out):
    env = dict(os.environ, NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1")
    cmd = [MPIEXEC, "-n", str(ranks), sys.executable, os.path.join(HERE, "mpi_run.py"), scene,
           str(out), overrides]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=900, env=env,
                         cwd=os.path.join(HERE, ".."))
    assert res.returncode == 0, res.stderr[-2000:]
    return np.load(out / "final.npz"), read_energy(out)


@pytest.fixture(scope="module", params=list(SCENES))
def runs(request, tmp_path_factory):
    scene, overrides = SCENES[request.param]
    tmp = tmp_path_factory.mktemp(request.param)
    out = {n: run(scene, overrides, n, tmp / f"n{n}") for n in (1, 2, 4)}
    out["tolerance"] = TOLERANCE.get(request.param, 1e-10)
    return out


def test_particles_agree_across_rank_counts(runs):
    ref, _ = runs[1]
    for n in (2, 4):
        other, _ = runs[n]
        assert np.array_equal(ref["ids"], other["ids"])
        for field in ("pos", "vel", "rho", "h", "u", "mach"):
            if field not in ref.files:
                continue
            assert ref[field].shape == other[field].shape, (n, field)
            scale = np.abs(ref[field]).max()
            assert np.abs(ref[field] - other[field]).max() < runs["tolerance"] * scale, (n, field)


def test_conserved_quantities_agree_across_rank_counts(runs):
    parts, ref = runs[1]
    # the natural scale of the momentum: sqrt(2 M K)
    pscale = np.sqrt(2 * parts["mass"].sum() * np.abs(ref["kinetic"]).max())
    for n in (2, 4):
        p2, other = runs[n]
        assert p2["mass"].sum() == pytest.approx(parts["mass"].sum(), rel=1e-14)
        assert other.keys() == ref.keys() and other["time"].shape == ref["time"].shape
        tol = runs["tolerance"]
        assert np.allclose(columns(other, ENERGIES), columns(ref, ENERGIES), rtol=tol,
                           atol=1e-2 * tol * np.abs(ref["total"]).max())
        assert np.abs(columns(other, MOMENTUM) - columns(ref, MOMENTUM)).max() < 1e-2 * tol * pscale
        for name in set(ref) - set(ENERGIES) - set(MOMENTUM):  # the effects' columns too
            assert np.allclose(other[name], ref[name], rtol=tol,
                               atol=1e-2 * tol * np.abs(ref["total"]).max()), name


def test_ranks_without_particles(tmp_path):
    """All particles in one small corner of the box: three of four ranks hold none."""
    overrides = "dict(NumParticles=300, ClumpCount=1, ClumpFraction=1.0, ClumpRadius=0.005, TimeMax=0.01)"
    ref, e1 = run("parameterfiles/treepm_box.yml", overrides, 1, tmp_path / "n1")
    other, e4 = run("parameterfiles/treepm_box.yml", overrides, 4, tmp_path / "n4")
    assert np.abs(ref["pos"] - other["pos"]).max() < 1e-10
    assert np.allclose(columns(e1, ENERGIES), columns(e4, ENERGIES), rtol=1e-10)


@pytest.mark.parametrize("args, words", [
    (["parameterfiles/sod.yml", "--set", "TimeMax=-1"], "TimeMax = -1 is before TimeBegin"),
    (["parameterfiles/nothere.yml"], "parameter file not found"),
])
def test_a_bad_parameter_file_is_one_line_on_two_ranks(args, words):
    """Every rank finds the error; rank 0 alone says it, and all exit with status 2."""
    env = dict(os.environ, NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1")
    cmd = [MPIEXEC, "-n", "2", sys.executable, "-m", "gadgetpy", *args]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env,
                         cwd=os.path.join(HERE, ".."))
    assert res.returncode == 2
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and words in lines[0], res.stderr
