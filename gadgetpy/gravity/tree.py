"""Barnes–Hut tree gravity with monopole and quadrupole moments (GADGET-style).

Each target walks the shared oct-tree (:mod:`gadgetpy.tree.octree`) without a
stack. A node is used as a whole unless the opening criterion asks to open it:

- geometric (TypeOfOpeningCriterion 0): open if l > theta r;
- relative (1, GADGET-2 eq. 18): open if G M l^2 > alpha |a_old| r^4, and in any case
  if l > theta_max r (ErrTolThetaMax);
- always: if the target lies inside the node's cube enlarged by 20% in each direction
  (GADGET's node-extent test, |dx_d| < 0.6 l), or within the largest softening of the
  node or the target (node interactions are never softened).

Leaves are summed particle by particle with GADGET's spline softening, using the
larger of the two softening lengths. For TreePM the tree supplies only the
short-range part of the force: every interaction is multiplied by the erfc split
factors and nodes farther than RCUT r_s are skipped.

The multipole expansion of a node of mass M, centre of mass c and second moments
S_jk = sum m x_j x_k (about c) is written for a general radial kernel g(s)
(g = 1/s Newtonian, g = erfc(s / 2 r_s) / s short-range), s = x - c:

    phi = -G [M g + 1/2 (tr S D1 + s.S.s D2)]
    a   =  G [M D1 s + 1/2 (D2 (2 S.s + tr S s) + D3 (s.S.s) s)]

with D1 = g'/s, D2 = D1'/s, D3 = D2'/s, tabulated for the split kernel.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .softening import softened_force_factor, softened_potential_factor

SPLIT_TABLE_SIZE = 4096


@nb.njit(cache=True, inline="always")
def combine_children(k, nxt, m, com, S, hmax):
    """Moments of node k from those of its children (in key order): mass, centre of mass,
    second moments about it (parallel-axis theorem) and largest softening."""
    mk = 0.0
    cx = 0.0
    cy = 0.0
    cz = 0.0
    hk = 0.0
    c = k + 1
    while c < nxt[k]:
        mk += m[c]
        cx += m[c] * com[c, 0]
        cy += m[c] * com[c, 1]
        cz += m[c] * com[c, 2]
        hk = max(hk, hmax[c])
        c = nxt[c]
    if mk > 0:
        cx /= mk
        cy /= mk
        cz /= mk
    for q in range(6):
        S[k, q] = 0.0
    c = k + 1
    while c < nxt[k]:
        dx = com[c, 0] - cx
        dy = com[c, 1] - cy
        dz = com[c, 2] - cz
        mc = m[c]
        S[k, 0] += S[c, 0] + mc * dx * dx
        S[k, 1] += S[c, 1] + mc * dy * dy
        S[k, 2] += S[c, 2] + mc * dz * dz
        S[k, 3] += S[c, 3] + mc * dx * dy
        S[k, 4] += S[c, 4] + mc * dx * dz
        S[k, 5] += S[c, 5] + mc * dy * dz
        c = nxt[c]
    m[k] = mk
    com[k, 0] = cx
    com[k, 1] = cy
    com[k, 2] = cz
    hmax[k] = hk


@nb.njit(cache=True)
def node_moments(nnodes, start, count, nxt, leaf, pos, mass, soft):
    """Mass, centre of mass, second moments about it and largest softening per node."""
    m = np.zeros(nnodes)
    com = np.zeros((nnodes, 3))
    S = np.zeros((nnodes, 6))  # xx, yy, zz, xy, xz, yz
    hmax = np.zeros(nnodes)
    for k in range(nnodes - 1, -1, -1):
        if not leaf[k]:
            combine_children(k, nxt, m, com, S, hmax)
            continue
        mk = 0.0
        cx = 0.0
        cy = 0.0
        cz = 0.0
        hk = 0.0
        for i in range(start[k], start[k] + count[k]):
            mi = mass[i]
            mk += mi
            cx += mi * pos[i, 0]
            cy += mi * pos[i, 1]
            cz += mi * pos[i, 2]
            hk = max(hk, soft[i])
        if mk > 0:
            cx /= mk
            cy /= mk
            cz /= mk
        for i in range(start[k], start[k] + count[k]):
            mi = mass[i]
            dx = pos[i, 0] - cx
            dy = pos[i, 1] - cy
            dz = pos[i, 2] - cz
            S[k, 0] += mi * dx * dx
            S[k, 1] += mi * dy * dy
            S[k, 2] += mi * dz * dz
            S[k, 3] += mi * dx * dy
            S[k, 4] += mi * dx * dz
            S[k, 5] += mi * dy * dz
        m[k] = mk
        com[k, 0] = cx
        com[k, 1] = cy
        com[k, 2] = cz
        hmax[k] = hk
    return m, com, S, hmax


def split_table(umax):
    """Short-range factors T0..T3 of g = erfc(u)/s, u = s / (2 r_s), on [0, umax].

    g = T0/s, D1 = -T1/s^3, D2 = T2/s^5, D3 = -T3/s^7 (the Newtonian values are 1, 1, 3, 15).
    """
    from scipy.special import erfc

    u = np.linspace(0.0, umax, SPLIT_TABLE_SIZE)
    e = np.exp(-u * u) / math.sqrt(math.pi)
    t0 = erfc(u)
    t1 = t0 + 2.0 * u * e
    t2 = 3.0 * t1 + 4.0 * u**3 * e
    t3 = 5.0 * t2 + 8.0 * u**5 * e
    return np.ascontiguousarray(np.stack([t0, t1, t2, t3], axis=1)), umax / (SPLIT_TABLE_SIZE - 1)


@nb.njit(cache=True, inline="always", fastmath=True)
def _split_factors(s, inv2rs, table, du):
    u = s * inv2rs
    x = u / du
    i = int(x)
    if i >= table.shape[0] - 1:
        return 0.0, 0.0, 0.0, 0.0
    f = x - i
    g = 1.0 - f
    return (g * table[i, 0] + f * table[i + 1, 0], g * table[i, 1] + f * table[i + 1, 1],
            g * table[i, 2] + f * table[i + 1, 2], g * table[i, 3] + f * table[i + 1, 3])


# the columns of the node records of pack_nodes
NI_NEXT, NI_START, NI_COUNT, NI_OWNER = 0, 1, 2, 3
NF_COM, NF_MASS, NF_HALF, NF_HMAX, NF_CENTER, NF_BMIN, NF_BMAX, NF_S = 0, 3, 4, 5, 6, 9, 12, 15
NODE_FLOATS = 24  # 21 used; three 64-byte cache lines per node


def pack_nodes(start, count, nxt, leaf, owner, center, half, bmin, bmax, nmass, ncom, nS,
               nhmax):
    """The node records the walk reads: integers (next, first particle, particle count
    or -1 for an internal node, owning rank or -1) and floats (centre of mass, mass,
    half side, largest softening, geometric centre, tight bounds, second moments)."""
    nn = len(start)
    nodei = np.empty((nn, 4), np.int64)
    nodei[:, NI_NEXT] = nxt
    nodei[:, NI_START] = start
    nodei[:, NI_COUNT] = np.where(leaf, count, -1)
    nodei[:, NI_OWNER] = owner
    nodef = np.zeros((nn, NODE_FLOATS))
    nodef[:, NF_COM:NF_COM + 3] = ncom
    nodef[:, NF_MASS] = nmass
    nodef[:, NF_HALF] = half
    nodef[:, NF_HMAX] = nhmax
    nodef[:, NF_CENTER:NF_CENTER + 3] = center
    nodef[:, NF_BMIN:NF_BMIN + 3] = bmin
    nodef[:, NF_BMAX:NF_BMAX + 3] = bmax
    nodef[:, NF_S:NF_S + 6] = nS
    return nodei, nodef


@nb.njit(cache=True, parallel=True, fastmath=True)
def tree_walk(tpos, tsoft, taold, tself, tfirst, tlast, nodei, nodef, spos, smass, ssoft,
              criterion, theta, theta_max, alpha, G, quadrupole, periodic, box, split, rs,
              rcut, table, du, acc, pot, ninter, exports, nexport):
    """Accelerations and potentials at the targets ``tpos`` from the tree's particles.

    ``tself[i]`` is the tree index of target i (skipped as a source), -1 for none.
    Target i walks the nodes ``tfirst[i] <= k < tlast[i]`` (the whole tree, or one
    subtree when another rank asked for it). ``criterion`` 0: geometric with ``theta``;
    1: relative with ``alpha`` and ``|a_old| = taold``, guarded by ``theta_max``.
    A node with an owner ``>= 0`` stands for another rank's subtree (its multipoles
    only): where it would have to be opened, its index is recorded in ``exports[i]``
    (``nexport[i]`` of them; -1 if the buffer was too small) for that rank to walk.
    """
    half_box = 0.5 * box
    theta2 = theta * theta
    thetamax2 = theta_max * theta_max
    inv2rs = 0.5 / rs if split else 0.0
    rcut2 = rcut * rcut
    for i in nb.prange(tpos.shape[0]):
        x = tpos[i, 0]
        y = tpos[i, 1]
        z = tpos[i, 2]
        hi = tsoft[i]
        aold = alpha * taold[i]
        me = tself[i]
        ax = 0.0
        ay = 0.0
        az = 0.0
        ph = 0.0
        nint = 0
        nexp = 0
        k = tfirst[i]
        kend = tlast[i]
        while k < kend:
            if split:
                # nearest distance from the target to the node's particles
                d2 = 0.0
                for d in range(3):
                    p = x if d == 0 else (y if d == 1 else z)
                    c = 0.5 * (nodef[k, NF_BMIN + d] + nodef[k, NF_BMAX + d])
                    hw = 0.5 * (nodef[k, NF_BMAX + d] - nodef[k, NF_BMIN + d])
                    sd = abs(p - c)
                    if periodic and sd > half_box:
                        sd = box - sd
                    sd -= hw
                    if sd > 0.0:
                        d2 += sd * sd
                if d2 > rcut2:
                    k = nodei[k, NI_NEXT]
                    continue
            if nodei[k, NI_COUNT] >= 0:
                if nodei[k, NI_OWNER] >= 0:  # another rank's leaf: summed directly, there
                    if nexp >= 0:
                        if nexp < exports.shape[1]:
                            exports[i, nexp] = k
                            nexp += 1
                        else:
                            nexp = -1  # overflow: the caller walks this target again
                    k = nodei[k, NI_NEXT]
                    continue
                for j in range(nodei[k, NI_START], nodei[k, NI_START] + nodei[k, NI_COUNT]):
                    if j == me:
                        continue
                    dx = spos[j, 0] - x
                    dy = spos[j, 1] - y
                    dz = spos[j, 2] - z
                    if periodic:
                        if dx > half_box:
                            dx -= box
                        elif dx < -half_box:
                            dx += box
                        if dy > half_box:
                            dy -= box
                        elif dy < -half_box:
                            dy += box
                        if dz > half_box:
                            dz -= box
                        elif dz < -half_box:
                            dz += box
                    r2 = dx * dx + dy * dy + dz * dz
                    if r2 == 0.0:
                        continue
                    r = math.sqrt(r2)
                    h = max(hi, ssoft[j])
                    mj = smass[j]
                    fac = softened_force_factor(r, h)
                    wp = softened_potential_factor(r, h)
                    if split:
                        t0, t1, t2, t3 = _split_factors(r, inv2rs, table, du)
                        fac *= t1
                        wp *= t0
                    ax += mj * fac * dx
                    ay += mj * fac * dy
                    az += mj * fac * dz
                    ph += mj * wp
                    nint += 1
                k = nodei[k, NI_NEXT]
                continue
            dx = nodef[k, NF_COM] - x
            dy = nodef[k, NF_COM + 1] - y
            dz = nodef[k, NF_COM + 2] - z
            if periodic:
                if dx > half_box:
                    dx -= box
                elif dx < -half_box:
                    dx += box
                if dy > half_box:
                    dy -= box
                elif dy < -half_box:
                    dy += box
                if dz > half_box:
                    dz -= box
                elif dz < -half_box:
                    dz += box
            r2 = dx * dx + dy * dy + dz * dz
            l = 2.0 * nodef[k, NF_HALF]
            l2 = l * l
            mk = nodef[k, NF_MASS]
            if criterion == 0:
                opn = l2 > theta2 * r2
            else:
                opn = G * mk * l2 > aold * r2 * r2 or l2 > thetamax2 * r2
            if not opn:
                hk = max(hi, nodef[k, NF_HMAX])
                if r2 < hk * hk:
                    opn = True
            if not opn:
                ex = nodef[k, NF_CENTER] - x
                ey = nodef[k, NF_CENTER + 1] - y
                ez = nodef[k, NF_CENTER + 2] - z
                if periodic:
                    if ex > half_box:
                        ex -= box
                    elif ex < -half_box:
                        ex += box
                    if ey > half_box:
                        ey -= box
                    elif ey < -half_box:
                        ey += box
                    if ez > half_box:
                        ez -= box
                    elif ez < -half_box:
                        ez += box
                lim = 0.6 * l
                if abs(ex) < lim and abs(ey) < lim and abs(ez) < lim:
                    opn = True
            if opn:
                if nodei[k, NI_OWNER] >= 0:  # another rank's subtree: it will do this part
                    if nexp >= 0:
                        if nexp < exports.shape[1]:
                            exports[i, nexp] = k
                            nexp += 1
                        else:
                            nexp = -1  # overflow: the caller walks this target again
                    k = nodei[k, NI_NEXT]
                    continue
                k += 1
                continue
            # node interaction: s = x - c = -(dx, dy, dz)
            r = math.sqrt(r2)
            rinv = 1.0 / r
            rinv2 = rinv * rinv
            if split:
                t0, t1, t2, t3 = _split_factors(r, inv2rs, table, du)
            else:
                t0 = 1.0
                t1 = 1.0
                t2 = 3.0
                t3 = 15.0
            g0 = t0 * rinv
            d1 = -t1 * rinv * rinv2
            # monopole: a = G M D1 s = -G M D1 (dx, dy, dz)
            ax -= mk * d1 * dx
            ay -= mk * d1 * dy
            az -= mk * d1 * dz
            ph -= mk * g0
            if quadrupole:
                d2 = t2 * rinv2 * rinv2 * rinv
                d3 = -t3 * rinv2 * rinv2 * rinv2 * rinv
                sx = -dx
                sy = -dy
                sz = -dz
                Sxx = nodef[k, NF_S + 0]
                Syy = nodef[k, NF_S + 1]
                Szz = nodef[k, NF_S + 2]
                Sxy = nodef[k, NF_S + 3]
                Sxz = nodef[k, NF_S + 4]
                Syz = nodef[k, NF_S + 5]
                trS = Sxx + Syy + Szz
                qx = Sxx * sx + Sxy * sy + Sxz * sz
                qy = Sxy * sx + Syy * sy + Syz * sz
                qz = Sxz * sx + Syz * sy + Szz * sz
                sqs = sx * qx + sy * qy + sz * qz
                ax += 0.5 * (d2 * (2.0 * qx + trS * sx) + d3 * sqs * sx)
                ay += 0.5 * (d2 * (2.0 * qy + trS * sy) + d3 * sqs * sy)
                az += 0.5 * (d2 * (2.0 * qz + trS * sz) + d3 * sqs * sz)
                ph -= 0.5 * (trS * d1 + sqs * d2)
            nint += 1
            k = nodei[k, NI_NEXT]
        acc[i, 0] = G * ax
        acc[i, 1] = G * ay
        acc[i, 2] = G * az
        pot[i] = G * ph
        ninter[i] = nint
        nexport[i] = nexp


@nb.njit(cache=True, parallel=True, fastmath=True)
def direct_sum(tpos, tsoft, spos, smass, ssoft, G, acc, pot):
    """Softened direct summation (the reference for force-error measurements)."""
    for i in nb.prange(tpos.shape[0]):
        ax = 0.0
        ay = 0.0
        az = 0.0
        ph = 0.0
        for j in range(spos.shape[0]):
            dx = spos[j, 0] - tpos[i, 0]
            dy = spos[j, 1] - tpos[i, 1]
            dz = spos[j, 2] - tpos[i, 2]
            r2 = dx * dx + dy * dy + dz * dz
            if r2 == 0.0:
                continue
            r = math.sqrt(r2)
            h = max(tsoft[i], ssoft[j])
            fac = smass[j] * softened_force_factor(r, h)
            ax += fac * dx
            ay += fac * dy
            az += fac * dz
            ph += smass[j] * softened_potential_factor(r, h)
        acc[i, 0] = G * ax
        acc[i, 1] = G * ay
        acc[i, 2] = G * az
        pot[i] = G * ph
