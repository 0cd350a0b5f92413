"""The ``shock_finder`` effect: the Mach number of the shock each gas particle is
crossing, found on the fly from the entropy the artificial viscosity injects
(Pfrommer, Springel, Ensslin & Jubelgas 2006, "P06", sec. 2; the seed's shock finder).

In the entropy formulation A = P / rho^gamma changes only by dissipation, so a
particle's rate dA/dt measures the shock it is in. The shock, of speed M c_1 relative to
the pre-shock gas and broadened by SPH to a width f_h h_1 (f_h =
``ShockFinderCrossingWidth``), takes Delta t = f_h h_1 / (M c_1) to cross a particle,
over which its entropy rises from the pre-shock A_1 to A_1 f_A(M), f_A the
Rankine-Hugoniot entropy jump

    f_A(M) = (2 gamma M^2 - (gamma - 1)) / (gamma + 1)
             * [((gamma - 1) M^2 + 2) / ((gamma + 1) M^2)]^gamma.

So dA/dt = A_1 (f_A(M) - 1) M c_1 / (f_h h_1), and M solves

    (f_A(M) - 1) M = f_h h_1 (dA/dt) / (A_1 c_1),

whose left side grows monotonically from 0 at M = 1 (bisection in ln M, per particle,
in a numba kernel). The pre-shock state A_1, c_1, h_1 is the particle's own from before
it entered the shock zone: in a Lagrangian code the gas a shock runs into is the
particle itself a moment earlier, so the upstream state needs no search among
neighbours (a particle's current state would give post-shock values, whose relation to
M saturates for strong shocks). A particle is in a shock zone while the flow converges
there (physical div v < 0, the Hubble flow included) and the viscosity heats it
(dA/dt > 0); its Mach number is the largest estimate during its passage (P06: the
maximum of the entropy injection marks the shock centre), reported where it reaches
``ShockFinderMinMach`` and 0 elsewhere. Outside shock zones the pre-shock state follows
the particle. The energy dissipation rate m rho^(gamma-1) / (gamma - 1) dA/dt
(physical) is written beside it (``MachNumber``, ``EnergyDissipationRate`` in
snapshots).

f_h is calibrated on planar shocks of Mach 1.5, 3, 5 and 10 set up from the
Rankine-Hugoniot conditions (tests/test_shock_finder.py), as P06 calibrate theirs.
Only the entropy formulation measures dissipation this way: the effect refuses
``SPHFormulation: energy``.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..config.param import Param
from ..errors import ParameterError
from ..io.fields import SnapshotField
from .base import Effect, ParticleField

PARAMETERS = [
    Param("ShockFinderCrossingWidth", "float", 1.0, "f_h: the shock crosses a particle in "
          "f_h h_1 / (M c_1), h_1 and c_1 its pre-shock smoothing length and sound speed "
          "(Pfrommer et al. 2006)", low=0.01, high=100.0, group="shock_finder"),
    Param("ShockFinderMinMach", "float", 1.3, "smallest Mach number reported as a shock",
          low=1.0, high=1e3, group="shock_finder"),
]

MAX_MACH = 1.0e4


@nb.njit(cache=True)
def entropy_jump(mach, gamma):
    """f_A(M) = A_2 / A_1 across a shock of Mach number M (Rankine-Hugoniot)."""
    m2 = mach * mach
    pressure = (2.0 * gamma * m2 - (gamma - 1.0)) / (gamma + 1.0)
    compression = (gamma + 1.0) * m2 / ((gamma - 1.0) * m2 + 2.0)
    return pressure / compression**gamma


@nb.njit(cache=True)
def _mach_numbers(target, gamma, out):
    """Solve (f_A(M) - 1) M = target for M in [1, MAX_MACH] by bisection in ln M
    (44 halvings of ln 1e4: M to 5e-13 relative)."""
    top = np.log(MAX_MACH)
    for i in range(target.size):
        t = target[i]
        if not t > 0.0:
            out[i] = 0.0
            continue
        lo, hi = 0.0, top
        for _ in range(44):
            mid = 0.5 * (lo + hi)
            m = np.exp(mid)
            if (entropy_jump(m, gamma) - 1.0) * m < t:
                lo = mid
            else:
                hi = mid
        out[i] = np.exp(0.5 * (lo + hi))


def mach_numbers(rate, entropy1, sound_speed1, h1, gamma, width):
    """The Mach number each particle's entropy injection ``rate`` implies, given its
    pre-shock entropy, sound speed and smoothing length (physical units); 0 where the
    rate is not positive."""
    with np.errstate(divide="ignore", invalid="ignore"):
        target = width * np.asarray(h1) * np.asarray(rate) / (np.asarray(entropy1)
                                                              * np.asarray(sound_speed1))
    target = np.ascontiguousarray(np.where(np.isfinite(target), target, 0.0), np.float64)
    out = np.empty(target.size)
    _mach_numbers(target, float(gamma), out)
    return out


class ShockFinder(Effect):
    name = "shock_finder"
    requires = ("hydro",)
    particle_fields = (
        ParticleField("mach_number"),
        ParticleField("energy_dissipation_rate"),  # physical energy / time
        ParticleField("preshock_entropy"),  # the state before the shock zone (physical)
        ParticleField("preshock_sound_speed"),
        ParticleField("preshock_smoothing_length"),
        ParticleField("shock_mach_max"),  # the largest estimate during the passage
    )
    snapshot_fields = (
        SnapshotField("MachNumber", "mach_number", (0,), read_from_ics=False),
        SnapshotField("EnergyDissipationRate", "energy_dissipation_rate", (0,),
                      read_from_ics=False),
    )

    def __init__(self, params, units, comm):
        super().__init__(params, units, comm)
        if params.SPHFormulation != "entropy":
            raise ParameterError(f"{params.where}: shock_finder measures the entropy the "
                                 f"viscosity injects: it needs SPHFormulation entropy, not "
                                 f"{params.SPHFormulation}")
        self.width = params.ShockFinderCrossingWidth
        self.min_mach = params.ShockFinderMinMach
        self.gamma = params.AdiabaticIndex

    def _state(self, sim, gas):
        """Physical entropy, its viscous rate, sound speed, smoothing length and density,
        and the physical velocity divergence of ``gas``."""
        p = sim.p
        hydro = sim.hydro
        a = hydro.a
        rho = p.density[gas] * hydro.a3inv
        # A = (gamma - 1) u / rho^(gamma - 1) of physical u and rho, as GADGET's; its rate
        # is per unit physical time (the thermal kick factor)
        entropy = p.entropy[gas]
        rate = p.dentropy_dt[gas]
        c = p.sound_speed[gas] * hydro.afac3
        h = p.smoothing_length[gas] * a
        div = (p.div_v[gas] / (a * a) + 3.0 * sim.hubble_a) if sim.comoving else p.div_v[gas]
        return entropy, rate, c, h, rho, div

    def start(self, sim) -> None:
        """The pre-shock state of every gas particle at TimeBegin."""
        gas = np.arange(sim.p.ngas)
        entropy, _, c, h, _, _ = self._state(sim, gas)
        p = sim.p
        p.preshock_entropy[gas] = entropy
        p.preshock_sound_speed[gas] = c
        p.preshock_smoothing_length[gas] = h

    def source_terms(self, sim, idx) -> None:
        """The Mach numbers of the gas that ends its step, from the entropy rate of the
        forces just computed (before cooling or star formation change the entropy)."""
        p = sim.p
        gas = idx[idx < p.ngas]
        if gas.size == 0:
            return
        g = self.gamma
        entropy, rate, c, h, rho, div = self._state(sim, gas)
        converging = (div < 0.0) & (rate > 0.0)
        mach = np.zeros(gas.size)
        c_gas = gas[converging]
        mach[converging] = mach_numbers(rate[converging], p.preshock_entropy[c_gas],
                                        p.preshock_sound_speed[c_gas],
                                        p.preshock_smoothing_length[c_gas], g, self.width)
        in_zone = converging & (mach >= self.min_mach)
        best = np.where(in_zone, np.maximum(p.shock_mach_max[gas], mach), 0.0)
        p.shock_mach_max[gas] = best
        p.mach_number[gas] = best
        p.energy_dissipation_rate[gas] = np.where(
            rate > 0.0, p.mass[gas] * rho ** (g - 1.0) / (g - 1.0) * rate, 0.0)
        outside = gas[~in_zone]  # the pre-shock state follows the particle
        p.preshock_entropy[outside] = entropy[~in_zone]
        p.preshock_sound_speed[outside] = c[~in_zone]
        p.preshock_smoothing_length[outside] = h[~in_zone]

    def config_flags(self) -> dict:
        return {"SHOCK_FINDER": 1}


EFFECT = ShockFinder
