"""Cosmological initial conditions (GADGET-4's built-in N-GenIC): a Gaussian random
field with the linear power spectrum of :mod:`gadgetpy.ics.power_spectrum`, imposed
on a particle grid (or a tiled glass) with Zel'dovich or second-order Lagrangian
perturbation theory (2LPT).

Particles (``ICGas: true``, GADGET-4's GENERATE_GAS_IN_ICS): GridSize^3 gas
particles (type 0) and GridSize^3 dark-matter particles (type 1) on two interleaved
grids, dark matter at q = i L/N (GADGET-4's CREATE_GRID), gas at q = (i + 1/2) L/N in
each dimension. The total matter mass Omega0 rho_crit L^3, rho_crit = 3 H0^2 / (8 pi G),
is shared in the ratio OmegaBaryon : (Omega0 - OmegaBaryon). IDs: dark matter
1..N^3 in grid order (x slowest), gas N^3+1..2N^3, as GADGET-4 numbers them.

Random field. delta(x) = sum_k delta_k exp(i k.x) over the FFT grid of GridSize^3
cells; each mode has |delta_k|^2 = -ln(u1) P(k) / L^3 (a Rayleigh-distributed
amplitude, as N-GenIC draws it) and phase 2 pi u2. The two uniforms u1, u2 of a
mode are a counter-based hash (SplitMix64 finaliser) of (Seed, kx, ky, kz), the
integer wave vector of the mode's canonical member of the pair (k, -k): the field
therefore depends only on Seed and the mode, not on how the grid is cut into chunks
(or ranks), and a finer GridSize with the same Seed and BoxSize reproduces every
mode of a coarser one (N-GenIC's seed table gets the same "inside-out" property).
The realisation is *not* the one GADGET-4 draws for the same Seed (GADGET-4 uses
GSL's ranlxd1 through a per-column seed table). Hermitian symmetry is exact (the
partner of a mode is computed from the same hash and conjugated); the k = 0 mode
and every mode on a Nyquist plane (|n_i| = N/2) are zero (GADGET-4 keeps the
Nyquist planes except their self-conjugate modes; a first derivative i k of a
Nyquist mode has no real-valued counterpart on the grid, so they are left out
here). ``SphereMode = 1`` keeps |n| <= NSample/2 (a sphere in k-space), ``0`` keeps
|n_i| <= NSample/2 (a cube), as GADGET-4.

Displacements (Scoccimarro 1998; Crocce, Pueblas & Scoccimarro 2006), with
phi^(1)_k = -delta_k / k^2 the z = 0 linear potential and D = D(a):

    x = q - D grad phi^(1) + D2 grad phi^(2),
    lap phi^(2) = sum_{i<j} [phi^(1)_ii phi^(1)_jj - (phi^(1)_ij)^2],
    D2 = -3/7 D^2 Omega_m(a)^(-1/143),
    dx/dt = H(a) [f1 (x1 - q) + f2 (x2 - x1)],   f1 = dln D/dln a,  f2 = 2 Omega_m(a)^(6/11);

the products of second derivatives are formed in real space and transformed back
(GADGET-4's NGENIC_2LPT). The gas grid's displacement is the same field evaluated
half a cell away: an exact spectral shift exp(i k.Delta), not an interpolation.
Velocities are returned in GADGET's file convention, ``sqrt(a) dx/dt`` (the
peculiar velocity a dx/dt divided by sqrt(a)). With ``GlassFile`` the glass is
tiled and the displacements are interpolated (trilinear, as GADGET-4's CIC
read-out) from the FFT grid to the glass positions.

Memory: the fields are single precision (complex64/float32); with 2LPT the
generator holds at most six grids of GridSize^3 single-precision numbers (complex
half-grids count as one) besides the particle arrays: ~0.8 GB at 324^3. The
particles are filled in place in their Particles store. The gas gets the
specific energy of ``InitGasTemp`` (0: u = 0).

Everything is deterministic for a given Seed, GridSize and thread count; the
random modes are also bitwise independent of the chunking (``chunk``) and of the
number of threads, the FFTs (FFTW_ESTIMATE plans) may round differently with a
different number of FFTW threads.

MPI ranks (``generate(params, comm)``, as :func:`gadgetpy.ics.load.initial_state` calls
it; ``DISTRIBUTED = True``): a 2 x 324^3 box needs ~0.8 GB of fields and ~2 GB of
particles, more than one rank of a cluster node should hold, so each rank makes only its
share, with the slab decomposition of N-GenIC / GADGET-4's ngenic (FFTW-MPI's slab
layout, FFTW 3 manual sec. 6.4 "MPI Data Distribution"; the same decomposition as the
PM mesh of :mod:`gadgetpy.gravity.pm`, Springel 2005, MNRAS 364, 1105, sec. 5):

* rank r generates only its k-slab of modes, all kx and the ky-rows [y0_r, y1_r)
  (:func:`linear_modes` with ``rows``; the modes are a hash of (Seed, k), so they are
  the same numbers on any number of ranks);
* the displacement fields and the 2LPT source (its real-space products included) use
  the distributed FFT :class:`gadgetpy.parallel.fft.SlabFFT` (:class:`SpectralGrid`):
  real fields are the rank's x-planes [x0_r, x1_r) of the grid;
* the rank creates the particles of its x-planes of the particle grid (gas and dark
  matter), or with ``GlassFile`` the glass points whose grid plane floor(x N / L) lies
  in its slab; the trilinear read-out then needs the one plane after the slab, sent by
  its owner. IDs are those of one rank (dark matter 1..N^3 in grid order, gas N^3+1..).

One rank is the case of one slab, the whole grid: the transforms need no transpose and
the read-out wraps onto the first plane, so the memory is that of the six grids above.
Memory per rank on several ranks is O(N^3 / ranks): about eight grids / ranks of
single-precision fields (the six above and the transposes' buffers) besides the rank's
particles; the glass selection reads every glass point's x once (O(N) arithmetic, no
memory). The distributed FFT runs the same 1D sub-transforms in the same order as
FFTW's serial 3D plan, so on a given machine the particles are the same bit for bit on
any number of ranks (tested on 1, 2 and 4); the domain decomposition then redistributes
them.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..config.param import UNSET, Param
from ..errors import ParameterError
from ..gravity.mesh import window, wrap3
from ..parallel.fft import SlabFFT
from ..particles import Particles

# gadgetpy.ics.load calls generate(params, comm=comm): on several ranks each makes only
# its share of the particles (its slab of the particle grid)
DISTRIBUTED = True

PARAMETERS = [
    Param("GridSize", "int", 32, "particles per dimension of each grid (dark matter and gas) and "
          "FFT cells per dimension of the displacement field", low=2, group="ics"),
    Param("NSample", "int", 0, "largest wave number used, k_max = 2 pi / BoxSize NSample / 2 "
          "(GADGET-4's NSample; 0: GridSize)", low=0, group="ics"),
    Param("Seed", "int", 123456, "seed of the random field (same Seed and BoxSize: the same "
          "modes at any GridSize)", low=0, group="ics"),
    Param("Sigma8", "float", 0.8, "rms linear density contrast in top-hat spheres of 8 Mpc/h "
          "at z = 0", low=0.0, low_open=True, group="ics"),
    Param("PrimordialIndex", "float", 1.0, "tilt n: the spectrum is multiplied by k^(n-1)",
          group="ics"),
    Param("PowerSpectrumType", "int", 1, "as GADGET-4: 1 Eisenstein & Hu 1998, 2 table in "
          "PowerSpectrumFile, any other value Efstathiou et al. 1992 with ShapeGamma", low=0,
          group="ics"),
    Param("PowerSpectrumBaryonWiggles", "bool", False, "with PowerSpectrumType 1: the full "
          "Eisenstein & Hu fit with baryon oscillations instead of the no-wiggle one",
          group="ics"),
    Param("PowerSpectrumFile", "str", UNSET, "tabulated spectrum: lines 'log10 k  log10 "
          "Delta^2', k in h / InputSpectrum_UnitLength_in_cm (PowerSpectrumType 2)",
          group="ics"),
    Param("ShapeGamma", "float", 0.21, "shape parameter Gamma of the Efstathiou spectrum "
          "(PowerSpectrumType 3)", low=0.0, low_open=True, group="ics"),
    Param("InputSpectrum_UnitLength_in_cm", "float", 3.085678e24, "length unit of k in "
          "PowerSpectrumFile", unit="cm/h", low=0.0, low_open=True, group="ics"),
    Param("ReNormalizeInputSpectrum", "bool", True, "rescale the tabulated spectrum to Sigma8 "
          "at z = 0 (false: the table holds at TimeBegin)", group="ics"),
    Param("SphereMode", "int", 1, "1: only modes with |k| <= k_max (a sphere), 0: "
          "|k_x|, |k_y|, |k_z| <= k_max (a cube)", choices=(0, 1), group="ics"),
    Param("ICLPT", "int", 2, "order of Lagrangian perturbation theory: 1 Zel'dovich, 2 2LPT "
          "(GADGET-4's NGENIC_2LPT)", choices=(1, 2), group="ics"),
    Param("ICGas", "bool", True, "gas and dark matter on two interleaved grids (GADGET-4's "
          "GENERATE_GAS_IN_ICS); false: dark matter only", group="ics"),
    Param("GlassFile", "str", UNSET, "GADGET HDF5 file of a glass to tile instead of the grid "
          "(unset: grid)", group="ics"),
]

_TWO_PI = 2.0 * math.pi
_U53 = 1.0 / 9007199254740992.0  # 2^-53


# ---------------------------------------------------------------------------
# random modes
# ---------------------------------------------------------------------------
@nb.njit(cache=True, inline="always")
def _mix64(z):
    """SplitMix64 finaliser: a bijective 64-bit mixer (Steele, Lea & Flood 2014)."""
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@nb.njit(cache=True, inline="always")
def _mode_uniforms(seed, nx, ny, nz):
    """(u1 in (0, 1], u2 in [0, 1)) of the integer wave vector (nx, ny, nz)."""
    off = np.int64(1) << np.int64(40)
    h = _mix64(np.uint64(seed) + np.uint64(0x9E3779B97F4A7C15))
    h = _mix64(h + np.uint64(nx + off))
    h = _mix64(h + np.uint64(ny + off))
    h = _mix64(h + np.uint64(nz + off))
    a = _mix64(h ^ np.uint64(0x632BE59BD9B4E019))
    b = _mix64(h ^ np.uint64(0x8CB92BA72F3D8DD7))
    u1 = (np.float64(a >> np.uint64(11)) + 1.0) * _U53
    u2 = np.float64(b >> np.uint64(11)) * _U53
    return u1, u2


@nb.njit(cache=True, inline="always")
def _signed(i, n):
    return i if 2 * i < n else i - n


@nb.njit(cache=True, parallel=True)
def _fill_modes(out, x0, y0, n, seed, var_of_n2, sphere, nhalf):
    """delta_k of the x-planes [x0, x0 + out.shape[0]) and y-rows [y0, y0 + out.shape[1])
    of the r2c layout (n, n, n//2+1)."""
    nxl = out.shape[0]
    nyl = out.shape[1]
    nzh = out.shape[2]
    even = n % 2 == 0
    for a in nb.prange(nxl):
        sx = _signed(x0 + a, n)
        for b in range(nyl):
            iy = y0 + b
            sy = _signed(iy, n)
            for iz in range(nzh):
                sz = iz
                n2 = sx * sx + sy * sy + sz * sz
                keep = n2 > 0
                if even and (2 * abs(sx) == n or 2 * abs(sy) == n or 2 * sz == n):
                    keep = False
                if sphere:
                    if n2 > nhalf * nhalf:
                        keep = False
                elif abs(sx) > nhalf or abs(sy) > nhalf or sz > nhalf:
                    keep = False
                if not keep:
                    out[a, b, iz] = 0.0
                    continue
                cx = sx
                cy = sy
                conj = False
                if sz == 0 and (sy < 0 or (sy == 0 and sx < 0)):
                    conj = True
                    cx = -sx
                    cy = -sy
                u1, u2 = _mode_uniforms(seed, cx, cy, sz)
                amp = math.sqrt(-math.log(u1) * var_of_n2[n2])
                ph = _TWO_PI * u2
                im = amp * math.sin(ph)
                if conj:
                    im = -im
                out[a, b, iz] = complex(amp * math.cos(ph), im)


def mode_variances(power, n: int, box: float, growth: float = 1.0) -> np.ndarray:
    """<|delta_k|^2> = D^2 P(k) / L^3 for every integer n^2 = nx^2 + ny^2 + nz^2 of the grid."""
    n2 = np.arange(3 * (n // 2 + 1) ** 2 + 1, dtype=np.float64)
    k = _TWO_PI / box * np.sqrt(n2)
    var = np.zeros_like(n2)
    var[1:] = power.P(k[1:]) * growth**2 / box**3
    return var


def linear_modes(power, n: int, box: float, seed: int, *, nsample: int | None = None,
                 sphere_mode: int = 1, growth: float = 1.0, chunk: int | None = None,
                 rows: tuple[int, int] | None = None) -> np.ndarray:
    """The Fourier modes delta_k (complex64, r2c layout (n, n, n//2+1)) of the linear density
    field scaled by ``growth`` (1: z = 0), such that delta(x) = sum_k delta_k exp(i k.x).

    ``rows`` = (y0, y1): only the ky-rows [y0, y1) (all kx), a rank's k-slab of the
    distributed FFT (:class:`gadgetpy.parallel.fft.SlabFFT`); None: all of them. ``chunk``
    x-planes are filled per call (None: all); the modes depend on neither.
    """
    nsample = n if not nsample else int(nsample)
    y0, y1 = (0, n) if rows is None else (int(rows[0]), int(rows[1]))
    var = mode_variances(power, n, box, growth)
    out = np.empty((n, y1 - y0, n // 2 + 1), dtype=np.complex64)
    step = n if not chunk else max(1, int(chunk))
    for x0 in range(0, n, step):
        _fill_modes(out[x0:x0 + step], x0, y0, n, int(seed), var, bool(sphere_mode), nsample // 2)
    return out


# ---------------------------------------------------------------------------
# spectral operators
# ---------------------------------------------------------------------------
@nb.njit(cache=True, parallel=True)
def _spectral_op(src, dst, y0, n, kf, op, ia, ib, shift, fac):
    """dst = fac * O(k) src with O = i k_ia / k^2 (op 0) or k_ia k_ib / k^2 (op 1), times
    exp(i k.(shift, shift, shift) L/n); the k = 0 mode and the Nyquist planes are zeroed.
    ``src`` holds all kx and the ky-rows [y0, y0 + src.shape[1])."""
    nzh = src.shape[2]
    nyl = src.shape[1]
    even = n % 2 == 0
    for ix in nb.prange(n):
        sx = _signed(ix, n)
        for iy in range(nyl):
            sy = _signed(y0 + iy, n)
            for iz in range(nzh):
                sz = iz
                n2 = sx * sx + sy * sy + sz * sz
                if n2 == 0 or (even and (2 * abs(sx) == n or 2 * abs(sy) == n or 2 * sz == n)):
                    dst[ix, iy, iz] = 0.0
                    continue
                if ia == 0:
                    ka = sx
                elif ia == 1:
                    ka = sy
                else:
                    ka = sz
                if op == 0:
                    m = complex(0.0, fac * ka / (kf * n2))
                else:
                    if ib == 0:
                        kb = sx
                    elif ib == 1:
                        kb = sy
                    else:
                        kb = sz
                    m = complex(fac * ka * kb / n2, 0.0)
                if shift != 0.0:
                    ph = _TWO_PI * shift * (sx + sy + sz) / n
                    m = m * complex(math.cos(ph), math.sin(ph))
                v = src[ix, iy, iz]
                dst[ix, iy, iz] = complex(v.real, v.imag) * m


@nb.njit(cache=True, parallel=True)
def _source_init(a, b, c):
    """a <- a b + a c + b c (in place)."""
    for i in nb.prange(a.shape[0]):
        for j in range(a.shape[1]):
            for k in range(a.shape[2]):
                x = a[i, j, k]
                y = b[i, j, k]
                z = c[i, j, k]
                a[i, j, k] = x * (y + z) + y * z


@nb.njit(cache=True, parallel=True)
def _source_sub_square(a, t):
    for i in nb.prange(a.shape[0]):
        for j in range(a.shape[1]):
            for k in range(a.shape[2]):
                a[i, j, k] -= t[i, j, k] * t[i, j, k]


class SpectralGrid:
    """FFTs (single precision) and spectral derivatives on the n^3 grid of a box, over the
    x-slabs of the ranks of ``comm`` (None: one rank, the whole grid) with the
    distributed FFT :class:`gadgetpy.parallel.fft.SlabFFT`.

    Fourier fields are this rank's k-slab (all kx, the ky-rows [y0, y1), kz >= 0); real
    fields its x-planes [x0, x1). ``backward`` is the unnormalised c2r sum
    f(x) = sum_k f_k exp(i k.x); :meth:`forward` returns f_k = (1/n^3) sum_x f(x)
    exp(-i k.x), so the two are inverse. Every method is collective.
    """

    def __init__(self, n: int, box: float, comm=None, threads: int | None = None):
        self.n = int(n)
        self.box = float(box)
        self.kf = _TWO_PI / self.box
        if threads is None:
            threads = nb.get_num_threads()
        self.fft = SlabFFT((self.n, self.n, self.n), comm, dtype=np.float32, threads=threads)
        self.x0, self.x1 = self.fft.x0, self.fft.x1
        self.y0, self.y1 = self.fft.y0, self.fft.y1
        self.rbuf = self.fft.real

    def forward(self, real) -> np.ndarray:
        """f_k (complex64, this rank's k-slab, a new array) of this rank's real planes."""
        self.rbuf[...] = real
        self.fft.forward()
        out = self.fft.kslab.copy()
        out *= np.float32(1.0 / self.n**3)
        return out

    def gradient(self, field_k, axis: int, shift: float = 0.0, fac: float = 1.0) -> np.ndarray:
        """Real field of fac * (i k_axis / k^2) field_k, evaluated at the grid nodes shifted by
        ``shift`` cells in every dimension, on this rank's planes (the buffer ``rbuf``,
        overwritten by the next call)."""
        _spectral_op(field_k, self.fft.kslab, self.y0, self.n, self.kf, 0, axis, 0, float(shift),
                     float(fac))
        self.fft.backward()
        return self.rbuf

    def hessian(self, field_k, i: int, j: int) -> np.ndarray:
        """Real field of (k_i k_j / k^2) field_k (= phi_ij for lap phi = field) on this rank's
        planes, in ``rbuf``."""
        _spectral_op(field_k, self.fft.kslab, self.y0, self.n, self.kf, 1, i, j, 0.0, 1.0)
        self.fft.backward()
        return self.rbuf

    def with_next_plane(self, field) -> np.ndarray:
        """This rank's planes of ``field`` followed by the plane x1 (mod n) of the rank that
        owns it: the ghost plane of a trilinear read-out. ``field`` itself when this rank
        holds every plane (one rank: the read-out wraps onto plane 0). Collective."""
        n = self.n
        nx = self.x1 - self.x0
        if nx == n:
            return field
        out = np.empty((nx + 1, n, n), dtype=field.dtype)
        out[:nx] = field
        length = (1, n, n) if nx else (0, 0, 0)
        got = self.fft.read_box([field], (self.x1 % n, 0, 0), length)
        if nx:
            out[nx] = got[0, 0]
        return out


def second_order_source(delta_k, grid: SpectralGrid) -> np.ndarray:
    """S_k of S = sum_{i<j} phi_ii phi_jj - phi_ij^2, phi_ij = FFT^-1[k_i k_j / k^2 delta_k]
    (so that the 2LPT potential solves lap phi^(2) = S)."""
    a = grid.hessian(delta_k, 0, 0).copy()
    b = grid.hessian(delta_k, 1, 1).copy()
    c = grid.hessian(delta_k, 2, 2).copy()
    _source_init(a, b, c)
    del b, c
    for i, j in ((0, 1), (0, 2), (1, 2)):
        _source_sub_square(a, grid.hessian(delta_k, i, j))
    return grid.forward(a)


# ---------------------------------------------------------------------------
# particles
# ---------------------------------------------------------------------------
@nb.njit(cache=True, parallel=True)
def _grid_positions(pos, n, spacing, offset, x0):
    """Grid points of the x-planes [x0, x0 + len(pos) / n^2) of an n^3 grid."""
    for a in nb.prange(pos.shape[0] // (n * n)):
        ix = x0 + a
        for iy in range(n):
            for iz in range(n):
                p = (a * n + iy) * n + iz
                pos[p, 0] = (ix + offset) * spacing
                pos[p, 1] = (iy + offset) * spacing
                pos[p, 2] = (iz + offset) * spacing


@nb.njit(cache=True, parallel=True)
def _add_grid_field(pos, vel, axis, field, cpos, cvel):
    n0, n1, n2 = field.shape
    for ix in nb.prange(n0):
        for iy in range(n1):
            for iz in range(n2):
                p = (ix * n1 + iy) * n2 + iz
                v = np.float64(field[ix, iy, iz])
                pos[p, axis] += cpos * v
                vel[p, axis] += cvel * v


@nb.njit(cache=True)
def _cic_value(field, u, v, w, x0):
    """Trilinear (CIC) value of the periodic field at grid coordinates (u, v, w); ``field``
    holds the x-planes x0, x0 + 1, ... (a called function, not inlined into the parallel
    loop: numba's parallel array analysis rejects the inlined window of a constant order)."""
    n = field.shape[1]
    ix, wx = window(u, 2)
    iy, wy = window(v, 2)
    iz, wz = window(w, 2)
    xi = wrap3(ix, n)
    yi = wrap3(iy, n)
    zi = wrap3(iz, n)
    i0 = xi[0] - x0
    i1 = xi[1] - x0  # the plane after a slab follows its planes
    if i1 < 0:
        i1 += n
    val = 0.0
    for a in range(2):
        i = i0 if a == 0 else i1
        for b in range(2):
            for c in range(2):
                val += field[i, yi[b], zi[c]] * wx[a] * wy[b] * wz[c]
    return val


@nb.njit(cache=True, parallel=True)
def _add_interpolated_field(pos, vel, axis, q, field, cpos, cvel, box, x0):
    """Trilinear (CIC) interpolation of the periodic grid field (nodes at i box/n) at q.

    ``field`` holds the x-planes x0, x0 + 1, ... of the n^3 grid (n = field.shape[1]):
    all of them, or a rank's slab followed by the next plane (the points' planes
    floor(x n / box) must lie in the slab)."""
    scale = field.shape[1] / box
    for p in nb.prange(q.shape[0]):
        val = _cic_value(field, q[p, 0] * scale, q[p, 1] * scale, q[p, 2] * scale, x0)
        pos[p, axis] += cpos * val
        vel[p, axis] += cvel * val


@nb.njit(cache=True, parallel=True)
def _wrap(pos, box):
    for p in nb.prange(pos.shape[0]):
        for d in range(3):
            x = pos[p, d]
            if x < 0.0 or x >= box:
                x -= box * math.floor(x / box)
                if x >= box:
                    x = 0.0
                pos[p, d] = x


def particle_masses(Omega0: float, OmegaBaryon: float, box: float, n_gas: int, n_dm: int,
                    units) -> tuple[float, float]:
    """(m_gas, m_dm): Omega0 rho_crit box^3 shared as OmegaBaryon : Omega0 - OmegaBaryon
    (all to dark matter when n_gas = 0), rho_crit = 3 H0^2 / (8 pi G) in internal units."""
    rho_crit = 3.0 * units.hubble**2 / (8.0 * math.pi * units.G)
    total = Omega0 * rho_crit * box**3
    if n_gas > 0:
        fb = OmegaBaryon / Omega0
        return total * fb / n_gas, total * (1.0 - fb) / n_dm
    return 0.0, total / n_dm


def _check_inputs(a_start, box, grid, Omega0, OmegaBaryon, gas, nsample, where):
    def fail(msg):
        raise ParameterError(f"{where}: {msg}")

    if not (0.0 < a_start < 1.0):
        fail(f"TimeBegin = {a_start:g} must be the starting scale factor, 0 < a < 1, for "
             "ICGenerator cosmological")
    if not box > 0:
        fail("ICGenerator cosmological needs Periodic: true and BoxSize > 0")
    if int(grid) < 2:
        fail(f"GridSize = {grid} must be >= 2")
    if not Omega0 > 0:
        fail(f"Omega0 = {Omega0:g} must be > 0 for ICGenerator cosmological")
    if not 0.0 <= OmegaBaryon < Omega0:
        fail(f"OmegaBaryon = {OmegaBaryon:g} must lie in [0, Omega0 = {Omega0:g})")
    if gas and not OmegaBaryon > 0:
        fail("ICGas is true but OmegaBaryon = 0 (set OmegaBaryon > 0, or ICGas: false)")
    if nsample and nsample > grid:
        fail(f"NSample = {nsample} exceeds GridSize = {grid} (the FFT grid cannot hold "
             "the modes)")


def _glass_units(path, grid):
    """The glass in the unit cube: (list of point sets (gas and dark matter if the file
    has both, else one), tiles per dimension to cover the grid, whether it has both)."""
    from ..io.snapshot_read import read_initial_conditions

    ic = read_initial_conditions(path)
    gbox = float(ic.header.get("BoxSize") or 0.0)
    pos = ic.particles.pos
    if not gbox > 0:
        if pos.min() >= 0 and pos.max() <= 1.0:
            gbox = 1.0
        else:
            raise ParameterError(f"GlassFile {path}: Header BoxSize is 0 and the particles are "
                                 "not in a unit box")
    counts = ic.particles.count_by_type()
    ptype = ic.particles.ptype
    two = counts[0] > 0 and counts[1] > 0 and counts.sum() == counts[0] + counts[1]
    sets = ([pos[ptype == 0], pos[ptype == 1]] if two else [pos])
    per_dim = round(np.cbrt(len(sets[-1])))
    tiles = max(1, int(round(grid / max(per_dim, 1))))
    return [np.mod(s / gbox, 1.0) for s in sets], tiles, two


@nb.njit(cache=True)
def _glass_slab(unit, tiles, step, shift, box, n, x0, x1, count_only, q, index):
    """The points of the tiled glass (``unit`` + tile offset) * step, moved by ``shift``
    (then wrapped into the box) when shift > 0, whose grid plane floor(x n / box) mod n
    lies in [x0, x1), tile by tile (x-major) and in the unit's order within a tile; fills
    ``q`` and their index in the whole tiled glass in that order (``index``) unless
    ``count_only``. Returns their number."""
    ng = unit.shape[0]
    scale = n / box
    k = 0
    for tx in range(tiles):
        for ty in range(tiles):
            for tz in range(tiles):
                t = (tx * tiles + ty) * tiles + tz
                for j in range(ng):
                    x = (unit[j, 0] + np.float64(tx)) * step
                    if shift > 0.0:
                        x = np.fmod(x + shift, box)
                    i0 = int(math.floor(x * scale)) % n
                    if i0 < x0 or i0 >= x1:
                        continue
                    if not count_only:
                        y = (unit[j, 1] + np.float64(ty)) * step
                        z = (unit[j, 2] + np.float64(tz)) * step
                        if shift > 0.0:
                            y = np.fmod(y + shift, box)
                            z = np.fmod(z + shift, box)
                        q[k, 0] = x
                        q[k, 1] = y
                        q[k, 2] = z
                        index[k] = t * ng + j
                    k += 1
    return k


def _glass_of_slab(unit, tiles, box, n, x0, x1, shift=0.0):
    """(positions, 0-based index in the tiled glass) of the glass points in the grid's
    x-planes [x0, x1) (:func:`_glass_slab`)."""
    step = box / tiles
    dummy_q = np.empty((0, 3))
    dummy_i = np.empty(0, np.int64)
    cnt = _glass_slab(unit, tiles, step, shift, box, n, x0, x1, True, dummy_q, dummy_i)
    q = np.empty((cnt, 3))
    index = np.empty(cnt, np.int64)
    _glass_slab(unit, tiles, step, shift, box, n, x0, x1, False, q, index)
    return q, index


def make_ics(power, *, grid: int, box: float, seed: int, a_start: float, units, lpt: int = 2,
             gas: bool = True, sphere_mode: int = 1, nsample: int | None = None,
             gas_temperature: float = 0.0, gamma: float = 5.0 / 3.0, glass: str | None = None,
             chunk: int | None = None, threads: int | None = None, where: str = "make_ics",
             comm=None):
    """Cosmological initial conditions from plain arguments.

    ``power`` is a :class:`~gadgetpy.ics.power_spectrum.LinearPower` (its P(k) at z = 0
    is scaled by D(a_start)^2); ``units`` a :class:`~gadgetpy.units.Units`. Returns
    (Particles, specific internal energy of the gas, header) as every generator does:
    this rank's particles (those of the particle grid's x-planes [x0, x1) of the FFT
    slab, or the glass points whose grid plane is in it) from its k-slab of modes and
    the distributed FFT; collective when ``comm`` has several ranks. The same operations
    on the same numbers on any number of ranks (module docstring), so the particles are
    those of one rank, distributed; one rank holds the whole grid.
    """
    _check_inputs(a_start, box, grid, power.Omega0, power.OmegaBaryon, gas, nsample, where)
    if lpt not in (1, 2):
        raise ParameterError(f"{where}: ICLPT = {lpt} must be 1 (Zel'dovich) or 2 (2LPT)")
    n = int(grid)
    box = float(box)
    a = float(a_start)
    D1 = float(power.growth(a))
    f1 = float(power.growth_rate(a))
    om = float(power.omega_m(a))
    c2 = 3.0 / 7.0 * D1 * D1 * om ** (-1.0 / 143.0)  # -D2
    f2 = 2.0 * om ** (6.0 / 11.0)
    vfac = math.sqrt(a) * float(power.hubble(a))  # sqrt(a) dx/dt = sqrt(a) H dx/dln a

    sgrid = SpectralGrid(n, box, comm, threads)
    x0, x1 = sgrid.x0, sgrid.x1
    delta_k = linear_modes(power, n, box, seed, nsample=nsample, sphere_mode=sphere_mode,
                           growth=1.0, chunk=chunk, rows=(sgrid.y0, sgrid.y1))
    source_k = second_order_source(delta_k, sgrid) if lpt == 2 else None

    # this rank's Lagrangian positions and their 0-based index in the one-rank order
    if glass:
        sets, tiles, two = _glass_units(glass, n)
        per_tile = [len(u_) for u_ in sets]
        n_dm = tiles**3 * per_tile[-1]
        q_dm, i_dm = _glass_of_slab(sets[-1], tiles, box, n, x0, x1)
        comps = []
        n_gas = 0
        if gas:
            if two:
                q_gas, i_gas = _glass_of_slab(sets[0], tiles, box, n, x0, x1)
                n_gas = tiles**3 * per_tile[0]
            else:
                spacing = box / np.cbrt(n_dm)
                q_gas, i_gas = _glass_of_slab(sets[-1], tiles, box, n, x0, x1,
                                              shift=0.5 * spacing)
                n_gas = n_dm
            comps.append(("gas", q_gas, None, i_gas))
        comps.append(("dm", q_dm, None, i_dm))
    else:
        first = x0 * n * n
        idx = np.arange(first, x1 * n * n, dtype=np.int64)
        comps = ([("gas", None, 0.5, idx)] if gas else []) + [("dm", None, 0.0, idx)]
        n_gas = n**3 if gas else 0
        n_dm = n**3
    sizes = [len(c[3]) for c in comps]
    ngas_loc = sizes[0] if gas else 0
    ndm_loc = sizes[-1]
    ntot = ngas_loc + ndm_loc
    m_gas, m_dm = particle_masses(power.Omega0, power.OmegaBaryon, box, n_gas, n_dm, units)
    ptype = np.concatenate([np.zeros(ngas_loc, np.int8), np.ones(ndm_loc, np.int8)])
    mass = np.concatenate([np.full(ngas_loc, m_gas), np.full(ndm_loc, m_dm)])
    # GADGET-4: dark matter 1..N, gas N+1..2N (index in the one-rank order)
    ids = np.concatenate([(comps[0][3] + (n_dm + 1)).astype(np.uint64) if gas else
                          np.zeros(0, np.uint64),
                          (comps[-1][3] + 1).astype(np.uint64)])
    zero = np.broadcast_to(np.float64(0.0), (ntot, 3))
    parts = Particles(ptype, zero, zero, mass, ids)  # gas first: filled in place below
    del ptype, mass, ids
    pos, vel = parts.pos, parts.vel
    views = []
    start = 0
    for (name, q, shift, _), size in zip(comps, sizes):
        pv, vv = pos[start:start + size], vel[start:start + size]
        if q is None:
            _grid_positions(pv, n, box / n, shift, x0)
        else:
            pv[...] = q
        views.append((name, q, shift, pv, vv))
        start += size

    # displacements: first order D psi1, second order c2 psi2 (psi = i k F_k / k^2)
    for field_k, cpos, cvel in ((delta_k, D1, vfac * f1 * D1),
                                (source_k, c2, vfac * f2 * c2)):
        if field_k is None:
            continue
        for axis in range(3):
            if glass:
                fld = sgrid.with_next_plane(sgrid.gradient(field_k, axis))
                for name, q, shift, pv, vv in views:
                    _add_interpolated_field(pv, vv, axis, q, fld, cpos, cvel, box, x0)
                del fld
            else:
                for name, q, shift, pv, vv in views:
                    _add_grid_field(pv, vv, axis, sgrid.gradient(field_k, axis, shift), cpos, cvel)
    del delta_k, source_k, sgrid, views
    _wrap(pos, box)
    u0 = units.internal_energy_from_temperature(gas_temperature, gamma) if gas_temperature > 0 \
        else 0.0
    u = np.full(ngas_loc, u0)
    header = {"Time": a, "Redshift": 1.0 / a - 1.0, "BoxSize": box}
    return parts, u, header


def generate(params, comm=None):
    """(Particles, specific internal energies of the gas, header) of the cosmological ICs:
    this rank's share of them when ``comm`` has several ranks (collective)."""
    where = params.where
    if params.ComovingIntegrationOn != 1:
        raise ParameterError(f"{where}: ICGenerator cosmological needs ComovingIntegrationOn: 1 "
                             f"(got {params.ComovingIntegrationOn})")
    if not params.Periodic or not params.BoxSize > 0:
        raise ParameterError(f"{where}: ICGenerator cosmological needs Periodic: true and "
                             "BoxSize > 0")
    _check_inputs(params.TimeBegin, params.BoxSize, params.GridSize, params.Omega0,
                  params.OmegaBaryon, params.ICGas, params.NSample, where)
    from ..units import Units
    from .power_spectrum import LinearPower

    try:
        power = LinearPower.from_params(params, table_time=params.TimeBegin)
    except ParameterError as e:
        raise ParameterError(f"{where}: {e}") from None
    return make_ics(power, grid=params.GridSize, box=params.BoxSize, seed=params.Seed,
                    a_start=params.TimeBegin, units=Units.from_params(params), lpt=params.ICLPT,
                    gas=params.ICGas, sphere_mode=params.SphereMode,
                    nsample=params.NSample or None, gas_temperature=params.InitGasTemp,
                    gamma=params.AdiabaticIndex, glass=params.GlassFile, where=where,
                    comm=comm)


def particle_counts(params):
    """(gas, dark matter) particle numbers of the ICs: GridSize^3 of each kind with ICGas,
    GridSize^3 dark matter without."""
    n = int(params.GridSize) ** 3
    return (n, n) if params.ICGas else (0, n)
