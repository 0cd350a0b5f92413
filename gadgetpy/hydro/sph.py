"""The SPH solver: gas fields, the neighbour tree, and the stages of a step.

The integrator calls, in GADGET-4's order: :meth:`Hydro.predict` (predicted
velocities, thermal state and pressure of every gas particle at the current
time), :meth:`Hydro.build_tree`, :meth:`Hydro.density` (h iteration, density,
grad-h terms, Balsara factors), :meth:`Hydro.forces`, :meth:`Hydro.kick` (the
thermal variable) and :meth:`Hydro.timesteps`. All loops are numba kernels in
:mod:`.density` and :mod:`.forces`; this class only orchestrates.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import NumericalError
from ..parallel.comm import SerialComm
from ..parallel.decomposition import global_key_cube, keys_in_cube
from ..parallel.ghosts import Ghosts
from ..tree.octree import Tree
from .density import NGB_NORM, SEARCH_SLACK, compute_density
from .forces import (NO_EFFECT_DATA, SYMMETRIZATION_IDS, THERMAL_IDS, compute_forces,
                     lowest_neighbour_bin)
from .formulations import FORMULATIONS
from .kernels import KERNEL_IDS
from .pair_terms import force_kernel

LEAF_SIZE = 8
GROUP_SIZE = 32
GHOST_HEADROOM = 1.5  # ghost margin over the largest search radius: room for h to grow
DRIFT_FACTOR_LIMIT = 1.25  # largest change of h (and rho^-1/3) per drift, as GADGET-4

SCALAR_FIELDS = ("density", "smoothing_length", "grad_h", "div_v", "curl_v", "num_ngb",
                 "pressure", "sound_speed", "balsara", "max_signal_vel")


def key_order(keys: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """The order of particles along the curve, ties broken by ID (so that it does not
    depend on how the particles were stored or split across ranks)."""
    order = np.argsort(keys, kind="stable")
    k = keys[order]
    if k.size > 1 and np.any(k[1:] == k[:-1]):
        order = np.lexsort((ids, keys))
    return order


class WorkSet:
    """The arrays an SPH loop runs over: the local gas and its ghosts, in key order,
    with the oct-tree over them. Without ghosts the arrays are the particle store's own
    (sorted by key), so one rank pays nothing for the generality."""

    def __init__(self, arrays: dict, tree: Tree, local: np.ndarray | None, ghosts):
        self.arrays = arrays
        self.tree = tree
        self.local = local  # positions of the local particles in the work order (None: all)
        self.ghosts = ghosts
        self.node_h = tree.node_max(arrays["h"])

    def to_work(self, local_values: np.ndarray) -> np.ndarray:
        """A per-local-particle array in work order (ghost entries from their owners)."""
        if self.local is None:
            return local_values
        ghost_values = self.ghosts.send(local_values)
        out = np.empty((self.local.size + ghost_values.shape[0],) + local_values.shape[1:],
                       dtype=local_values.dtype)
        out[self.local] = local_values
        out[self.ghost_slots] = ghost_values
        return out

    def to_local(self, work_values: np.ndarray) -> np.ndarray:
        return work_values if self.local is None else work_values[self.local]


class Hydro:
    def __init__(self, params, comm=None, pair_terms=(), decoupling_field=None):
        self.kernel = KERNEL_IDS[params.SPHKernel]
        self.form = FORMULATIONS[params.SPHFormulation]
        self.thermal_id = THERMAL_IDS[params.SPHFormulation]
        self.sym = SYMMETRIZATION_IDS[params.SPHSymmetrization]
        self.gamma = params.AdiabaticIndex
        self.alpha = params.ArtBulkViscConst
        self.des_ngb = params.DesNumNgb
        self.ngb_tol = params.MaxNumNgbDeviation
        self.courant = params.CourantFac
        self.eta = params.ErrTolIntAccuracy
        self.balsara_switch = params.ViscositySwitch == "balsara"
        self.min_u = params.MinEgySpec
        if params.MinGasTemp > 0:
            from ..units import Units

            self.min_u = max(self.min_u, Units.from_params(params).internal_energy_from_temperature(
                params.MinGasTemp, params.AdiabaticIndex))
        self.min_h = 0.0  # set by the run from MinGasHsmlFractional and the gas softening
        self.min_h_fraction = params.MinGasHsmlFractional
        self.periodic = bool(params.Periodic)
        self.box = params.BoxSize if self.periodic else 0.0
        limiter = params.TimestepLimiterFactor
        self.limiter_bins = int(round(math.log2(limiter))) if limiter >= 1.0 else None
        self.comm = comm if comm is not None else SerialComm()
        self.tree: Tree | None = None  # the tree of the last work set
        self.node_h = None
        self.work: WorkSet | None = None  # the force loop's work set (reused by the limiter)
        self.cube = None
        # the effects' terms in the force loop (gadgetpy.hydro.pair_terms), and the loop
        # compiled with them (the core loop when there are none)
        self.pair_terms = tuple(pair_terms)
        self.force_kernel = force_kernel(self.pair_terms)
        # a gas field whose positive entries mark particles decoupled from hydrodynamics
        # (wind particles in free travel); None: no effect decouples any
        self.decoupling_field = decoupling_field
        self.clamp_count = 0  # thermal-energy floor applications, reported in the logs
        self.floor_energy = 0.0  # energy the floor added
        self.hmin_count = 0  # smoothing lengths raised to MinGasHsmlFractional x softening
        self.set_cosmology(1.0, 0.0, comoving=False)

    def set_cosmology(self, a: float, hubble: float, comoving: bool = True) -> None:
        """Comoving factors at scale factor ``a`` (GADGET-2's hydra.c): the Hubble flow
        a^2 H of the pair velocities, fac_mu = a^(3(gamma-1)/2)/a, and 1/a^3 to turn
        comoving into physical densities. A static run has a = 1 and no Hubble flow."""
        g = self.gamma
        self.a = a
        self.a3inv = a**-3
        self.hubble_a2 = a * a * hubble if comoving else 0.0
        self.fac_mu = a ** (1.5 * (g - 1.0)) / a
        self.afac3 = a ** (1.5 * (1.0 - g))  # comoving -> physical sound speed
        # the viscosity limiter's conversion of a step in ln a to time and comoving units
        self.fac_vsic = hubble * a ** (3.0 * (g - 1.0)) if comoving else 1.0

    # --- fields ------------------------------------------------------------------
    def register_fields(self, p) -> None:
        for name in SCALAR_FIELDS:
            p.add_field(name)
        for name in (self.form.field, self.form.rate_field, "thermal_pred"):
            p.add_field(name)
        p.add_field("vel_pred", components=3)
        p.add_field("acc_hydro", components=3)
        p.add_field("min_ngb_bin", np.int8)

    def gas_view(self, p) -> dict:
        g = p.ngas
        return {"pos": p.pos[:g], "vel_pred": p.vel_pred, "mass": p.mass[:g],
                "h": p.smoothing_length, "density": p.density, "pressure": p.pressure,
                "sound_speed": p.sound_speed, "grad_h": p.grad_h, "balsara": p.balsara,
                "time_bin": p.time_bin[:g], "acc_hydro": p.acc_hydro,
                "dthermal_dt": getattr(p, self.form.rate_field),
                "max_signal_vel": p.max_signal_vel, "min_ngb_bin": p.min_ngb_bin}

    # --- trees and work sets --------------------------------------------------------
    def build_tree(self, p) -> None:
        """Sort the local gas along the Peano-Hilbert curve of the global key cube (the
        storage follows) and build the tree over it."""
        g = p.ngas
        self.cube = global_key_cube(p.pos[:g], self.box, self.periodic, self.comm)
        keys = keys_in_cube(p.pos[:g], self.cube) if g else np.zeros(0, np.int64)
        order = key_order(keys, p.ids[:g])
        if np.any(order != np.arange(g)):
            p.reorder_gas(order)
            keys = keys[order]
        self.local_keys = keys
        self.work = None
        if g:
            self.tree = Tree(np.ascontiguousarray(p.pos[:g]), keys, self.cube[0], self.cube[1],
                             LEAF_SIZE, self.periodic, self.box)
            self.node_h = self.tree.node_max(p.smoothing_length)
        else:
            self.tree = None

    def _work_set(self, p, fields: dict, ghosts: Ghosts | None) -> WorkSet:
        """A work set over the local gas (arrays ``fields``, name -> local array) and, if
        any, the ghosts' copies of the same fields."""
        g = p.ngas
        if ghosts is None or self.comm.size == 1:
            ws = WorkSet(fields, self.tree, None, None)
            return ws
        gpos = ghosts.send(np.ascontiguousarray(fields["pos"]))
        gkeys = keys_in_cube(gpos, self.cube) if gpos.shape[0] else np.zeros(0, np.int64)
        gids = ghosts.send(p.ids[:g])
        keys = np.concatenate([self.local_keys, gkeys])
        order = key_order(keys, np.concatenate([p.ids[:g], gids]))
        slot = np.empty_like(order)
        slot[order] = np.arange(order.size)
        arrays = {}
        for name, arr in fields.items():
            garr = gpos if name == "pos" else ghosts.send(np.ascontiguousarray(arr))
            arrays[name] = np.ascontiguousarray(np.concatenate([arr, garr])[order])
        tree = Tree(arrays["pos"], keys[order], self.cube[0], self.cube[1], LEAF_SIZE,
                    self.periodic, self.box)
        ws = WorkSet(arrays, tree, slot[:g], ghosts)
        ws.ghost_slots = slot[g:]
        return ws

    def neighbour_work_set(self, p, fields: dict) -> WorkSet:
        """A work set over the local gas (arrays ``fields``, name -> local array, with
        "pos" and "h") and every ghost that is a neighbour (r < max(h_i, h_j)) of any local
        gas particle, active or not: for loops whose targets are not only the active
        particles (conduction's exchange with inactive neighbours). Collective."""
        ghosts = None
        if self.comm.size > 1:
            g = p.ngas
            hmax = float(p.smoothing_length.max()) if g else 0.0
            ghosts = Ghosts(self.comm, np.ascontiguousarray(p.pos[:g]), p.smoothing_length,
                            hmax, self.periodic, self.box)
        return self._work_set(p, fields, ghosts)

    def _allow_growth(self, h_local, active) -> float:
        """The ghost margin for this rank's targets: their largest search radius with room
        to grow (infinite on one rank, where there are no ghosts)."""
        if self.comm.size == 1:
            return np.inf
        hmax = float(h_local[active].max()) if active.any() else 0.0
        return GHOST_HEADROOM * SEARCH_SLACK * hmax

    # --- stages ------------------------------------------------------------------
    def predict(self, p, vel_pred: np.ndarray, dt_pred: np.ndarray) -> None:
        """Velocities and thermal state of all gas at the current time.

        ``vel_pred`` are the predicted velocities of the gas; ``dt_pred`` is
        (t_now - t_mid) per gas particle, t_mid the middle of its step, where its kicked
        thermal variable lives (KDK leapfrog).
        """
        p.vel_pred = vel_pred
        thermal = getattr(p, self.form.field)
        rate = getattr(p, self.form.rate_field)
        pred = thermal + rate * dt_pred
        self._floor_thermal(pred, p.density)
        p.thermal_pred = pred
        self.update_pressure(p)

    def update_pressure(self, p) -> None:
        rho = p.density
        ok = rho > 0
        pressure = np.zeros_like(rho)
        pressure[ok] = self.form.pressure(p.thermal_pred[ok], rho[ok], self.gamma)
        p.pressure = pressure
        csnd = np.zeros_like(rho)
        csnd[ok] = np.sqrt(self.gamma * pressure[ok] / rho[ok])
        p.sound_speed = csnd

    def drift_density(self, p, dt: float, inactive: np.ndarray) -> None:
        """Advance rho and h of inactive gas by the velocity divergence (GADGET's drift)."""
        if dt == 0.0 or not inactive.any():
            return
        fac = np.exp(-p.div_v[inactive] * dt)
        fac = np.clip(fac, DRIFT_FACTOR_LIMIT**-3, DRIFT_FACTOR_LIMIT**3)
        p.density[inactive] *= fac
        p.smoothing_length[inactive] *= fac ** (-1.0 / 3.0)

    def density(self, p, active: np.ndarray) -> int:
        """h, density, grad-h factor, div v, |curl v| and Balsara factor of ``active`` gas.

        With several ranks the local gas is joined by ghosts within the targets' search
        radius; a target whose h would outgrow the ghosts' margin is redone with ghosts
        of a larger margin (all ranks take part in each round).
        """
        g = p.ngas
        h = p.smoothing_length
        unknown = active & ~(h > 0)
        if self.comm.allreduce_sum(int(np.count_nonzero(unknown))):
            self._first_guess(p, unknown)
        out_names = ("density", "grad_h", "div_v", "curl_v", "num_ngb")
        todo = active.copy()
        passes = 0
        for _ in range(16):
            margin = self._allow_growth(h, todo)
            ghosts = (Ghosts(self.comm, np.ascontiguousarray(p.pos[:g]), np.zeros(g), margin,
                             self.periodic, self.box) if self.comm.size > 1 else None)
            fields = {"pos": np.ascontiguousarray(p.pos[:g]), "vel_pred": p.vel_pred,
                      "mass": np.ascontiguousarray(p.mass[:g]), "h": h}
            ws = self._work_set(p, fields, ghosts)
            w = ws.arrays
            nw = w["h"].shape[0]
            active_w = ws.to_work(todo) if ws.local is not None else todo
            if ws.local is not None:
                active_w[ws.ghost_slots] = False
                out = {name: np.zeros(nw) for name in out_names}
            else:
                out = {name: getattr(p, name) for name in out_names}
            npass, raised, beyond = compute_density(
                ws.tree, active_w, w["pos"], w["vel_pred"], w["mass"], w["h"], out,
                kernel=self.kernel, des_ngb=self.des_ngb, tol=self.ngb_tol,
                periodic=self.periodic, box=self.box, min_h=self.min_h, max_radius=margin)
            passes += npass
            self.hmin_count += raised
            if ws.local is not None:
                done = todo & ~ws.to_local(beyond)
                h[:] = ws.to_local(w["h"])
                for name in out_names:
                    getattr(p, name)[done] = ws.to_local(out[name])[done]
                todo = todo & ws.to_local(beyond)
            else:
                todo = beyond
            if not self.comm.allreduce_sum(int(np.count_nonzero(todo))):
                break
        else:
            raise NumericalError("smoothing lengths kept outgrowing the ghost region")
        self.update_pressure(p)
        self._balsara(p, active)
        return passes

    def _first_guess(self, p, unknown) -> None:
        """h where the ICs give none: from the mean number density of the gas in the key
        cube, the same on every rank (a guess from the local tree would make the converged
        h depend on how the particles are split)."""
        n = self.comm.allreduce_sum(p.ngas)
        volume = self.cube[1] ** 3
        p.smoothing_length[unknown] = (self.des_ngb * volume / (NGB_NORM * max(n, 1))) ** (1 / 3)

    def _balsara(self, p, active) -> None:
        if not self.balsara_switch:
            p.balsara[active] = 1.0
            return
        dv = np.abs(p.div_v[active])
        h = p.smoothing_length[active]
        p.balsara[active] = dv / (dv + p.curl_v[active]
                                  + 1e-4 * p.sound_speed[active] / (self.fac_mu * h) + 1e-300)

    def initialise_thermal(self, p, u: np.ndarray) -> None:
        """Set the thermal variable from specific internal energies (after the first density)."""
        u = np.maximum(u, self.min_u)
        setattr(p, self.form.field, self.form.from_internal_energy(u, p.density * self.a3inv,
                                                                   self.gamma))
        p.thermal_pred = getattr(p, self.form.field)
        self.update_pressure(p)

    FORCE_INPUTS = ("pos", "vel_pred", "mass", "h", "density", "pressure", "sound_speed",
                    "grad_h", "balsara", "time_bin", "step_dt")

    def forces(self, p, active: np.ndarray, step_dt: np.ndarray) -> None:
        """SPH forces of ``active`` gas; ``step_dt`` are the particles' current steps in the
        timeline's variable (for the viscosity limiter). With several ranks the loop runs
        over the local gas and the ghosts that reach it or that it reaches."""
        g = p.ngas
        local = self.gas_view(p)
        local["step_dt"] = np.ascontiguousarray(step_dt, dtype=np.float64)
        ghosts = None
        if self.comm.size > 1:
            hmax = float(p.smoothing_length[active].max()) if active.any() else 0.0
            ghosts = Ghosts(self.comm, np.ascontiguousarray(p.pos[:g]), p.smoothing_length,
                            hmax, self.periodic, self.box)
        fields = {name: np.ascontiguousarray(local[name]) for name in self.FORCE_INPUTS}
        for term in self.pair_terms:  # gas fields (or the gas part of "all" fields)
            fields.update({name: np.ascontiguousarray(getattr(p, name)[:g])
                           for name in term.inputs})
        if self.decoupling_field is not None:
            fields["decoupled"] = np.ascontiguousarray(getattr(p, self.decoupling_field)[:g] > 0)
        ws = self._work_set(p, fields, ghosts)
        self.work = ws
        gas = dict(ws.arrays)
        if ws.local is None:
            active_w = active
            for name in ("acc_hydro", "dthermal_dt", "max_signal_vel", "min_ngb_bin"):
                gas[name] = local[name]
        else:
            nw = gas["h"].shape[0]
            active_w = ws.to_work(active)
            active_w[ws.ghost_slots] = False
            gas.update(acc_hydro=np.zeros((nw, 3)), dthermal_dt=np.zeros(nw),
                       max_signal_vel=np.zeros(nw), min_ngb_bin=np.zeros(nw, np.int8))
        effect_data, outputs = self._effect_data(p, ws)
        compute_forces(ws.tree, active_w, gas, ws.node_h, kernel=self.kernel,
                       thermal=self.thermal_id, sym=self.sym, alpha=self.alpha,
                       gamma=self.gamma, periodic=self.periodic, box=self.box,
                       hubble_a2=self.hubble_a2, fac_mu=self.fac_mu, a2=self.a * self.a,
                       fac_vsic=self.fac_vsic, max_group=GROUP_SIZE,
                       kernel_function=self.force_kernel, effect_data=effect_data,
                       decoupled=ws.arrays.get("decoupled"))
        if ws.local is not None:
            for name in ("acc_hydro", "dthermal_dt", "max_signal_vel", "min_ngb_bin"):
                local[name][active] = ws.to_local(gas[name])[active]
        for name, row in outputs.items():
            getattr(p, name)[active] = ws.to_local(effect_data[row])[active]

    def _effect_data(self, p, ws):
        """The effects' pair-term fields as the rows of one array in the loop's order,
        and {output field: its row} (:mod:`gadgetpy.hydro.pair_terms`)."""
        if not self.pair_terms:
            return NO_EFFECT_DATA, {}
        rows_in, outputs = [], {}
        k = 0
        for term in self.pair_terms:
            for name in term.inputs:
                rows_in.append((k, ws.arrays[name]))
                k += 1
            for name in term.outputs:
                outputs[name] = k
                k += 1
        data = np.zeros((k, ws.arrays["h"].shape[0]))
        for row, values in rows_in:
            data[row] = values
        return data, outputs

    def kick(self, p, idx: np.ndarray, dt: np.ndarray) -> None:
        """Advance the thermal variable of gas particles ``idx`` by ``dt``."""
        thermal = getattr(p, self.form.field)
        rate = getattr(p, self.form.rate_field)
        self._store_thermal(p, idx, thermal[idx] + rate[idx] * dt)

    def add_specific_energy(self, p, idx: np.ndarray, du: np.ndarray) -> None:
        """Add ``du`` (physical specific energy) to gas ``idx`` now, to the integrated and
        the predicted thermal variable alike (an exchange between particles, such as
        conduction's, whose sum over particles must stay zero in the energies)."""
        rho = np.maximum(p.density[idx], 1e-300) * self.a3inv
        change = self.form.from_internal_energy(du, rho, self.gamma)  # linear in u
        self._store_thermal(p, idx, getattr(p, self.form.field)[idx] + change)
        pred = p.thermal_pred[idx] + change
        self._floor_thermal(pred, p.density[idx])
        p.thermal_pred[idx] = pred

    def _store_thermal(self, p, idx, new) -> None:
        """Set the integrated thermal variable of ``idx`` to ``new``, raised to the floor;
        the floor's applications and the energy it adds are counted (logged)."""
        before = new.copy()
        bad = self._floor_thermal(new, p.density[idx])
        if bad.any():
            rho = np.maximum(p.density[idx][bad], 1e-300) * self.a3inv
            du = (self.form.internal_energy(new[bad], rho, self.gamma)
                  - self.form.internal_energy(np.maximum(before[bad], 0.0), rho, self.gamma))
            self.floor_energy += float(np.sum(p.mass[idx][bad] * du))
            self.clamp_count += int(bad.sum())
        getattr(p, self.form.field)[idx] = new

    def _floor_thermal(self, thermal, rho) -> np.ndarray:
        """Raise ``thermal`` to the floor (MinEgySpec, MinGasTemp, or zero); returns the mask
        of the entries raised."""
        nonfinite = ~np.isfinite(thermal)
        if nonfinite.any():
            raise NumericalError("the thermal variable of a gas particle became non-finite")
        bad = ~(thermal > 0)
        if self.min_u > 0:
            floor = self.form.from_internal_energy(np.full(thermal.shape, self.min_u),
                                                   np.maximum(rho, 1e-300) * self.a3inv,
                                                   self.gamma)
            bad |= thermal < floor
            thermal[bad] = floor[bad]
        else:
            thermal[bad] = 0.0
        return bad

    def timesteps(self, p, active: np.ndarray, acc_phys: np.ndarray) -> np.ndarray:
        """Physical hydro timesteps of ``active`` gas: the smallest of GADGET-4's criteria,

        - Courant: dt = 2 CourantFac a h / (a^(3(1-gamma)/2) v_sig,max),
        - kinematic: dt = sqrt(2 ErrTolIntAccuracy a h / |a_phys|),
        - smoothing-length change: dt = a^2 CourantFac |h / (dh/dt)| = 3 a^2 CourantFac / |div v|.
        """
        a = self.a
        vsig = p.max_signal_vel[active]
        h = p.smoothing_length[active]
        amag = np.sqrt(np.einsum("ij,ij->i", acc_phys, acc_phys))
        divv = np.abs(p.div_v[active])
        with np.errstate(divide="ignore", invalid="ignore"):
            dt = np.where(vsig > 0, 2.0 * self.courant * a * h / (self.afac3 * vsig), np.inf)
            dt = np.minimum(dt, np.where(amag > 0, np.sqrt(2.0 * self.eta * a * h / amag), np.inf))
            dt = np.minimum(dt, np.where(divv > 0, 3.0 * a * a * self.courant / divv, np.inf))
        return dt

    def limit_bins(self, p, active: np.ndarray, bins: np.ndarray):
        """Apply the timestep limiter (Saitoh & Makino 2009) to the new bins of ``active`` gas.

        No particle keeps a step longer than TimestepLimiterFactor times a neighbour's:
        the new bins of active particles are lowered until that holds among them (also
        across ranks, through the force loop's ghosts) and against the current bins of
        their inactive neighbours; inactive particles that violate it next to an active
        particle's new step are returned to be woken up. Returns (bins, wake mask).
        """
        g = p.ngas
        if self.limiter_bins is None:
            return bins, np.zeros(g, bool)
        bins = np.minimum(bins, p.min_ngb_bin[active].astype(np.int64) + self.limiter_bins)
        ws = self.work
        new_bin = np.full(g, 127, np.int8)
        active_w = ws.to_work(active)
        for _ in range(64):
            new_bin[active] = bins
            lowest = ws.to_local(lowest_neighbour_bin(
                ws.tree, active_w, ws.to_work(new_bin), ws.arrays["pos"], ws.arrays["h"],
                ws.node_h, periodic=self.periodic, box=self.box))
            limited = np.minimum(bins, lowest[active].astype(np.int64) + self.limiter_bins)
            changed = int(np.count_nonzero(limited != bins))
            bins = limited
            if not self.comm.allreduce_sum(changed):
                break
        wake = (~active) & (p.time_bin[:g].astype(np.int64)
                            > lowest.astype(np.int64) + self.limiter_bins)
        return bins, wake

    # --- restarts ---------------------------------------------------------------
    def restart_state(self) -> dict:
        return {"floors": [self.clamp_count, self.floor_energy, self.hmin_count]}

    def restore_state(self, state: dict) -> None:
        self.clamp_count, self.floor_energy, self.hmin_count = state["floors"]

    # --- the thermal state, for effects ----------------------------------------------
    def specific_energy(self, p, idx: np.ndarray) -> np.ndarray:
        """Physical specific internal energy of gas ``idx`` from the integrated thermal
        variable (at the end of their step, after the closing half-kick)."""
        rho = np.maximum(p.density[idx], 1e-300) * self.a3inv
        return self.form.internal_energy(getattr(p, self.form.field)[idx], rho, self.gamma)

    def set_specific_energy(self, p, idx: np.ndarray, u: np.ndarray) -> None:
        """Set the integrated thermal variable of gas ``idx`` to specific energies ``u``
        (entropy A = (gamma-1) u / rho^(gamma-1) in the entropy formulation)."""
        rho = np.maximum(p.density[idx], 1e-300) * self.a3inv
        getattr(p, self.form.field)[idx] = self.form.from_internal_energy(u, rho, self.gamma)

    # --- diagnostics and output --------------------------------------------------
    def internal_energy(self, p) -> np.ndarray:
        """Specific internal energy (physical) from the predicted thermal variable."""
        rho = np.maximum(p.density, 1e-300) * self.a3inv
        return self.form.internal_energy(p.thermal_pred, rho, self.gamma)

    def thermal_energy(self, p) -> float:
        """Thermal energy of this rank's gas."""
        return float(np.sum(p.mass[:p.ngas] * self.internal_energy(p)))

    def snapshot_fields(self, p) -> dict:
        return {"InternalEnergy": self.internal_energy(p), "Density": p.density.copy(),
                "SmoothingLength": p.smoothing_length.copy()}
