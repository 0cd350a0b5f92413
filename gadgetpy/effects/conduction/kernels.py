"""The neighbour loops of thermal conduction (numba), over a work set of the SPH solver
(local gas and, under MPI, its ghosts, in key order, with their oct-tree).

Neighbours are the pairs with r < max(h_i, h_j), as in the force loop, so that every
pair is seen from both of its particles and its exchange is antisymmetric.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ...hydro.forces import lowest_neighbour_bin
from ...hydro.kernels import kernel_dw
from ...tree.walk import group_leaves, nearest, point_box_dist2


def neighbours_of(tree, active, pos, h, node_h, *, periodic, box):
    """Mask of the particles that are neighbours of an ``active`` one (or active): those
    the timestep limiter's search finds an active neighbour for."""
    lowest = lowest_neighbour_bin(tree, active, np.zeros(h.size, np.int8), pos, h, node_h,
                                  periodic=periodic, box=box)
    return (lowest < 127) | active


@nb.njit(cache=True, parallel=True)
def _gradient(groups, target, pos, h, mass, rho, value, kind, nnodes, start, count, nxt, leaf,
              bmin, bmax, node_h, periodic, box, grad):
    half_box = 0.5 * box
    for g in nb.prange(groups.size):
        s, e, buf, nl = group_leaves(groups[g], start, count, target, pos, h, 1.0, nnodes, nxt,
                                     leaf, bmin, bmax, node_h, False, periodic, box)
        if nl < 0:
            continue
        for i in range(s, e):
            if not target[i]:
                continue
            hi = h[i]
            hinv = 1.0 / hi
            hinv4 = hinv * hinv * hinv * hinv
            gx = 0.0
            gy = 0.0
            gz = 0.0
            for c in range(nl):
                k = buf[c]
                if point_box_dist2(pos[i, 0], pos[i, 1], pos[i, 2], bmin, bmax, k, periodic,
                                   box, half_box) >= hi * hi:
                    continue
                for j in range(start[k], start[k] + count[k]):
                    dx = nearest(pos[i, 0] - pos[j, 0], periodic, box, half_box)
                    dy = nearest(pos[i, 1] - pos[j, 1], periodic, box, half_box)
                    dz = nearest(pos[i, 2] - pos[j, 2], periodic, box, half_box)
                    r2 = dx * dx + dy * dy + dz * dz
                    if r2 >= hi * hi or r2 == 0.0:
                        continue
                    r = math.sqrt(r2)
                    # grad_i W(r, h_i) = dW/dr (x_i - x_j) / r
                    f = mass[j] * (value[j] - value[i]) * kernel_dw(r * hinv, kind) * hinv4 / r
                    gx += f * dx
                    gy += f * dy
                    gz += f * dz
            grad[i] = math.sqrt(gx * gx + gy * gy + gz * gz) / rho[i]


def gradient_magnitude(tree, target, pos, h, mass, rho, value, node_h, *, kernel, periodic,
                       box, max_group=32):
    """|grad value| of the ``target`` particles, the SPH estimate
    (1/rho_i) sum_j m_j (value_j - value_i) grad_i W(r_ij, h_i) (0 elsewhere)."""
    grad = np.zeros(h.size)
    _gradient(tree.groups(max_group), target, pos, h, mass, rho, value, kernel, tree.nnodes,
              tree.start, tree.count, tree.next, tree.leaf, tree.bmin, tree.bmax, node_h,
              periodic, float(box), grad)
    return grad


@nb.njit(cache=True, parallel=True)
def _exchange(groups, target, step, pos, h, mass, rho, u, conductivity, kind, nnodes, start,
              count, nxt, leaf, bmin, bmax, node_h, periodic, box, heat):
    half_box = 0.5 * box
    for g in nb.prange(groups.size):
        s, e, buf, nl = group_leaves(groups[g], start, count, target, pos, h, 1.0, nnodes, nxt,
                                     leaf, bmin, bmax, node_h, True, periodic, box)
        if nl < 0:
            continue
        for i in range(s, e):
            if not target[i]:
                continue
            hi = h[i]
            hinv = 1.0 / hi
            hinv4 = hinv * hinv * hinv * hinv
            ki = conductivity[i]
            q = 0.0
            for c in range(nl):
                k = buf[c]
                rk = max(hi, node_h[k])
                if point_box_dist2(pos[i, 0], pos[i, 1], pos[i, 2], bmin, bmax, k, periodic,
                                   box, half_box) >= rk * rk:
                    continue
                for j in range(start[k], start[k] + count[k]):
                    dt = step[i] + step[j]  # the pair exchanges over both steps that end now
                    if dt == 0.0:
                        continue
                    kj = conductivity[j]
                    if ki + kj <= 0.0:
                        continue
                    dx = nearest(pos[i, 0] - pos[j, 0], periodic, box, half_box)
                    dy = nearest(pos[i, 1] - pos[j, 1], periodic, box, half_box)
                    dz = nearest(pos[i, 2] - pos[j, 2], periodic, box, half_box)
                    r2 = dx * dx + dy * dy + dz * dz
                    hj = h[j]
                    if (r2 >= hi * hi and r2 >= hj * hj) or r2 == 0.0:
                        continue
                    r = math.sqrt(r2)
                    dwi = kernel_dw(r * hinv, kind) * hinv4 if r < hi else 0.0
                    hjinv = 1.0 / hj
                    dwj = kernel_dw(r * hjinv, kind) * (hjinv * hjinv * hjinv * hjinv) if r < hj else 0.0
                    # the seed's kappa_ij = kappa_i kappa_j / (kappa_i + kappa_j) enters
                    # Brookshaw's (kappa_i + kappa_j) as 4 kappa_ij (equal for equal kappa)
                    kij = 4.0 * (ki * kj) / (ki + kj)
                    # E_ij: the power into i (dW/dr < 0: heat flows from hot to cold)
                    power = ((mass[i] * mass[j]) / (rho[i] * rho[j]) * kij * (u[i] - u[j])
                             * (0.5 * (dwi + dwj)) / r)
                    q += 0.5 * dt * power
            heat[i] = q


def exchange(tree, target, step, pos, h, mass, rho, u, conductivity, node_h, *, kernel,
             periodic, box, max_group=32):
    """The heat each ``target`` gains from its neighbours over the steps that end now:
    (1/2) sum_j (dt_i + dt_j) E_ij (the seed's A'_i with its sum over j, k), where
    ``step`` is a particle's step if it ends now and 0 otherwise, and

        E_ij = m_i m_j / (rho_i rho_j) 4 kappa_ij (u_i - u_j) (dW_ij/dr) / r_ij

    is the power flowing into i (Brookshaw 1985 in energy variables: ``conductivity``
    kappa dT/du per particle, u the specific energy). E_ij = -E_ji, so the heats sum to
    zero over all particles, whatever the steps. Units: those of the inputs."""
    heat = np.zeros(h.size)
    _exchange(tree.groups(max_group), target, step, pos, h, mass, rho, u, conductivity,
              kernel, tree.nnodes, tree.start, tree.count, tree.next, tree.leaf, tree.bmin,
              tree.bmax, node_h, periodic, float(box), heat)
    return heat
