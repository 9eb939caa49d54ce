"""Numba element kernels of the brick parts (private; the driver is :mod:`fenics_sph.fem.solid`).

Kernels take arrays and scalars only: the jitted pointwise material functions come as their
addresses (``_numba_cache.function_address``, made functions again inside by
``strength.update_from_address`` and ``eos.pressure_from_address``), so one compiled kernel,
cached on disk, serves every material. The
updated-Lagrangian elements run one fused pass per element (:func:`hex1_step`,
:func:`hex8_step` for 2 x 2 x 2 hexahedra, :func:`full_step` for tetrahedra): nodes gathered
once, kinematics, material update and forces, the nodal forces added into per-thread buffers
(:func:`reduce_buffers` sums them). The hexahedron kernels work on blocks of ``_W`` cells as
SIMD lanes (the element arithmetic as loops over a block's cells); the material update runs
point by point in :func:`hex1_step` and over a block's 64 points in one call of the model's
lane update in :func:`hex8_step` (``strength.LANE_SIGNATURE``). The total-Lagrangian kernel
writes element force blocks ``fe: (n_cells, n_nodes, 3)`` that :func:`gather_forces` sums per
node. Scratch arrays are allocated once per
``prange`` iteration (thread), never per element, or passed in (:func:`hex8_step`).

Sign convention: ``fe`` is the force the element applies *to* its nodes, ``-int B^T sigma dV``
minus the hourglass resistance, so that ``a = f / m``.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from fenics_sph._numba_cache import FASTMATH, KERNEL_OPTIONS, jit_variants, pin_dispatcher_uuid
from fenics_sph.materials.eos import pressure_from_address
from fenics_sph.materials.strength import (
    LANE_ROWS,
    LANES,
    LD,
    LDWP,
    LE,
    LRHO,
    LS,
    LW,
    lanes_from_address,
    update_from_address,
)

# Flanagan-Belytschko node permutations (0-based) for the closed-form B-matrix, nodes in FB order
# (bottom face 1-2-3-4 counter-clockwise seen from the top face 5-6-7-8).
FB_PERM = np.array(
    [
        [0, 1, 2, 3, 4, 5, 6, 7],
        [1, 2, 3, 0, 5, 6, 7, 4],
        [2, 3, 0, 1, 6, 7, 4, 5],
        [3, 0, 1, 2, 7, 4, 5, 6],
        [4, 7, 6, 5, 0, 3, 2, 1],
        [5, 4, 7, 6, 1, 0, 3, 2],
        [6, 5, 4, 7, 2, 1, 0, 3],
        [7, 6, 5, 4, 3, 2, 1, 0],
    ],
    dtype=np.int64,
)

_FB_PERM_T = tuple(tuple(int(i) for i in row) for row in FB_PERM)

# Hourglass base vectors Gamma (4, 8) in FB node order: eta*zeta, xi*zeta, xi*eta, xi*eta*zeta.
GAMMA = np.array(
    [
        [1.0, 1.0, -1.0, -1.0, -1.0, -1.0, 1.0, 1.0],
        [1.0, -1.0, -1.0, 1.0, -1.0, 1.0, 1.0, -1.0],
        [1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0],
        [-1.0, 1.0, -1.0, 1.0, 1.0, -1.0, 1.0, -1.0],
    ]
)
#: The same table as a compile-time constant of the kernels (Numba freezes global arrays), so
#: the +-1 products fold into additions.
_GAMMA_C = GAMMA.copy()

# Faces of a hexahedron in FB node order (for the characteristic length).
HEX_FACES = np.array(
    [[0, 1, 2, 3], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]],
    dtype=np.int64,
)
TET_FACES = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]], dtype=np.int64)

#: The package-wide fast-math flags (no ``nnan``/``ninf``: the kernels must see NaN volumes).
_FASTMATH = FASTMATH

#: Hourglass control kinds as integers for the kernels.
HG_NONE = 0
HG_VISCOUS = 1
HG_STIFFNESS = 2


@numba.njit(**KERNEL_OPTIONS)
def no_eos(rho: float, e: float, props: np.ndarray) -> tuple[float, float]:
    """The EOS argument of a hypoelastic bulk response (the kernels never call it)."""
    return 0.0, 0.0


pin_dispatcher_uuid(no_eos)  # a fixed identity, so the fused kernels taking it are cached


# Eager signatures of the fused kernels, with the strength update and the EOS as first-class
# functions: typed by dispatcher, every material (and every read-only view) compiled the whole
# kernel again, about a CPU-minute each, and a clean CI run compiled hex1_step three times.
# They come in as (2,) int64 addresses (``_numba_cache.function_address``), made functions
# again inside: a FunctionType argument cost 78 us of unboxing a call, a tenth of a step.
_T = numba.types
_F8 = _T.float64
_I8 = _T.int64
_C1 = _T.Array(_F8, 1, "C")
_C2 = _T.Array(_F8, 2, "C")
_C3 = _T.Array(_F8, 3, "C")
_N1 = _T.Array(_I8, 1, "C")
_CELLS = _T.Array(_T.int32, 2, "C")
_MATERIAL = (_N1, _C1, _T.boolean, _N1, _C1, _F8, _F8, _F8)
HEX1_SIGNATURE = _T.UniTuple(_F8, 4)(
    *_MATERIAL, _F8, _C2, _C2, _F8, _CELLS, _C1, _F8, _C3, _C1, _C1, _C2, _C3, _C1, _C1, _I8,
    _F8, _F8, _F8, _C3, _N1, _C1, _N1,
)  # fmt: skip
FULL_SIGNATURE = _T.UniTuple(_F8, 3)(
    *_MATERIAL, _C2, _C2, _F8, _CELLS, _C3, _C1, _C2, _F8, _T.boolean, _C3, _C1, _C1, _C2, _C1,
    _C1, _F8, _F8, _C3, _N1, _T.Array(_I8, 2, "C"), _C1, _N1,
)  # fmt: skip
#: Rows (cells or nodes) from which the element kernels run their parallel variant, on any
#: number of threads: a parfor body compiles to its own function with ``noalias`` arrays, and
#: the one-point step ran 20-25 % slower as the same loop serial (2.7 against 2.2 ms at 20^3,
#: 1 thread). The same bound as ``fem._nodal.SERIAL_CELLS`` (one thread below it).
FE_PARALLEL_MIN = 4096
_STEP_OPTIONS = {"cache": True, "error_model": "numpy", "fastmath": _FASTMATH}


def chunks() -> int:
    """Number of work chunks of the ``prange`` loops (8 per thread, for load balance)."""
    return 8 * numba.get_num_threads()


@numba.njit(cache=True, inline="always", error_model="numpy", fastmath=_FASTMATH)
def _fb_component(y, z, p):  # p: a row of the permutation table (tuple or array)
    return (
        y[p[1]] * ((z[p[5]] - z[p[2]]) - (z[p[3]] - z[p[4]]))
        + y[p[2]] * (z[p[1]] - z[p[3]])
        + y[p[3]] * ((z[p[2]] - z[p[7]]) - (z[p[4]] - z[p[1]]))
        + y[p[4]] * ((z[p[7]] - z[p[5]]) - (z[p[1]] - z[p[3]]))
        + y[p[5]] * (z[p[4]] - z[p[1]])
        + y[p[7]] * (z[p[3]] - z[p[4]])
    ) / 12.0


@numba.njit(cache=True, inline="always", error_model="numpy", fastmath=_FASTMATH)
def _fb_b(xe, bm, x, y, z, perm) -> float:
    for a in range(8):
        x[a] = xe[a, 0]
        y[a] = xe[a, 1]
        z[a] = xe[a, 2]
    # the permutations as compile-time constants: straight-line code after unrolling
    for p in numba.literal_unroll(_FB_PERM_T):
        a = p[0]
        bm[a, 0] = _fb_component(y, z, p)
        bm[a, 1] = _fb_component(z, x, p)
        bm[a, 2] = _fb_component(x, y, p)
    vol = 0.0
    for a in range(8):
        vol += bm[a, 0] * x[a]
    return vol


@numba.njit(cache=True, inline="always", error_model="numpy", fastmath=_FASTMATH)
def _fb_b_soa(x, y, z, bm) -> float:
    """:func:`_fb_b` on coordinates already split into x, y, z (8,) arrays; returns V."""
    for p in numba.literal_unroll(_FB_PERM_T):
        a = p[0]
        bm[a, 0] = _fb_component(y, z, p)
        bm[a, 1] = _fb_component(z, x, p)
        bm[a, 2] = _fb_component(x, y, p)
    vol = 0.0
    for a in range(8):
        vol += bm[a, 0] * x[a]
    return vol


@numba.njit(cache=True, inline="always", error_model="numpy", fastmath=_FASTMATH)
def _fb_volume(xe, x, y, z) -> float:
    """Volume of a hexahedron, ``sum_a B_a0 x_a0`` (only the x-components of B)."""
    for a in range(8):
        x[a] = xe[a, 0]
        y[a] = xe[a, 1]
        z[a] = xe[a, 2]
    vol = 0.0
    for p in numba.literal_unroll(_FB_PERM_T):
        vol += x[p[0]] * _fb_component(y, z, p)
    return vol


def fb_bmatrices(xe: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flanagan-Belytschko uniform-strain B-matrices of trilinear hexahedra, in NumPy.

    ``bm[c, a, i] = dV / dx_ai = int dN_a / dx_i dV`` (exact for the trilinear map; Flanagan
    and Belytschko 1981, eq. 79), so ``V = sum_a bm[c, a, 0] * x_a0``: the closed form the
    step kernels spell out. Set-up and time-step code calls this once (NumPy, not a kernel: a
    jitted copy cost a few seconds of every first run and runs once).

    Args:
        xe: (nc, 8, 3) float64 node coordinates in FB order.

    Returns:
        (nc, 8, 3) B-matrices and (nc,) volumes.
    """
    xe = np.asarray(xe, dtype=np.float64)
    x, y, z = xe[..., 0], xe[..., 1], xe[..., 2]
    bm = np.empty(xe.shape)

    def component(y: np.ndarray, z: np.ndarray, p: np.ndarray) -> np.ndarray:
        return (
            y[:, p[1]] * ((z[:, p[5]] - z[:, p[2]]) - (z[:, p[3]] - z[:, p[4]]))
            + y[:, p[2]] * (z[:, p[1]] - z[:, p[3]])
            + y[:, p[3]] * ((z[:, p[2]] - z[:, p[7]]) - (z[:, p[4]] - z[:, p[1]]))
            + y[:, p[4]] * ((z[:, p[7]] - z[:, p[5]]) - (z[:, p[1]] - z[:, p[3]]))
            + y[:, p[5]] * (z[:, p[4]] - z[:, p[1]])
            + y[:, p[7]] * (z[:, p[3]] - z[:, p[4]])
        ) / 12.0

    for p in FB_PERM:
        bm[:, p[0], 0] = component(y, z, p)
        bm[:, p[0], 1] = component(z, x, p)
        bm[:, p[0], 2] = component(x, y, p)
    return bm, np.einsum("ca,ca->c", bm[..., 0], x)


def fb_bmatrix(xe: np.ndarray, bm: np.ndarray) -> float:
    """:func:`fb_bmatrices` of one hexahedron.

    Args:
        xe: (8, 3) float64 node coordinates in FB order.
        bm: (8, 3) float64 output.

    Returns:
        The element volume.
    """
    b, vol = fb_bmatrices(np.asarray(xe, dtype=np.float64)[None])
    bm[:] = b[0]
    return float(vol[0])


def hex_volumes(x: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Volumes (nc,) of FB-ordered hexahedra ``cells`` (nc, 8) on positions ``x`` (n, 3)."""
    return fb_bmatrices(x[cells])[1]


def _quad_areas(xa: np.ndarray, xb: np.ndarray, xc: np.ndarray, xd: np.ndarray) -> np.ndarray:
    """Areas ``|(xc - xa) x (xd - xb)| / 2`` of quadrilaterals (a triangle repeats a vertex)."""
    return 0.5 * np.linalg.norm(np.cross(xc - xa, xd - xb), axis=-1)


def characteristic_lengths(x: np.ndarray, cells: np.ndarray, is_hex: bool) -> np.ndarray:
    """LS-DYNA characteristic element lengths on the current configuration, in NumPy.

    Hexahedron: ``L = V / A_max`` (largest face area); tetrahedron: the smallest altitude
    ``3 V / A_max``. Non-positive volumes give ``L = 0`` (the caller reports them). It runs
    before the first force pass only (the force kernels return the lengths after that).

    Args:
        x: (n, 3) positions. cells: (nc, 8) FB-ordered hexes or (nc, 4) tets.
        is_hex: element family flag.

    Returns:
        (nc,) lengths.
    """
    xe = x[cells]
    if is_hex:
        vol = fb_bmatrices(xe)[1]
        f = HEX_FACES
        areas = _quad_areas(xe[:, f[:, 0]], xe[:, f[:, 1]], xe[:, f[:, 2]], xe[:, f[:, 3]])
    else:
        e = xe[:, 1:] - xe[:, :1]
        vol = np.einsum("ci,ci->c", e[:, 0], np.cross(e[:, 1], e[:, 2])) / 2.0  # 3 V
        f = TET_FACES
        areas = _quad_areas(xe[:, f[:, 0]], xe[:, f[:, 1]], xe[:, f[:, 2]], xe[:, f[:, 2]])
    amax = areas.max(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(vol > 0.0, vol / amax, 0.0)


@numba.njit(cache=True, inline="always", error_model="numpy", fastmath=_FASTMATH)
def _det3(j: np.ndarray) -> float:
    return (
        j[0, 0] * (j[1, 1] * j[2, 2] - j[1, 2] * j[2, 1])
        - j[0, 1] * (j[1, 0] * j[2, 2] - j[1, 2] * j[2, 0])
        + j[0, 2] * (j[1, 0] * j[2, 1] - j[1, 1] * j[2, 0])
    )


@numba.njit(cache=True, inline="always", error_model="numpy", fastmath=_FASTMATH)
def _inv3(j: np.ndarray, out: np.ndarray) -> float:
    det = _det3(j)
    r = 1.0 / det
    out[0, 0] = (j[1, 1] * j[2, 2] - j[1, 2] * j[2, 1]) * r
    out[0, 1] = (j[0, 2] * j[2, 1] - j[0, 1] * j[2, 2]) * r
    out[0, 2] = (j[0, 1] * j[1, 2] - j[0, 2] * j[1, 1]) * r
    out[1, 0] = (j[1, 2] * j[2, 0] - j[1, 0] * j[2, 2]) * r
    out[1, 1] = (j[0, 0] * j[2, 2] - j[0, 2] * j[2, 0]) * r
    out[1, 2] = (j[0, 2] * j[1, 0] - j[0, 0] * j[1, 2]) * r
    out[2, 0] = (j[1, 0] * j[2, 1] - j[1, 1] * j[2, 0]) * r
    out[2, 1] = (j[0, 1] * j[2, 0] - j[0, 0] * j[2, 1]) * r
    out[2, 2] = (j[0, 0] * j[1, 1] - j[0, 1] * j[1, 0]) * r
    return det


@numba.njit(cache=True, inline="always", error_model="numpy", fastmath=_FASTMATH)
def _gradients(
    xe: np.ndarray, dndxi: np.ndarray, jac: np.ndarray, jinv: np.ndarray, g: np.ndarray
) -> float:
    """Physical shape-function gradients g (nn, 3) at one point; returns det J."""
    nn = xe.shape[0]
    jac[:, :] = 0.0
    for a in range(nn):
        d0 = dndxi[a, 0]
        d1 = dndxi[a, 1]
        d2 = dndxi[a, 2]
        for i in range(3):
            xi = xe[a, i]
            jac[i, 0] += xi * d0
            jac[i, 1] += xi * d1
            jac[i, 2] += xi * d2
    det = _det3(jac)
    if not det > 0.0:
        return det
    _inv3(jac, jinv)
    for a in range(nn):
        for j in range(3):
            g[a, j] = dndxi[a, 0] * jinv[0, j] + dndxi[a, 1] * jinv[1, j] + dndxi[a, 2] * jinv[2, j]
    return det


@numba.njit(cache=True, inline="always", error_model="numpy", fastmath=_FASTMATH)
def _bulk_viscosity(trd: float, rho: float, length: float, c: float, q1: float, q2: float):
    """LS-DYNA bulk viscosity q = rho l (Q1 l trd^2 - Q2 c trd) in compression, else 0."""
    if trd >= 0.0:
        return 0.0
    return rho * length * (q1 * length * trd * trd - q2 * c * trd)


@numba.njit(cache=True, inline="always", error_model="numpy", fastmath=_FASTMATH)
def _sym_skew(l00, l01, l02, l10, l11, l12, l20, l21, l22, d, w):
    """d, w (3, 3) = sym, skew of the velocity gradient l."""
    d[0, 0] = l00
    d[1, 1] = l11
    d[2, 2] = l22
    d[0, 1] = d[1, 0] = 0.5 * (l01 + l10)
    d[0, 2] = d[2, 0] = 0.5 * (l02 + l20)
    d[1, 2] = d[2, 1] = 0.5 * (l12 + l21)
    w[0, 0] = w[1, 1] = w[2, 2] = 0.0
    w[0, 1] = 0.5 * (l01 - l10)
    w[1, 0] = -w[0, 1]
    w[0, 2] = 0.5 * (l02 - l20)
    w[2, 0] = -w[0, 2]
    w[1, 2] = 0.5 * (l12 - l21)
    w[2, 1] = -w[1, 2]


def n_buffers() -> int:
    """Force buffers of the fused kernels: one per Numba thread (see :func:`hex1_step`)."""
    return numba.get_num_threads()


@jit_variants(min_size=FE_PARALLEL_MIN, cache=True, error_model="numpy", fastmath=_FASTMATH)
def reduce_buffers(fbuf, f):
    """``f = sum_t fbuf[t]`` over the per-thread force buffers (n, 3) (gather form)."""
    nt = fbuf.shape[0]
    n = f.shape[0]
    for i in numba.prange(n):
        f0 = 0.0
        f1 = 0.0
        f2 = 0.0
        for t in range(nt):
            f0 += fbuf[t, i, 0]
            f1 += fbuf[t, i, 1]
            f2 += fbuf[t, i, 2]
        f[i, 0] = f0
        f[i, 1] = f1
        f[i, 2] = f2


#: Cells per lane block of :func:`hex1_step`. The element arithmetic runs as loops over the
#: ``_W`` cells of a block on one flat scratch array (rows of ``_W`` lanes, constant row
#: offsets), which LLVM compiles to SIMD instructions across cells; with separate small arrays
#: it cannot prove them disjoint and stays scalar (measured: B-matrices 3.5 x faster).
_W = 8
# scratch rows of hex1_step (each _W lanes); row 3 a + i is node a, component i
_RX, _RY, _RZ = 0, 8, 16  # x^n: the x, y, z of the 8 nodes
_RMX, _RMY, _RMZ = 24, 32, 40  # the mid-step configuration x - dt v / 2
_RVX, _RVY, _RVZ = 48, 56, 64  # v^(n-1/2)
_RBM = 72  # B of the mid-step configuration (24)
_RBC = 96  # B of x^n (24)
_RVOLM, _RVOL, _RRV, _RBAD = 120, 121, 122, 123  # volumes, 1 / V, bad-volume flag
_RL = 124  # sum_a v_a (x) B_a of the mid-step configuration (9, row-major)
_RBB = 133  # sum_a B_a . B_a
_RAMAX = 134  # largest face area (characteristic length V / A_max)
_RSIG = 135  # sigma = s - (p + q) I (9)
_RHGC = 144  # hourglass coefficient: viscous Q = c q', stiffness Q += c q'
_RQ = 145  # hourglass forces Q (12, row 4 i + alpha)
_RQD = 157  # hourglass rates q' (12, row 4 i + alpha)
_RH = 169  # Gamma_alpha . x_j (12, row 3 alpha + j)
_RGAM = 181  # gamma (32, row 8 alpha + a)
_RFE = 213  # element nodal forces (24)
_REHG = 237  # hourglass work
_RV0 = 238  # reference volume
_RRHO = 239  # density rho0 V0 / V
_RLEN = 240  # characteristic length V / A_max (0 for a bad cell)
_RTRD, _RCS, _RDTE = 241, 242, 243  # tr d, sound speed, element time step
_NROWS = 244

# The lane helpers compile once each for these fixed signatures (at import; from the cache
# when warm) and LLVM inlines them at every call (``forceinline``: alwaysinline), where the
# constant rows and permutations fold as before. Inlined by Numba (``inline="always"``) or
# typed from their literal arguments, every call site was typed and lowered again: about 130
# copies and a minute of compiling for hex1_step alone (the LLVM share of it was 5 s).
_PERM = _T.UniTuple(_I8, 8)  # a row of FB_PERM
_GAMMA = _T.UniTuple(_F8, 8)  # an hourglass base vector Gamma_alpha
_LANE_OPTIONS = {
    "cache": True,
    "error_model": "numpy",
    "fastmath": _FASTMATH,
    "forceinline": True,
    "no_cpython_wrapper": True,
    "no_cfunc_wrapper": True,
}


@numba.njit(_T.void(_C1, _I8, _I8, _I8, _I8, _I8, _PERM), **_LANE_OPTIONS)
def _lane_node(sc, k, rx, ry, rz, rb, p):
    """Row ``a = p[0]`` of the B-matrix of lane ``k``: :func:`_fb_component` three times.

    Written out on the 18 coordinates it reads, not as three inlined calls of a component
    helper: Numba processed every inlined call again (48 of them in the two B-matrices), a
    large part of the kernel's compile time, for the same machine code.
    """
    a = p[0]
    x1 = sc[(rx + p[1]) * _W + k]
    x2 = sc[(rx + p[2]) * _W + k]
    x3 = sc[(rx + p[3]) * _W + k]
    x4 = sc[(rx + p[4]) * _W + k]
    x5 = sc[(rx + p[5]) * _W + k]
    x7 = sc[(rx + p[7]) * _W + k]
    y1 = sc[(ry + p[1]) * _W + k]
    y2 = sc[(ry + p[2]) * _W + k]
    y3 = sc[(ry + p[3]) * _W + k]
    y4 = sc[(ry + p[4]) * _W + k]
    y5 = sc[(ry + p[5]) * _W + k]
    y7 = sc[(ry + p[7]) * _W + k]
    z1 = sc[(rz + p[1]) * _W + k]
    z2 = sc[(rz + p[2]) * _W + k]
    z3 = sc[(rz + p[3]) * _W + k]
    z4 = sc[(rz + p[4]) * _W + k]
    z5 = sc[(rz + p[5]) * _W + k]
    z7 = sc[(rz + p[7]) * _W + k]
    sc[(rb + 3 * a) * _W + k] = (
        y1 * ((z5 - z2) - (z3 - z4)) + y2 * (z1 - z3) + y3 * ((z2 - z7) - (z4 - z1))
        + y4 * ((z7 - z5) - (z1 - z3)) + y5 * (z4 - z1) + y7 * (z3 - z4)
    ) / 12.0  # fmt: skip
    sc[(rb + 3 * a + 1) * _W + k] = (
        z1 * ((x5 - x2) - (x3 - x4)) + z2 * (x1 - x3) + z3 * ((x2 - x7) - (x4 - x1))
        + z4 * ((x7 - x5) - (x1 - x3)) + z5 * (x4 - x1) + z7 * (x3 - x4)
    ) / 12.0  # fmt: skip
    sc[(rb + 3 * a + 2) * _W + k] = (
        x1 * ((y5 - y2) - (y3 - y4)) + x2 * (y1 - y3) + x3 * ((y2 - y7) - (y4 - y1))
        + x4 * ((y7 - y5) - (y1 - y3)) + x5 * (y4 - y1) + x7 * (y3 - y4)
    ) / 12.0  # fmt: skip


@numba.njit(_T.void(_C1, _I8, _I8, _I8, _I8), **_LANE_OPTIONS)
def _lane_bmatrices(sc, rx, ry, rz, rb):
    """FB B-matrices of a block's cells into rows ``rb + 3 a + i`` (FB_PERM, spelled out)."""
    for k in range(_W):
        _lane_node(sc, k, rx, ry, rz, rb, (0, 1, 2, 3, 4, 5, 6, 7))
        _lane_node(sc, k, rx, ry, rz, rb, (1, 2, 3, 0, 5, 6, 7, 4))
        _lane_node(sc, k, rx, ry, rz, rb, (2, 3, 0, 1, 6, 7, 4, 5))
        _lane_node(sc, k, rx, ry, rz, rb, (3, 0, 1, 2, 7, 4, 5, 6))
        _lane_node(sc, k, rx, ry, rz, rb, (4, 7, 6, 5, 0, 3, 2, 1))
        _lane_node(sc, k, rx, ry, rz, rb, (5, 4, 7, 6, 1, 0, 3, 2))
        _lane_node(sc, k, rx, ry, rz, rb, (6, 5, 4, 7, 2, 1, 0, 3))
        _lane_node(sc, k, rx, ry, rz, rb, (7, 6, 5, 4, 3, 2, 1, 0))


@numba.njit(_T.void(_C1, _I8, _I8), **_LANE_OPTIONS)
def _lane_accumulate(sc, k, a):
    """Add node ``a`` of lane ``k`` to V_m, V, sum B.B and sum v (x) B_m (rows _RVOLM...)."""
    g0 = sc[(_RBM + 3 * a) * _W + k]
    g1 = sc[(_RBM + 3 * a + 1) * _W + k]
    g2 = sc[(_RBM + 3 * a + 2) * _W + k]
    b0 = sc[(_RBC + 3 * a) * _W + k]
    b1 = sc[(_RBC + 3 * a + 1) * _W + k]
    b2 = sc[(_RBC + 3 * a + 2) * _W + k]
    v0 = sc[(_RVX + a) * _W + k]
    v1 = sc[(_RVY + a) * _W + k]
    v2 = sc[(_RVZ + a) * _W + k]
    sc[_RVOLM * _W + k] += g0 * sc[(_RMX + a) * _W + k]
    sc[_RVOL * _W + k] += b0 * sc[(_RX + a) * _W + k]
    sc[_RBB * _W + k] += b0 * b0 + b1 * b1 + b2 * b2
    sc[_RL * _W + k] += v0 * g0
    sc[(_RL + 1) * _W + k] += v0 * g1
    sc[(_RL + 2) * _W + k] += v0 * g2
    sc[(_RL + 3) * _W + k] += v1 * g0
    sc[(_RL + 4) * _W + k] += v1 * g1
    sc[(_RL + 5) * _W + k] += v1 * g2
    sc[(_RL + 6) * _W + k] += v2 * g0
    sc[(_RL + 7) * _W + k] += v2 * g1
    sc[(_RL + 8) * _W + k] += v2 * g2


@numba.njit(_T.void(_C1, _I8, _GAMMA), **_LANE_OPTIONS)
def _lane_hourglass_mode(sc, al, g):
    """Hourglass vector gamma_alpha and rates q'_i alpha of a block, ``g`` = Gamma_alpha.

    ``h = sum_a Gamma_alpha a x_a``, ``gamma_alpha a = (Gamma_alpha a - (h . B_a) / V) / 8``
    and ``q'_i alpha = sum_a gamma_alpha a v_ai``, spelled out over the 8 nodes (``g`` a
    literal tuple: the +-1 fold away; straight-line code, which LLVM vectorises over the
    lanes). As 14 inlined helper calls a mode, Numba processed each call again, a third of
    the kernel's compile time.
    """
    for k in range(_W):
        h0 = (
            g[0] * sc[(_RX + 0) * _W + k] + g[1] * sc[(_RX + 1) * _W + k]
            + g[2] * sc[(_RX + 2) * _W + k] + g[3] * sc[(_RX + 3) * _W + k]
            + g[4] * sc[(_RX + 4) * _W + k] + g[5] * sc[(_RX + 5) * _W + k]
            + g[6] * sc[(_RX + 6) * _W + k] + g[7] * sc[(_RX + 7) * _W + k]
        )  # fmt: skip
        h1 = (
            g[0] * sc[(_RY + 0) * _W + k] + g[1] * sc[(_RY + 1) * _W + k]
            + g[2] * sc[(_RY + 2) * _W + k] + g[3] * sc[(_RY + 3) * _W + k]
            + g[4] * sc[(_RY + 4) * _W + k] + g[5] * sc[(_RY + 5) * _W + k]
            + g[6] * sc[(_RY + 6) * _W + k] + g[7] * sc[(_RY + 7) * _W + k]
        )  # fmt: skip
        h2 = (
            g[0] * sc[(_RZ + 0) * _W + k] + g[1] * sc[(_RZ + 1) * _W + k]
            + g[2] * sc[(_RZ + 2) * _W + k] + g[3] * sc[(_RZ + 3) * _W + k]
            + g[4] * sc[(_RZ + 4) * _W + k] + g[5] * sc[(_RZ + 5) * _W + k]
            + g[6] * sc[(_RZ + 6) * _W + k] + g[7] * sc[(_RZ + 7) * _W + k]
        )  # fmt: skip
        rv = sc[_RRV * _W + k]
        m0 = 0.125 * (g[0] - (h0 * sc[(_RBC + 0) * _W + k] + h1 * sc[(_RBC + 1) * _W + k]
                            + h2 * sc[(_RBC + 2) * _W + k]) * rv)  # fmt: skip
        m1 = 0.125 * (g[1] - (h0 * sc[(_RBC + 3) * _W + k] + h1 * sc[(_RBC + 4) * _W + k]
                            + h2 * sc[(_RBC + 5) * _W + k]) * rv)  # fmt: skip
        m2 = 0.125 * (g[2] - (h0 * sc[(_RBC + 6) * _W + k] + h1 * sc[(_RBC + 7) * _W + k]
                            + h2 * sc[(_RBC + 8) * _W + k]) * rv)  # fmt: skip
        m3 = 0.125 * (g[3] - (h0 * sc[(_RBC + 9) * _W + k] + h1 * sc[(_RBC + 10) * _W + k]
                            + h2 * sc[(_RBC + 11) * _W + k]) * rv)  # fmt: skip
        m4 = 0.125 * (g[4] - (h0 * sc[(_RBC + 12) * _W + k] + h1 * sc[(_RBC + 13) * _W + k]
                            + h2 * sc[(_RBC + 14) * _W + k]) * rv)  # fmt: skip
        m5 = 0.125 * (g[5] - (h0 * sc[(_RBC + 15) * _W + k] + h1 * sc[(_RBC + 16) * _W + k]
                            + h2 * sc[(_RBC + 17) * _W + k]) * rv)  # fmt: skip
        m6 = 0.125 * (g[6] - (h0 * sc[(_RBC + 18) * _W + k] + h1 * sc[(_RBC + 19) * _W + k]
                            + h2 * sc[(_RBC + 20) * _W + k]) * rv)  # fmt: skip
        m7 = 0.125 * (g[7] - (h0 * sc[(_RBC + 21) * _W + k] + h1 * sc[(_RBC + 22) * _W + k]
                            + h2 * sc[(_RBC + 23) * _W + k]) * rv)  # fmt: skip
        sc[(_RGAM + 8 * al + 0) * _W + k] = m0
        sc[(_RGAM + 8 * al + 1) * _W + k] = m1
        sc[(_RGAM + 8 * al + 2) * _W + k] = m2
        sc[(_RGAM + 8 * al + 3) * _W + k] = m3
        sc[(_RGAM + 8 * al + 4) * _W + k] = m4
        sc[(_RGAM + 8 * al + 5) * _W + k] = m5
        sc[(_RGAM + 8 * al + 6) * _W + k] = m6
        sc[(_RGAM + 8 * al + 7) * _W + k] = m7
        sc[(_RQD + al) * _W + k] = (
            m0 * sc[(_RVX + 0) * _W + k] + m1 * sc[(_RVX + 1) * _W + k]
            + m2 * sc[(_RVX + 2) * _W + k] + m3 * sc[(_RVX + 3) * _W + k]
            + m4 * sc[(_RVX + 4) * _W + k] + m5 * sc[(_RVX + 5) * _W + k]
            + m6 * sc[(_RVX + 6) * _W + k] + m7 * sc[(_RVX + 7) * _W + k]
        )  # fmt: skip
        sc[(_RQD + 4 + al) * _W + k] = (
            m0 * sc[(_RVY + 0) * _W + k] + m1 * sc[(_RVY + 1) * _W + k]
            + m2 * sc[(_RVY + 2) * _W + k] + m3 * sc[(_RVY + 3) * _W + k]
            + m4 * sc[(_RVY + 4) * _W + k] + m5 * sc[(_RVY + 5) * _W + k]
            + m6 * sc[(_RVY + 6) * _W + k] + m7 * sc[(_RVY + 7) * _W + k]
        )  # fmt: skip
        sc[(_RQD + 8 + al) * _W + k] = (
            m0 * sc[(_RVZ + 0) * _W + k] + m1 * sc[(_RVZ + 1) * _W + k]
            + m2 * sc[(_RVZ + 2) * _W + k] + m3 * sc[(_RVZ + 3) * _W + k]
            + m4 * sc[(_RVZ + 4) * _W + k] + m5 * sc[(_RVZ + 5) * _W + k]
            + m6 * sc[(_RVZ + 6) * _W + k] + m7 * sc[(_RVZ + 7) * _W + k]
        )  # fmt: skip


@numba.njit(_T.void(_C1, _I8, _I8), **_LANE_OPTIONS)
def _lane_force(sc, k, a):
    """f_ai = -(sigma_ij B_aj + Q_i alpha gamma_alpha a) of lane ``k`` into rows _RFE."""
    b0 = sc[(_RBC + 3 * a) * _W + k]
    b1 = sc[(_RBC + 3 * a + 1) * _W + k]
    b2 = sc[(_RBC + 3 * a + 2) * _W + k]
    g0 = sc[(_RGAM + a) * _W + k]
    g1 = sc[(_RGAM + 8 + a) * _W + k]
    g2 = sc[(_RGAM + 16 + a) * _W + k]
    g3 = sc[(_RGAM + 24 + a) * _W + k]
    for i in range(3):
        rs = _RSIG + 3 * i
        rq = _RQ + 4 * i
        sc[(_RFE + 3 * a + i) * _W + k] = -(
            sc[rs * _W + k] * b0 + sc[(rs + 1) * _W + k] * b1 + sc[(rs + 2) * _W + k] * b2
            + sc[rq * _W + k] * g0 + sc[(rq + 1) * _W + k] * g1 + sc[(rq + 2) * _W + k] * g2
            + sc[(rq + 3) * _W + k] * g3
        )  # fmt: skip


@numba.njit(_F8(_C1, _I8, _I8, _I8, _I8, _I8), **_LANE_OPTIONS)
def _lane_area4(sc, k, a, b, c, d):
    """``(2 A)^2`` of the face a-b-c-d of lane ``k`` (:func:`_area`, nodes of the rows _RX...).

    The callers take one square root of the largest: ``0.5 sqrt`` is monotone and correctly
    rounded, so that is the largest :func:`_area` exactly, at one root a cell instead of six.
    """
    u0 = sc[(_RX + c) * _W + k] - sc[(_RX + a) * _W + k]
    u1 = sc[(_RY + c) * _W + k] - sc[(_RY + a) * _W + k]
    u2 = sc[(_RZ + c) * _W + k] - sc[(_RZ + a) * _W + k]
    w0 = sc[(_RX + d) * _W + k] - sc[(_RX + b) * _W + k]
    w1 = sc[(_RY + d) * _W + k] - sc[(_RY + b) * _W + k]
    w2 = sc[(_RZ + d) * _W + k] - sc[(_RZ + b) * _W + k]
    c0 = u1 * w2 - u2 * w1
    c1 = u2 * w0 - u0 * w2
    c2 = u0 * w1 - u1 * w0
    return c0 * c0 + c1 * c1 + c2 * c2


@numba.njit(cache=True, inline="always", error_model="numpy", fastmath=_FASTMATH)
def _element_dt(length, c, trd, q1, q2):
    """:func:`fenics_sph.fem.timestep.element_time_steps` of one element (0 if not > 0)."""
    if q1 == 0.0 and q2 == 0.0:
        dte = length / c
    else:
        qv = q2 * c + q1 * length * (-trd) if trd < 0.0 else 0.0
        dte = length / (qv + math.sqrt(qv * qv + c * c))
    return dte if dte > 0.0 else 0.0


@numba.njit(cache=True, inline="always", error_model="numpy", fastmath=_FASTMATH)
def _material_point(
    update, props, use_eos, eos, eprops, pc, bulk, shear, sk, dk, wk, dt, rk, trd, p, e, csound,
    hist_k, k,
):  # fmt: skip
    """Advance integration point ``k`` over dt: deviator, pressure, energy and sound speed.

    The strength model's ``update`` advances ``sk`` (Jaumann, in place); the pressure follows
    ``p' = -K tr d`` or, with ``use_eos``, ``p(rho, e)`` with the energy predicted from the old
    pressure, limited below by ``pc``; the specific internal energy advances with the
    trapezoidal stress power ``((s_old + s_new) / 2 : d - (p_old + p_new) / 2 tr d) / rho``.

    Returns:
        (stress work, plastic work) per unit volume over the step.
    """
    s00 = sk[0, 0]
    s11 = sk[1, 1]
    s22 = sk[2, 2]
    s01 = sk[0, 1] + sk[1, 0]
    s02 = sk[0, 2] + sk[2, 0]
    s12 = sk[1, 2] + sk[2, 1]
    p_old = p[k]
    dwp = update(sk, dk, wk, dt, rk, e[k], props, hist_k)
    sd = 0.5 * (
        (s00 + sk[0, 0]) * dk[0, 0] + (s11 + sk[1, 1]) * dk[1, 1]
        + (s22 + sk[2, 2]) * dk[2, 2] + (s01 + sk[0, 1] + sk[1, 0]) * dk[0, 1]
        + (s02 + sk[0, 2] + sk[2, 0]) * dk[0, 2]
        + (s12 + sk[1, 2] + sk[2, 1]) * dk[1, 2]
    )  # fmt: skip
    return _pressure_energy(use_eos, eos, eprops, pc, bulk, shear, dt, rk, trd, sd, p_old, p, e,
                            csound, k), dwp  # fmt: skip


@numba.njit(cache=True, inline="always", error_model="numpy", fastmath=_FASTMATH)
def _pressure_energy(use_eos, eos, eprops, pc, bulk, shear, dt, rk, trd, sd, p_old, p, e, csound,
                     k):  # fmt: skip
    """Pressure, energy and sound speed of point ``k`` once its deviator is updated.

    See :func:`_material_point`; ``sd`` is the trapezoidal deviatoric stress power. Returns the
    stress work per unit volume.
    """
    if use_eos:
        p_new, c2 = _eos_pressure(eos, eprops, shear, dt, rk, trd, sd, p_old, e[k])
    else:
        p_new, c2 = _bulk_pressure(bulk, shear, dt, rk, trd, p_old)
    return _point_energy(p_new, c2, pc, dt, rk, trd, sd, p_old, p, e, csound, k)


@numba.njit(cache=True, inline="always", error_model="numpy", fastmath=_FASTMATH)
def _eos_pressure(eos, eprops, shear, dt, rk, trd, sd, p_old, ek):
    """``p(rho, e)`` with the energy predicted from the old pressure, and ``c^2``."""
    p_new, cb = eos(rk, ek + dt * (sd - p_old * trd) / rk, eprops)
    return p_new, cb * cb + 4.0 / 3.0 * shear / rk


@numba.njit(cache=True, inline="always", error_model="numpy", fastmath=_FASTMATH)
def _bulk_pressure(bulk, shear, dt, rk, trd, p_old):
    """The hypoelastic ``p' = -K tr d`` and ``c^2``."""
    return p_old - bulk * trd * dt, (bulk + 4.0 / 3.0 * shear) / rk


@numba.njit(cache=True, inline="always", error_model="numpy", fastmath=_FASTMATH)
def _point_energy(p_new, c2, pc, dt, rk, trd, sd, p_old, p, e, csound, k):
    """Store the pressure (limited below by ``pc``), energy and sound speed of point ``k``."""
    p_new = max(p_new, pc)
    dw = dt * (sd - 0.5 * (p_old + p_new) * trd)
    p[k] = p_new
    e[k] += dw / rk
    csound[k] = math.sqrt(c2)
    return dw


@jit_variants(HEX1_SIGNATURE, min_size=FE_PARALLEL_MIN, **_STEP_OPTIONS)
def hex1_step(
    update_addr, props, use_eos, eos_addr, eprops, pc, bulk, shear, young, x, v, dt, cells, vol0,
    rho0, s, p, e, hist, qhg, csound, rate, hg_kind, qm, q1, q2, fbuf, err, dtmin, dtcell,
):  # fmt: skip
    """One fused pass of one-point hexahedra (LS-DYNA ELFORM 1): kinematics, material, forces.

    Per element, with its nodes gathered once:

    1. ``grad v = sum_a v_a (x) B_a / V`` with the Flanagan-Belytschko (1981) uniform-strain
       B-matrix of the mid-step configuration ``x - dt v / 2`` (a rigid rotation over the step
       gives ``d = 0`` exactly); ``d``, ``w`` its symmetric and skew parts.
    2. The strength model's jitted ``update`` advances the deviator ``s`` (Jaumann, in place);
       the pressure follows ``p' = -K tr d`` or, with ``use_eos``, ``p(rho, e)`` (energy
       predictor with the old pressure), limited below by ``pc``; the specific internal energy
       advances with the trapezoidal stress power ``((s_old + s_new) / 2 : d - (p_old + p_new)
       / 2 tr d) / rho``. Skipped when ``dt == 0`` (the first force evaluation).
    3. ``f_a = -sigma B_a`` with the B-matrix of the current configuration and ``sigma = s -
       (p + q) I`` (``q`` the LS-DYNA bulk viscosity); hourglass rates ``q'_ia = gamma_a . v_i``,
       ``gamma_a = (Gamma_a - (Gamma_a . x_j) B_j / V) / 8``, resisted by ``Q``: viscous ``Q = QM
       rho c V^(2/3) / 4 q'`` or stiffness ``Q += QM (8/9) E (sum_a B_a . B_a) / V q' dt``;
       ``f_ai -= sum_alpha Q_ia gamma_alpha a``.
    4. The element time step ``L / (Q + sqrt(Q^2 + c^2))``, ``L = V / A_max`` on x^n (see
       :mod:`fenics_sph.fem.timestep`): the minimum and its cell go to ``dtmin``, ``dtcell``.

    Steps 1, 3 and 4 run on blocks of ``_W`` cells as loops over the block's lanes (SIMD across
    cells); the material update (2) and the scatter of the forces run cell by cell. The nodal
    forces are accumulated into per-thread buffers (no write races, no element force array to
    store and read back): iteration ``t`` of the ``prange`` owns ``fbuf[t]`` and a contiguous
    range of cells; with one buffer it may be the part's force array itself.

    Args:
        update_addr, props: strength model: (2,) int64 addresses of its jitted pointwise
            ``update`` (``_numba_cache.function_address``) and its parameters.
        use_eos, eos_addr, eprops, pc: EOS flag, addresses of the jitted ``eos(rho, e, props) -> (p,
            c)``, parameters, pressure cutoff.
        bulk, shear, young: K, G, E (sound speed, bulk law, hourglass).
        x, v: (n, 3) positions x^n and velocities v^(n-1/2). dt: the step.
        cells: (nc, 8) int32 FB-ordered. vol0: (nc,) reference volumes. rho0: reference density.
        s: (nc, 3, 3), p, e: (nc,), hist: (nc, nh): point state, updated in place.
        qhg: (nc, 3, 4) hourglass forces (in/out). csound: (nc,) sound speeds (in/out).
        rate: (nc,) output tr d. hg_kind: ``HG_*``. qm: hourglass coefficient.
        q1, q2: bulk viscosity. fbuf: (nt, n, 3) output buffers (the hourglass base vectors
            are the compile-time constant ``GAMMA``).
        err: (1,) int64 set to a cell with a non-positive or NaN volume.
        dtmin: (nt,) float64 output, the smallest element time step of each buffer's cells
            (0 for a bad cell); dtcell: (nt,) int64 output, its cell (-1 without cells).

    Returns:
        (internal energy, plastic work, hourglass work, bulk viscosity work) increments.
    """
    nt = fbuf.shape[0]
    e_int = 0.0
    e_pl = 0.0
    e_hg = 0.0
    e_visc = 0.0
    # the chunk body stays in the prange loop: called as a serial function (forceinline
    # or not) the one-point step ran 20-25 % slower (2.7 against 2.2 ms at 20^3, 1 thread);
    # with the lane helpers compiled once (fixed signatures) it costs ~8 s of cold compile
    update = update_from_address(update_addr[0], update_addr[1])
    eos = pressure_from_address(eos_addr[0], eos_addr[1])
    nc = cells.shape[0]
    for t in numba.prange(nt):
        fb = fbuf[t]
        fb[:, :] = 0.0
        sc = np.zeros(_NROWS * _W)
        dk = np.empty((3, 3))
        wk = np.empty((3, 3))
        hdt = 0.5 * dt
        c0 = nc * t // nt
        c1 = nc * (t + 1) // nt
        dtm = math.inf
        dtc = -1
        for cb in range(c0, c1, _W):
            nk = min(_W, c1 - cb)
            # --- gather (the lanes past the range repeat its last cell) ---------------------
            for k in range(_W):
                cc = min(cb + k, c1 - 1)
                sc[_RV0 * _W + k] = vol0[cc]
                for a in range(8):
                    na = numba.uint64(cells[cc, a])  # (unsigned: no negative-index wraparound)
                    sc[(_RX + a) * _W + k] = x[na, 0]
                    sc[(_RY + a) * _W + k] = x[na, 1]
                    sc[(_RZ + a) * _W + k] = x[na, 2]
                    sc[(_RVX + a) * _W + k] = v[na, 0]
                    sc[(_RVY + a) * _W + k] = v[na, 1]
                    sc[(_RVZ + a) * _W + k] = v[na, 2]
            for i in range(24 * _W):
                sc[_RMX * _W + i] = sc[_RX * _W + i] - hdt * sc[_RVX * _W + i]
            # --- lanes: B-matrices, volumes, grad v, face areas ----------------------------
            _lane_bmatrices(sc, _RMX, _RMY, _RMZ, _RBM)
            _lane_bmatrices(sc, _RX, _RY, _RZ, _RBC)
            for r in range(_RVOLM, _RBB + 1):
                for k in range(_W):
                    sc[r * _W + k] = 0.0
            for k in range(_W):
                _lane_accumulate(sc, k, 0)
                _lane_accumulate(sc, k, 1)
                _lane_accumulate(sc, k, 2)
                _lane_accumulate(sc, k, 3)
                _lane_accumulate(sc, k, 4)
                _lane_accumulate(sc, k, 5)
                _lane_accumulate(sc, k, 6)
                _lane_accumulate(sc, k, 7)
            for k in range(_W):
                volm = sc[_RVOLM * _W + k]
                vol = sc[_RVOL * _W + k]
                bad = not (vol > 0.0 and volm > 0.0)
                sc[_RBAD * _W + k] = 1.0 if bad else 0.0
                sc[_RVOL * _W + k] = 1.0 if bad else vol
                sc[_RVOLM * _W + k] = 1.0 if bad else volm
                sc[_RRV * _W + k] = 1.0 / (1.0 if bad else vol)
                sc[_RAMAX * _W + k] = 0.5 * math.sqrt(
                    max(
                        max(_lane_area4(sc, k, 0, 1, 2, 3), _lane_area4(sc, k, 4, 5, 6, 7)),
                        max(_lane_area4(sc, k, 0, 1, 5, 4), _lane_area4(sc, k, 1, 2, 6, 5)),
                        max(_lane_area4(sc, k, 2, 3, 7, 6), _lane_area4(sc, k, 3, 0, 4, 7)),
                    )
                )
            # the divisions of the cell loop below as lanes: grad v / V_m, density, length
            for k in range(_W):
                r = 1.0 / sc[_RVOLM * _W + k]
                for j in range(9):
                    sc[(_RL + j) * _W + k] *= r
                vol = sc[_RVOL * _W + k]
                sc[_RRHO * _W + k] = rho0 * sc[_RV0 * _W + k] / vol
                sc[_RLEN * _W + k] = vol / sc[_RAMAX * _W + k] if sc[_RBAD * _W + k] == 0.0 else 0.0
                if hg_kind == HG_STIFFNESS:
                    sc[_RHGC * _W + k] = qm * (8.0 / 9.0) * young * sc[_RBB * _W + k] * (
                        sc[_RRV * _W + k] * dt)  # fmt: skip
            if hg_kind != HG_NONE:
                # hourglass shape vectors gamma and rates q' (with the current B and V)
                for r in range(_RQD, _RGAM):
                    for k in range(_W):
                        sc[r * _W + k] = 0.0
                _lane_hourglass_mode(sc, 0, (1.0, 1.0, -1.0, -1.0, -1.0, -1.0, 1.0, 1.0))
                _lane_hourglass_mode(sc, 1, (1.0, -1.0, -1.0, 1.0, -1.0, 1.0, 1.0, -1.0))
                _lane_hourglass_mode(sc, 2, (1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0))
                _lane_hourglass_mode(sc, 3, (-1.0, 1.0, -1.0, 1.0, 1.0, -1.0, 1.0, -1.0))
            # --- cell by cell: material point, bulk viscosity, time step --------------------
            for k in range(nk):
                c = cb + k
                if sc[_RBAD * _W + k] != 0.0:
                    err[0] = c
                vol = sc[_RVOL * _W + k]
                volm = sc[_RVOLM * _W + k]
                lr = _RL * _W + k
                _sym_skew(sc[lr], sc[lr + _W], sc[lr + 2 * _W], sc[lr + 3 * _W], sc[lr + 4 * _W],
                          sc[lr + 5 * _W], sc[lr + 6 * _W], sc[lr + 7 * _W], sc[lr + 8 * _W], dk,
                          wk)  # fmt: skip
                trd = dk[0, 0] + dk[1, 1] + dk[2, 2]
                rk = sc[_RRHO * _W + k]
                sk = s[c]
                if dt > 0.0:
                    dw, dwp = _material_point(update, props, use_eos, eos, eprops, pc, bulk,
                                              shear, sk, dk, wk, dt, rk, trd, p, e, csound,
                                              hist[c], c)  # fmt: skip
                    e_int += dw * volm
                    e_pl += dwp * volm
                rate[c] = trd
                cs = csound[c]
                q = 0.0
                if trd < 0.0:  # the cube root only where the viscosity acts
                    q = _bulk_viscosity(trd, rk, vol ** (1.0 / 3.0), cs, q1, q2)
                    e_visc -= q * trd * volm * dt
                pq = p[c] + q
                sc[_RSIG * _W + k] = sk[0, 0] - pq
                sc[(_RSIG + 1) * _W + k] = sk[0, 1]
                sc[(_RSIG + 2) * _W + k] = sk[0, 2]
                sc[(_RSIG + 3) * _W + k] = sk[1, 0]
                sc[(_RSIG + 4) * _W + k] = sk[1, 1] - pq
                sc[(_RSIG + 5) * _W + k] = sk[1, 2]
                sc[(_RSIG + 6) * _W + k] = sk[2, 0]
                sc[(_RSIG + 7) * _W + k] = sk[2, 1]
                sc[(_RSIG + 8) * _W + k] = sk[2, 2] - pq
                if hg_kind == HG_VISCOUS:
                    sc[_RHGC * _W + k] = qm * rk * cs * vol ** (2.0 / 3.0) / 4.0
                if hg_kind != HG_NONE:
                    for i in range(3):
                        for al in range(4):
                            sc[(_RQ + 4 * i + al) * _W + k] = qhg[c, i, al]
                sc[_RTRD * _W + k] = trd
                sc[_RCS * _W + k] = cs
            # --- lanes: element time steps (the lanes past the range are not read) ----------
            for k in range(_W):
                sc[_RDTE * _W + k] = _element_dt(sc[_RLEN * _W + k], sc[_RCS * _W + k],
                                                 sc[_RTRD * _W + k], q1, q2)  # fmt: skip
            for k in range(nk):
                dte = sc[_RDTE * _W + k]
                if dte < dtm:
                    dtm = dte
                    dtc = cb + k
            # --- lanes: hourglass forces, nodal forces --------------------------------------
            for k in range(_W):
                sc[_REHG * _W + k] = 0.0
            if hg_kind != HG_NONE:
                for rr in range(12):
                    for k in range(_W):
                        qd = sc[(_RQD + rr) * _W + k]
                        qo = sc[(_RQ + rr) * _W + k]
                        qnew = sc[_RHGC * _W + k] * qd
                        if hg_kind == HG_STIFFNESS:
                            qnew += qo
                        sc[_REHG * _W + k] += 0.5 * (qo + qnew) * qd * dt
                        sc[(_RQ + rr) * _W + k] = qnew
            for k in range(_W):
                _lane_force(sc, k, 0)
                _lane_force(sc, k, 1)
                _lane_force(sc, k, 2)
                _lane_force(sc, k, 3)
                _lane_force(sc, k, 4)
                _lane_force(sc, k, 5)
                _lane_force(sc, k, 6)
                _lane_force(sc, k, 7)
            # --- cell by cell: scatter, hourglass state -------------------------------------
            for k in range(nk):
                c = cb + k
                for a in range(8):
                    na = numba.uint64(cells[c, a])
                    fb[na, 0] += sc[(_RFE + 3 * a) * _W + k]
                    fb[na, 1] += sc[(_RFE + 3 * a + 1) * _W + k]
                    fb[na, 2] += sc[(_RFE + 3 * a + 2) * _W + k]
                if hg_kind != HG_NONE:
                    for i in range(3):
                        for al in range(4):
                            qhg[c, i, al] = sc[(_RQ + 4 * i + al) * _W + k]
                    e_hg += sc[_REHG * _W + k]
        dtmin[t] = dtm
        dtcell[t] = dtc
    return e_int, e_pl, e_hg, e_visc


@jit_variants(FULL_SIGNATURE, min_size=FE_PARALLEL_MIN, **_STEP_OPTIONS)
def full_step(
    update_addr, props, use_eos, eos_addr, eprops, pc, bulk, shear, x, v, dt, cells, dndxi, wq,
    vol0, rho0, selective, s, p, e, hist, csound, rate, q1, q2, fbuf, err, faces, dtmin, dtcell,
):  # fmt: skip
    """One fused pass of fully integrated elements: kinematics, material points, forces.

    Hexahedra at 2 x 2 x 2 Gauss points (ELFORM 2 with ``selective``: the volumetric part of
    ``d`` at every point replaced by the element mean ``(sum_q tr d_q dV_q) / V``, and ``p + q``
    in the force by its element mean, the transpose of that mean rate (B-bar), so the force's
    work is the stress power; -2 without) or linear tetrahedra at one point (ELFORM 10). At
    each point ``q``: ``grad v = (sum_a v_a (x) dN_a/dxi) J_m^-1`` with the Jacobian ``J_m``
    of the mid-step configuration ``x - dt v / 2``; the current Jacobian
    ``J = J_m + dt/2 sum_a v_a (x) dN_a/dxi`` (the map is linear in the nodes); the material
    update as in :func:`hex1_step`; the force ``f_a -= dV (sigma J^-T) dN_a/dxi``
    (``= sigma g_a dV``), ``sigma = s - (p + q) I``.
    Forces go to the per-thread buffers ``fbuf`` as in :func:`hex1_step`, and the element time
    step (``L = V / A_max`` for hexahedra, ``3 V / A_max`` for tetrahedra on x^n, the largest
    sound speed and the smallest ``tr d`` of the points) to ``dtmin``, ``dtcell``.

    Args:
        update_addr, props, use_eos, eos_addr, eprops, pc, bulk, shear: material (see
            :func:`hex1_step`).
        x, v: (n, 3). dt: the step. cells: (nc, nn) int32 (DOLFINx/basix order).
        dndxi: (nq, nn, 3) reference gradients. wq: (nq,) weights. vol0: (nc, nq) reference
            point volumes. rho0: reference density. selective: flag.
        s: (nc * nq, 3, 3), p, e: (nc * nq,), hist: (nc * nq, nh): state, in place.
        csound: (nc * nq,) sound speeds. rate: (nc * nq,) output tr d.
        q1, q2: bulk viscosity. fbuf: (nt, n, 3) output. err: (1,) int64.
        faces: (nf, 4) int64 the cell's faces in ``cells`` order (a triangle repeats its last
            vertex). dtmin, dtcell: (nt,) outputs as in :func:`hex1_step`.

    Returns:
        (internal energy, plastic work, bulk viscosity work) increments.
    """
    update = update_from_address(update_addr[0], update_addr[1])
    eos = pressure_from_address(eos_addr[0], eos_addr[1])
    nc = cells.shape[0]
    nn = cells.shape[1]
    nq = wq.shape[0]
    nt = fbuf.shape[0]
    e_int = 0.0
    e_pl = 0.0
    e_visc = 0.0
    for t in numba.prange(nt):
        fb = fbuf[t]
        fb[:, :] = 0.0
        xm = np.empty((nn, 3))
        xn = np.empty((nn, 3))
        ve = np.empty((nn, 3))
        fe = np.empty((nn, 3))
        jc = np.empty((nq, 3, 3))
        dq = np.empty((nq, 3, 3))
        wqs = np.empty((nq, 3, 3))
        dvm = np.empty(nq)
        detc = np.empty(nq)
        pqs = np.empty(nq)
        hdt = 0.5 * dt
        dtm = math.inf
        dtc = -1
        for c in range(nc * t // nt, nc * (t + 1) // nt):
            for a in range(nn):
                na = cells[c, a]
                for i in range(3):
                    vi = v[na, i]
                    ve[a, i] = vi
                    xn[a, i] = x[na, i]
                    xm[a, i] = x[na, i] - hdt * vi
                    fe[a, i] = 0.0
            volm = 0.0
            vol = 0.0
            trm = 0.0
            bad = False
            for q in range(nq):
                dn = dndxi[q]
                j00 = j01 = j02 = j10 = j11 = j12 = j20 = j21 = j22 = 0.0
                l00 = l01 = l02 = l10 = l11 = l12 = l20 = l21 = l22 = 0.0
                for a in range(nn):
                    d0 = dn[a, 0]
                    d1 = dn[a, 1]
                    d2 = dn[a, 2]
                    x0 = xm[a, 0]
                    x1 = xm[a, 1]
                    x2 = xm[a, 2]
                    v0 = ve[a, 0]
                    v1 = ve[a, 1]
                    v2 = ve[a, 2]
                    j00 += x0 * d0
                    j01 += x0 * d1
                    j02 += x0 * d2
                    j10 += x1 * d0
                    j11 += x1 * d1
                    j12 += x1 * d2
                    j20 += x2 * d0
                    j21 += x2 * d1
                    j22 += x2 * d2
                    l00 += v0 * d0
                    l01 += v0 * d1
                    l02 += v0 * d2
                    l10 += v1 * d0
                    l11 += v1 * d1
                    l12 += v1 * d2
                    l20 += v2 * d0
                    l21 += v2 * d1
                    l22 += v2 * d2
                # current Jacobian J = J_m + dt/2 (sum v (x) dN)
                jcq = jc[q]
                jcq[0, 0] = j00 + hdt * l00
                jcq[0, 1] = j01 + hdt * l01
                jcq[0, 2] = j02 + hdt * l02
                jcq[1, 0] = j10 + hdt * l10
                jcq[1, 1] = j11 + hdt * l11
                jcq[1, 2] = j12 + hdt * l12
                jcq[2, 0] = j20 + hdt * l20
                jcq[2, 1] = j21 + hdt * l21
                jcq[2, 2] = j22 + hdt * l22
                # inverse of J_m (cofactors)
                c00 = j11 * j22 - j12 * j21
                c01 = j02 * j21 - j01 * j22
                c02 = j01 * j12 - j02 * j11
                c10 = j12 * j20 - j10 * j22
                c11 = j00 * j22 - j02 * j20
                c12 = j02 * j10 - j00 * j12
                c20 = j10 * j21 - j11 * j20
                c21 = j01 * j20 - j00 * j21
                c22 = j00 * j11 - j01 * j10
                detm = j00 * c00 + j01 * c10 + j02 * c20
                det = _det3(jcq)
                if not (det > 0.0 and detm > 0.0):
                    err[0] = c
                    bad = True
                    detm = 1.0
                    det = 1.0
                r = 1.0 / detm
                # grad v = L_ref J_m^-1
                g00 = (l00 * c00 + l01 * c10 + l02 * c20) * r
                g01 = (l00 * c01 + l01 * c11 + l02 * c21) * r
                g02 = (l00 * c02 + l01 * c12 + l02 * c22) * r
                g10 = (l10 * c00 + l11 * c10 + l12 * c20) * r
                g11 = (l10 * c01 + l11 * c11 + l12 * c21) * r
                g12 = (l10 * c02 + l11 * c12 + l12 * c22) * r
                g20 = (l20 * c00 + l21 * c10 + l22 * c20) * r
                g21 = (l20 * c01 + l21 * c11 + l22 * c21) * r
                g22 = (l20 * c02 + l21 * c12 + l22 * c22) * r
                _sym_skew(g00, g01, g02, g10, g11, g12, g20, g21, g22, dq[q], wqs[q])
                dvm[q] = detm * wq[q]
                detc[q] = det
                volm += dvm[q]
                vol += det * wq[q]
                trm += (g00 + g11 + g22) * dvm[q]
            if selective:
                trm /= volm
                for q in range(nq):
                    shift = (trm - (dq[q, 0, 0] + dq[q, 1, 1] + dq[q, 2, 2])) / 3.0
                    for i in range(3):
                        dq[q, i, i] += shift
            length = vol ** (1.0 / 3.0)
            for q in range(nq):
                k = c * nq + q
                dk = dq[q]
                trd = dk[0, 0] + dk[1, 1] + dk[2, 2]
                rk = rho0 * vol0[c, q] / (detc[q] * wq[q])
                sk = s[k]
                if dt > 0.0:
                    dw, dwp = _material_point(update, props, use_eos, eos, eprops, pc, bulk,
                                              shear, sk, dk, wqs[q], dt, rk, trd, p, e, csound,
                                              hist[k], k)  # fmt: skip
                    e_int += dw * dvm[q]
                    e_pl += dwp * dvm[q]
                rate[k] = trd
                qv = _bulk_viscosity(trd, rk, length, csound[k], q1, q2)
                e_visc -= qv * trd * dvm[q] * dt
                pqs[q] = p[k] + qv
            nqf = 0 if bad else nq  # no forces from a bad cell (its time step is 0)
            if selective and not bad:
                # the force must be the transpose of the mean volumetric rate: with tr d_q ->
                # (sum_r tr d_r dV_r) / V the stress power sum_q p_q tr d_q dV_q pairs with the
                # mean pressure (sum_q p_q dV_q) / V in the force (B-bar); the point pressures
                # differ where the point densities do (an EOS), and the energy balance drifted
                pm = 0.0
                for q in range(nq):
                    pm += pqs[q] * detc[q] * wq[q]
                pm /= vol
                for q in range(nq):
                    pqs[q] = pm
            for q in range(nqf):
                k = c * nq + q
                sk = s[k]
                # P = dV sigma J^-T; f_a -= P dN_a   (J^-T dV = cof(J) w)
                jcq = jc[q]
                j00 = jcq[0, 0]
                j01 = jcq[0, 1]
                j02 = jcq[0, 2]
                j10 = jcq[1, 0]
                j11 = jcq[1, 1]
                j12 = jcq[1, 2]
                j20 = jcq[2, 0]
                j21 = jcq[2, 1]
                j22 = jcq[2, 2]
                # cof(J)[k, j] = det J * J^-1[j, k]; inv entries (row j, col k) as above
                w = wq[q]
                i00 = (j11 * j22 - j12 * j21) * w
                i01 = (j02 * j21 - j01 * j22) * w
                i02 = (j01 * j12 - j02 * j11) * w
                i10 = (j12 * j20 - j10 * j22) * w
                i11 = (j00 * j22 - j02 * j20) * w
                i12 = (j02 * j10 - j00 * j12) * w
                i20 = (j10 * j21 - j11 * j20) * w
                i21 = (j01 * j20 - j00 * j21) * w
                i22 = (j00 * j11 - j01 * j10) * w
                pq = pqs[q]
                s00 = sk[0, 0] - pq
                s11 = sk[1, 1] - pq
                s22 = sk[2, 2] - pq
                s01 = sk[0, 1]
                s02 = sk[0, 2]
                s10 = sk[1, 0]
                s12 = sk[1, 2]
                s20 = sk[2, 0]
                s21 = sk[2, 1]
                # P[i, m] = sum_j sigma[i, j] (det J J^-1)[m, j] w
                p00 = s00 * i00 + s01 * i01 + s02 * i02
                p01 = s00 * i10 + s01 * i11 + s02 * i12
                p02 = s00 * i20 + s01 * i21 + s02 * i22
                p10 = s10 * i00 + s11 * i01 + s12 * i02
                p11 = s10 * i10 + s11 * i11 + s12 * i12
                p12 = s10 * i20 + s11 * i21 + s12 * i22
                p20 = s20 * i00 + s21 * i01 + s22 * i02
                p21 = s20 * i10 + s21 * i11 + s22 * i12
                p22 = s20 * i20 + s21 * i21 + s22 * i22
                dn = dndxi[q]
                for a in range(nn):
                    d0 = dn[a, 0]
                    d1 = dn[a, 1]
                    d2 = dn[a, 2]
                    fe[a, 0] -= p00 * d0 + p01 * d1 + p02 * d2
                    fe[a, 1] -= p10 * d0 + p11 * d1 + p12 * d2
                    fe[a, 2] -= p20 * d0 + p21 * d1 + p22 * d2
            for a in range(nn):
                na = cells[c, a]
                fb[na, 0] += fe[a, 0]
                fb[na, 1] += fe[a, 1]
                fb[na, 2] += fe[a, 2]
            # element time step on x^n (fenics_sph.fem.timestep)
            amax = 0.0
            for fc in range(faces.shape[0]):
                amax = max(amax, _area(xn[faces[fc, 0]], xn[faces[fc, 1]], xn[faces[fc, 2]],
                                       xn[faces[fc, 3]]))  # fmt: skip
            cmax = 0.0
            rmin = math.inf
            for q in range(nq):
                cmax = max(cmax, csound[c * nq + q])
                rmin = min(rmin, rate[c * nq + q])
            length = 0.0 if bad else (vol if nn == 8 else 3.0 * vol) / amax
            dte = _element_dt(length, cmax, rmin, q1, q2)
            if dte < dtm:
                dtm = dte
                dtc = c
        dtmin[t] = dtm
        dtcell[t] = dtc
    return e_int, e_pl, e_visc


# scratch rows of hex8_step (each _W lanes); rows 0-71 as in hex1_step (x^n, x^m, v)
_Q8_ROWS = 21  # rows of one Gauss point, from _R8Q + _Q8_ROWS q:
#: 0-8 grad v (row-major; sigma = s - (p + q) I once the material is updated), 9-17 cof(J) w
_Q8_DVM, _Q8_DET, _Q8_PQ = 18, 19, 20  # dV_m = det J_m w, det J, p + q
_R8Q = 72
_R8BAD = _R8Q + 8 * _Q8_ROWS  # 1 where a point's Jacobian is not positive
_R8AMAX = _R8BAD + 1  # largest face area on x^n
_R8FE = _R8AMAX + 1  # element nodal forces (24, row 3 a + i)
_R8VOL = _R8FE + 24  # the cell's volume on the current configuration
_R8TRM = _R8VOL + 1  # its mean volumetric rate (sum_q tr d_q dV_q) / V_m
N8_ROWS = _R8TRM + 1
# rows of hex8_step's own after the lane update's in its point scratch (LANES columns, point q of
# lane k at column 8 k + q: the order of the point state, the block's points contiguous in it)
_M8TRD = LANE_ROWS  # tr d
_M8DV = LANE_ROWS + 1  # dV_m
_M8SD = LANE_ROWS + 2  # the trapezoidal deviatoric stress power (s_old + s_new) / 2 : d
_M8SO = LANE_ROWS + 3  # the old s_xx, s_yy, s_zz, s_xy + s_yx, s_xz + s_zx, s_yz + s_zy
#: Doubles of one thread's point scratch of :func:`hex8_step` (the caller allocates (nt, this)).
HEX8_LANES = (LANE_ROWS + 9) * LANES
#: Doubles of one thread's scratch of :func:`hex8_step` (the caller allocates (nt, this)).
HEX8_WORK = N8_ROWS * _W
#: The faces of a hexahedron in tensor-product node order, as :func:`hex8_step` spells them out
#: (``solid.TENSOR_TO_FB[HEX_FACES]``).
HEX8_FACES = ((0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (1, 3, 7, 5), (3, 2, 6, 7), (2, 0, 4, 6))
HEX8_SIGNATURE = _T.UniTuple(_F8, 3)(*FULL_SIGNATURE.args, _C2, _C2, _C3, _N1)
# Its two lane helpers have no signature: each has one call site (a signature would compile
# them at import, 3 s of every cold start, also of runs without these elements).


@numba.njit(**_LANE_OPTIONS)  # typed lazily by hex8_step, its one caller
def _lane_point_kinematics(sc, dn, w, hdt, rq):
    """Kinematics of one Gauss point of a block (rows from ``rq``, see ``_Q8_*``).

    ``J_m = sum_a x^m_a (x) dN_a``, ``L = sum_a v_a (x) dN_a`` (the reference rate), the
    current ``J = J_m + dt/2 L``; ``grad v = L J_m^-1``, ``dV_m = det J_m w``, ``det J`` and
    ``cof(J) w`` (the force's ``dV J^-T``). A lane with a non-positive determinant gets both
    set to 1 and its flag row ``_R8BAD`` to 1. ``dn``: (8, 3) dN/dxi of the point.
    """
    d00 = dn[0, 0]
    d01 = dn[0, 1]
    d02 = dn[0, 2]
    d10 = dn[1, 0]
    d11 = dn[1, 1]
    d12 = dn[1, 2]
    d20 = dn[2, 0]
    d21 = dn[2, 1]
    d22 = dn[2, 2]
    d30 = dn[3, 0]
    d31 = dn[3, 1]
    d32 = dn[3, 2]
    d40 = dn[4, 0]
    d41 = dn[4, 1]
    d42 = dn[4, 2]
    d50 = dn[5, 0]
    d51 = dn[5, 1]
    d52 = dn[5, 2]
    d60 = dn[6, 0]
    d61 = dn[6, 1]
    d62 = dn[6, 2]
    d70 = dn[7, 0]
    d71 = dn[7, 1]
    d72 = dn[7, 2]
    for k in range(_W):
        x0 = sc[(_RMX + 0) * _W + k]
        y0 = sc[(_RMY + 0) * _W + k]
        z0 = sc[(_RMZ + 0) * _W + k]
        x1 = sc[(_RMX + 1) * _W + k]
        y1 = sc[(_RMY + 1) * _W + k]
        z1 = sc[(_RMZ + 1) * _W + k]
        x2 = sc[(_RMX + 2) * _W + k]
        y2 = sc[(_RMY + 2) * _W + k]
        z2 = sc[(_RMZ + 2) * _W + k]
        x3 = sc[(_RMX + 3) * _W + k]
        y3 = sc[(_RMY + 3) * _W + k]
        z3 = sc[(_RMZ + 3) * _W + k]
        x4 = sc[(_RMX + 4) * _W + k]
        y4 = sc[(_RMY + 4) * _W + k]
        z4 = sc[(_RMZ + 4) * _W + k]
        x5 = sc[(_RMX + 5) * _W + k]
        y5 = sc[(_RMY + 5) * _W + k]
        z5 = sc[(_RMZ + 5) * _W + k]
        x6 = sc[(_RMX + 6) * _W + k]
        y6 = sc[(_RMY + 6) * _W + k]
        z6 = sc[(_RMZ + 6) * _W + k]
        x7 = sc[(_RMX + 7) * _W + k]
        y7 = sc[(_RMY + 7) * _W + k]
        z7 = sc[(_RMZ + 7) * _W + k]
        vx0 = sc[(_RVX + 0) * _W + k]
        vy0 = sc[(_RVY + 0) * _W + k]
        vz0 = sc[(_RVZ + 0) * _W + k]
        vx1 = sc[(_RVX + 1) * _W + k]
        vy1 = sc[(_RVY + 1) * _W + k]
        vz1 = sc[(_RVZ + 1) * _W + k]
        vx2 = sc[(_RVX + 2) * _W + k]
        vy2 = sc[(_RVY + 2) * _W + k]
        vz2 = sc[(_RVZ + 2) * _W + k]
        vx3 = sc[(_RVX + 3) * _W + k]
        vy3 = sc[(_RVY + 3) * _W + k]
        vz3 = sc[(_RVZ + 3) * _W + k]
        vx4 = sc[(_RVX + 4) * _W + k]
        vy4 = sc[(_RVY + 4) * _W + k]
        vz4 = sc[(_RVZ + 4) * _W + k]
        vx5 = sc[(_RVX + 5) * _W + k]
        vy5 = sc[(_RVY + 5) * _W + k]
        vz5 = sc[(_RVZ + 5) * _W + k]
        vx6 = sc[(_RVX + 6) * _W + k]
        vy6 = sc[(_RVY + 6) * _W + k]
        vz6 = sc[(_RVZ + 6) * _W + k]
        vx7 = sc[(_RVX + 7) * _W + k]
        vy7 = sc[(_RVY + 7) * _W + k]
        vz7 = sc[(_RVZ + 7) * _W + k]
        j00 = x0 * d00 + x1 * d10 + x2 * d20 + x3 * d30 + x4 * d40 + x5 * d50 + x6 * d60 + x7 * d70
        j01 = x0 * d01 + x1 * d11 + x2 * d21 + x3 * d31 + x4 * d41 + x5 * d51 + x6 * d61 + x7 * d71
        j02 = x0 * d02 + x1 * d12 + x2 * d22 + x3 * d32 + x4 * d42 + x5 * d52 + x6 * d62 + x7 * d72
        j10 = y0 * d00 + y1 * d10 + y2 * d20 + y3 * d30 + y4 * d40 + y5 * d50 + y6 * d60 + y7 * d70
        j11 = y0 * d01 + y1 * d11 + y2 * d21 + y3 * d31 + y4 * d41 + y5 * d51 + y6 * d61 + y7 * d71
        j12 = y0 * d02 + y1 * d12 + y2 * d22 + y3 * d32 + y4 * d42 + y5 * d52 + y6 * d62 + y7 * d72
        j20 = z0 * d00 + z1 * d10 + z2 * d20 + z3 * d30 + z4 * d40 + z5 * d50 + z6 * d60 + z7 * d70
        j21 = z0 * d01 + z1 * d11 + z2 * d21 + z3 * d31 + z4 * d41 + z5 * d51 + z6 * d61 + z7 * d71
        j22 = z0 * d02 + z1 * d12 + z2 * d22 + z3 * d32 + z4 * d42 + z5 * d52 + z6 * d62 + z7 * d72
        l00 = (
            vx0 * d00
            + vx1 * d10
            + vx2 * d20
            + vx3 * d30
            + vx4 * d40
            + vx5 * d50
            + vx6 * d60
            + vx7 * d70
        )
        l01 = (
            vx0 * d01
            + vx1 * d11
            + vx2 * d21
            + vx3 * d31
            + vx4 * d41
            + vx5 * d51
            + vx6 * d61
            + vx7 * d71
        )
        l02 = (
            vx0 * d02
            + vx1 * d12
            + vx2 * d22
            + vx3 * d32
            + vx4 * d42
            + vx5 * d52
            + vx6 * d62
            + vx7 * d72
        )
        l10 = (
            vy0 * d00
            + vy1 * d10
            + vy2 * d20
            + vy3 * d30
            + vy4 * d40
            + vy5 * d50
            + vy6 * d60
            + vy7 * d70
        )
        l11 = (
            vy0 * d01
            + vy1 * d11
            + vy2 * d21
            + vy3 * d31
            + vy4 * d41
            + vy5 * d51
            + vy6 * d61
            + vy7 * d71
        )
        l12 = (
            vy0 * d02
            + vy1 * d12
            + vy2 * d22
            + vy3 * d32
            + vy4 * d42
            + vy5 * d52
            + vy6 * d62
            + vy7 * d72
        )
        l20 = (
            vz0 * d00
            + vz1 * d10
            + vz2 * d20
            + vz3 * d30
            + vz4 * d40
            + vz5 * d50
            + vz6 * d60
            + vz7 * d70
        )
        l21 = (
            vz0 * d01
            + vz1 * d11
            + vz2 * d21
            + vz3 * d31
            + vz4 * d41
            + vz5 * d51
            + vz6 * d61
            + vz7 * d71
        )
        l22 = (
            vz0 * d02
            + vz1 * d12
            + vz2 * d22
            + vz3 * d32
            + vz4 * d42
            + vz5 * d52
            + vz6 * d62
            + vz7 * d72
        )
        c00 = j11 * j22 - j12 * j21
        c01 = j02 * j21 - j01 * j22
        c02 = j01 * j12 - j02 * j11
        c10 = j12 * j20 - j10 * j22
        c11 = j00 * j22 - j02 * j20
        c12 = j02 * j10 - j00 * j12
        c20 = j10 * j21 - j11 * j20
        c21 = j01 * j20 - j00 * j21
        c22 = j00 * j11 - j01 * j10
        detm = j00 * c00 + j01 * c10 + j02 * c20
        # current Jacobian J = J_m + dt/2 L (the map is linear in the nodes)
        k00 = j00 + hdt * l00
        k01 = j01 + hdt * l01
        k02 = j02 + hdt * l02
        k10 = j10 + hdt * l10
        k11 = j11 + hdt * l11
        k12 = j12 + hdt * l12
        k20 = j20 + hdt * l20
        k21 = j21 + hdt * l21
        k22 = j22 + hdt * l22
        e00 = k11 * k22 - k12 * k21
        e01 = k02 * k21 - k01 * k22
        e02 = k01 * k12 - k02 * k11
        e10 = k12 * k20 - k10 * k22
        e11 = k00 * k22 - k02 * k20
        e12 = k02 * k10 - k00 * k12
        e20 = k10 * k21 - k11 * k20
        e21 = k01 * k20 - k00 * k21
        e22 = k00 * k11 - k01 * k10
        det = k00 * e00 + k01 * e10 + k02 * e20
        ok = det > 0.0 and detm > 0.0
        if not ok:
            sc[_R8BAD * _W + k] = 1.0
        detm = detm if ok else 1.0
        det = det if ok else 1.0
        r = 1.0 / detm
        b = rq * _W + k
        # grad v = L J_m^-1 (row-major)
        sc[b] = (l00 * c00 + l01 * c10 + l02 * c20) * r
        sc[b + _W] = (l00 * c01 + l01 * c11 + l02 * c21) * r
        sc[b + 2 * _W] = (l00 * c02 + l01 * c12 + l02 * c22) * r
        sc[b + 3 * _W] = (l10 * c00 + l11 * c10 + l12 * c20) * r
        sc[b + 4 * _W] = (l10 * c01 + l11 * c11 + l12 * c21) * r
        sc[b + 5 * _W] = (l10 * c02 + l11 * c12 + l12 * c22) * r
        sc[b + 6 * _W] = (l20 * c00 + l21 * c10 + l22 * c20) * r
        sc[b + 7 * _W] = (l20 * c01 + l21 * c11 + l22 * c21) * r
        sc[b + 8 * _W] = (l20 * c02 + l21 * c12 + l22 * c22) * r
        # cof(J) w: row j, column m is (det J J^-1)[j, m] w
        sc[b + 9 * _W] = e00 * w
        sc[b + 10 * _W] = e01 * w
        sc[b + 11 * _W] = e02 * w
        sc[b + 12 * _W] = e10 * w
        sc[b + 13 * _W] = e11 * w
        sc[b + 14 * _W] = e12 * w
        sc[b + 15 * _W] = e20 * w
        sc[b + 16 * _W] = e21 * w
        sc[b + 17 * _W] = e22 * w
        sc[b + _Q8_DVM * _W] = detm * w
        sc[b + _Q8_DET * _W] = det


@numba.njit(**_LANE_OPTIONS)  # typed lazily by hex8_step, its one caller
def _lane_point_force(sc, dn, rq):
    """Add ``f_a -= P dN_a``, ``P = sigma cof(J)^T w`` of one Gauss point to rows ``_R8FE``.

    ``sigma`` in the point's rows ``rq + 0..8`` (row-major), ``cof(J) w`` in ``rq + 9..17``.
    """
    d00 = dn[0, 0]
    d01 = dn[0, 1]
    d02 = dn[0, 2]
    d10 = dn[1, 0]
    d11 = dn[1, 1]
    d12 = dn[1, 2]
    d20 = dn[2, 0]
    d21 = dn[2, 1]
    d22 = dn[2, 2]
    d30 = dn[3, 0]
    d31 = dn[3, 1]
    d32 = dn[3, 2]
    d40 = dn[4, 0]
    d41 = dn[4, 1]
    d42 = dn[4, 2]
    d50 = dn[5, 0]
    d51 = dn[5, 1]
    d52 = dn[5, 2]
    d60 = dn[6, 0]
    d61 = dn[6, 1]
    d62 = dn[6, 2]
    d70 = dn[7, 0]
    d71 = dn[7, 1]
    d72 = dn[7, 2]
    for k in range(_W):
        b = rq * _W + k
        s00 = sc[b + 0 * _W]
        s01 = sc[b + 1 * _W]
        s02 = sc[b + 2 * _W]
        s10 = sc[b + 3 * _W]
        s11 = sc[b + 4 * _W]
        s12 = sc[b + 5 * _W]
        s20 = sc[b + 6 * _W]
        s21 = sc[b + 7 * _W]
        s22 = sc[b + 8 * _W]
        i00 = sc[b + 9 * _W]
        i01 = sc[b + 10 * _W]
        i02 = sc[b + 11 * _W]
        i10 = sc[b + 12 * _W]
        i11 = sc[b + 13 * _W]
        i12 = sc[b + 14 * _W]
        i20 = sc[b + 15 * _W]
        i21 = sc[b + 16 * _W]
        i22 = sc[b + 17 * _W]
        # P[i, m] = sum_j sigma[i, j] (det J J^-1)[m, j] w
        p00 = s00 * i00 + s01 * i01 + s02 * i02
        p01 = s00 * i10 + s01 * i11 + s02 * i12
        p02 = s00 * i20 + s01 * i21 + s02 * i22
        p10 = s10 * i00 + s11 * i01 + s12 * i02
        p11 = s10 * i10 + s11 * i11 + s12 * i12
        p12 = s10 * i20 + s11 * i21 + s12 * i22
        p20 = s20 * i00 + s21 * i01 + s22 * i02
        p21 = s20 * i10 + s21 * i11 + s22 * i12
        p22 = s20 * i20 + s21 * i21 + s22 * i22
        sc[(_R8FE + 0) * _W + k] -= p00 * d00 + p01 * d01 + p02 * d02
        sc[(_R8FE + 1) * _W + k] -= p10 * d00 + p11 * d01 + p12 * d02
        sc[(_R8FE + 2) * _W + k] -= p20 * d00 + p21 * d01 + p22 * d02
        sc[(_R8FE + 3) * _W + k] -= p00 * d10 + p01 * d11 + p02 * d12
        sc[(_R8FE + 4) * _W + k] -= p10 * d10 + p11 * d11 + p12 * d12
        sc[(_R8FE + 5) * _W + k] -= p20 * d10 + p21 * d11 + p22 * d12
        sc[(_R8FE + 6) * _W + k] -= p00 * d20 + p01 * d21 + p02 * d22
        sc[(_R8FE + 7) * _W + k] -= p10 * d20 + p11 * d21 + p12 * d22
        sc[(_R8FE + 8) * _W + k] -= p20 * d20 + p21 * d21 + p22 * d22
        sc[(_R8FE + 9) * _W + k] -= p00 * d30 + p01 * d31 + p02 * d32
        sc[(_R8FE + 10) * _W + k] -= p10 * d30 + p11 * d31 + p12 * d32
        sc[(_R8FE + 11) * _W + k] -= p20 * d30 + p21 * d31 + p22 * d32
        sc[(_R8FE + 12) * _W + k] -= p00 * d40 + p01 * d41 + p02 * d42
        sc[(_R8FE + 13) * _W + k] -= p10 * d40 + p11 * d41 + p12 * d42
        sc[(_R8FE + 14) * _W + k] -= p20 * d40 + p21 * d41 + p22 * d42
        sc[(_R8FE + 15) * _W + k] -= p00 * d50 + p01 * d51 + p02 * d52
        sc[(_R8FE + 16) * _W + k] -= p10 * d50 + p11 * d51 + p12 * d52
        sc[(_R8FE + 17) * _W + k] -= p20 * d50 + p21 * d51 + p22 * d52
        sc[(_R8FE + 18) * _W + k] -= p00 * d60 + p01 * d61 + p02 * d62
        sc[(_R8FE + 19) * _W + k] -= p10 * d60 + p11 * d61 + p12 * d62
        sc[(_R8FE + 20) * _W + k] -= p20 * d60 + p21 * d61 + p22 * d62
        sc[(_R8FE + 21) * _W + k] -= p00 * d70 + p01 * d71 + p02 * d72
        sc[(_R8FE + 22) * _W + k] -= p10 * d70 + p11 * d71 + p12 * d72
        sc[(_R8FE + 23) * _W + k] -= p20 * d70 + p21 * d71 + p22 * d72


# The two point passes of hex8_step as helpers typed at their one call (lazily: a signature
# compiled them at import) and inlined by LLVM: compiled once for the serial and the parallel
# variant of the kernel alike, where written in its body each variant (and the parfor
# lowering) processed them again.
@numba.njit(**_LANE_OPTIONS)  # typed lazily by hex8_step, its one caller
def _lane_points_in(sc, m, hl, nk, selective, rho0, v0b, wq, eb, sb, hb):
    """A block's points into the lane update's rows of ``m`` and ``hl``.

    d (with the mean volumetric rate when ``selective``), w, tr d, dV_m, rho, e, s and the
    history, and the old deviator's terms of the stress power. The views ``v0b`` (nk, 8),
    ``eb``, ``sb``, ``hb`` start at the block's first cell; the lanes past ``nk`` read the
    first cell.
    """
    nh = hb.shape[1]
    for k in range(_W):
        kk = k if k < nk else 0
        for q in range(8):
            b = (_R8Q + _Q8_ROWS * q) * _W + k
            lq = 8 * k + q
            kq = 8 * kk + q
            d00 = sc[b]
            d11 = sc[b + 4 * _W]
            d22 = sc[b + 8 * _W]
            if selective:
                shift = (sc[_R8TRM * _W + k] - (d00 + d11 + d22)) / 3.0
                d00 += shift
                d11 += shift
                d22 += shift
            g01 = sc[b + _W]
            g02 = sc[b + 2 * _W]
            g10 = sc[b + 3 * _W]
            g12 = sc[b + 5 * _W]
            g20 = sc[b + 6 * _W]
            g21 = sc[b + 7 * _W]
            m[LD * LANES + lq] = d00
            m[(LD + 1) * LANES + lq] = d11
            m[(LD + 2) * LANES + lq] = d22
            m[(LD + 3) * LANES + lq] = 0.5 * (g01 + g10)
            m[(LD + 4) * LANES + lq] = 0.5 * (g02 + g20)
            m[(LD + 5) * LANES + lq] = 0.5 * (g12 + g21)
            m[LW * LANES + lq] = 0.5 * (g01 - g10)
            m[(LW + 1) * LANES + lq] = 0.5 * (g02 - g20)
            m[(LW + 2) * LANES + lq] = 0.5 * (g12 - g21)
            m[_M8TRD * LANES + lq] = d00 + d11 + d22
            m[_M8DV * LANES + lq] = sc[b + _Q8_DVM * _W]
            m[LRHO * LANES + lq] = rho0 * v0b[kk, q] / (sc[b + _Q8_DET * _W] * wq[q])
            m[LE * LANES + lq] = eb[kq]
            for i in range(3):
                for j in range(3):
                    m[(LS + 3 * i + j) * LANES + lq] = sb[kq, i, j]
            for j in range(nh):
                hl[lq, j] = hb[kq, j]
    for lq in range(LANES):  # the old deviator's terms of the stress power
        o = _M8SO * LANES + lq
        r = LS * LANES + lq
        m[o] = m[r]
        m[o + LANES] = m[r + 4 * LANES]
        m[o + 2 * LANES] = m[r + 8 * LANES]
        m[o + 3 * LANES] = m[r + LANES] + m[r + 3 * LANES]
        m[o + 4 * LANES] = m[r + 2 * LANES] + m[r + 6 * LANES]
        m[o + 5 * LANES] = m[r + 5 * LANES] + m[r + 7 * LANES]


@numba.njit(**_LANE_OPTIONS)  # typed lazily by hex8_step, its one caller
def _lane_points_out(m, hl, npts, use_eos, eos, eprops, pc, bulk, shear, dt, pv, eb, cv, sb, hb):
    """After the lane update: pressure, energy, sound speed of the block's ``npts`` points.

    As :func:`_material_point`; their deviator and history go back into the views ``pv`` ...
    ``hb`` of the state. Returns the (stress work, plastic work) of the block.
    """
    nh = hb.shape[1]
    de_int = 0.0
    de_pl = 0.0
    for lq in range(LANES):
        o = _M8SO * LANES + lq
        r = LS * LANES + lq
        dd = LD * LANES + lq
        m[_M8SD * LANES + lq] = 0.5 * (
            (m[o] + m[r]) * m[dd]
            + (m[o + LANES] + m[r + 4 * LANES]) * m[dd + LANES]
            + (m[o + 2 * LANES] + m[r + 8 * LANES]) * m[dd + 2 * LANES]
            + (m[o + 3 * LANES] + m[r + LANES] + m[r + 3 * LANES]) * m[dd + 3 * LANES]
            + (m[o + 4 * LANES] + m[r + 2 * LANES] + m[r + 6 * LANES])
            * m[dd + 4 * LANES]
            + (m[o + 5 * LANES] + m[r + 5 * LANES] + m[r + 7 * LANES])
            * m[dd + 5 * LANES]
        )  # fmt: skip
    if use_eos:
        for lq in range(npts):
            rk = m[LRHO * LANES + lq]
            trd = m[_M8TRD * LANES + lq]
            sd = m[_M8SD * LANES + lq]
            p_new, c2 = _eos_pressure(eos, eprops, shear, dt, rk, trd, sd, pv[lq],
                                      eb[lq])  # fmt: skip
            dw = _point_energy(p_new, c2, pc, dt, rk, trd, sd, pv[lq], pv, eb, cv, lq)
            de_int += dw * m[_M8DV * LANES + lq]
    else:  # a loop without the EOS call, which kept it scalar
        for lq in range(npts):
            rk = m[LRHO * LANES + lq]
            trd = m[_M8TRD * LANES + lq]
            sd = m[_M8SD * LANES + lq]
            p_new, c2 = _bulk_pressure(bulk, shear, dt, rk, trd, pv[lq])
            dw = _point_energy(p_new, c2, pc, dt, rk, trd, sd, pv[lq], pv, eb, cv, lq)
            de_int += dw * m[_M8DV * LANES + lq]
    for lq in range(npts):
        de_pl += m[LDWP * LANES + lq] * m[_M8DV * LANES + lq]
        for i in range(3):
            for j in range(3):
                sb[lq, i, j] = m[(LS + 3 * i + j) * LANES + lq]
        for j in range(nh):
            hb[lq, j] = hl[lq, j]
    return de_int, de_pl


@jit_variants(HEX8_SIGNATURE, min_size=FE_PARALLEL_MIN, **_STEP_OPTIONS)
def hex8_step(
    update_addr, props, use_eos, eos_addr, eprops, pc, bulk, shear, x, v, dt, cells, dndxi, wq,
    vol0, rho0, selective, s, p, e, hist, csound, rate, q1, q2, fbuf, err, faces, dtmin, dtcell,
    work, lanes, hlanes, lanes_addr,
):  # fmt: skip
    """:func:`full_step` of 2 x 2 x 2 hexahedra on blocks of ``_W`` cells (SIMD across cells).

    The same arithmetic as :func:`full_step` (results equal to round-off): the kinematics of
    each Gauss point (:func:`_lane_point_kinematics`), the face areas and the nodal forces
    (:func:`_lane_point_force`) run as loops over the lanes of a block, as in
    :func:`hex1_step`, and so does the strength update: the model's lane update
    (``strength.LANE_SIGNATURE``, one call for the block's ``LANES`` = 64 points, SIMD over
    them for the models that have one, else ``strength.point_lanes``: its pointwise update
    point by point). The pressure, energy, bulk viscosity, B-bar pressure mean and time step
    run cell by cell. A cell with a non-positive Jacobian at any point gives no force (its
    time step is 0) and is reported in ``err``.

    Args:
        update_addr ... dtcell: as :func:`full_step` with ``cells``: (nc, 8) int32 hexahedra
            (tensor-product order), ``dndxi``: (8, 8, 3), ``wq``: (8,); ``faces`` is not read:
            the faces are the constants :data:`HEX8_FACES` (read from the array at run time,
            the area loop stayed scalar).
        work: (nt, HEX8_WORK) float64 scratch (nt = ``fbuf.shape[0]``).
        lanes: (nt, HEX8_LANES) and hlanes: (nt, LANES, hist.shape[1]) float64
            scratch of the lane update (its points and their history rows).
        lanes_addr: (2,) int64 addresses of the lane update (``_numba_cache.function_address``
            with ``strength.LANE_SIGNATURE``).

    Returns:
        (internal energy, plastic work, bulk viscosity work) increments.
    """
    update_lanes = lanes_from_address(lanes_addr[0], lanes_addr[1])
    eos = pressure_from_address(eos_addr[0], eos_addr[1])
    nc = cells.shape[0]
    nt = fbuf.shape[0]
    e_int = 0.0
    e_pl = 0.0
    e_visc = 0.0
    for t in numba.prange(nt):
        fb = fbuf[t]
        fb[:, :] = 0.0
        sc = work[t]
        m = lanes[t]
        hl = hlanes[t]
        hdt = 0.5 * dt
        c0 = nc * t // nt
        c1 = nc * (t + 1) // nt
        dtm = math.inf
        dtc = -1
        for cb in range(c0, c1, _W):
            nk = min(_W, c1 - cb)
            # --- gather (the lanes past the range repeat its last cell) ---------------------
            for a in range(8):
                for k in range(_W):
                    na = cells[min(cb + k, c1 - 1), a]
                    sc[(_RX + a) * _W + k] = x[na, 0]
                    sc[(_RY + a) * _W + k] = x[na, 1]
                    sc[(_RZ + a) * _W + k] = x[na, 2]
                    sc[(_RVX + a) * _W + k] = v[na, 0]
                    sc[(_RVY + a) * _W + k] = v[na, 1]
                    sc[(_RVZ + a) * _W + k] = v[na, 2]
            for i in range(24 * _W):
                sc[_RMX * _W + i] = sc[_RX * _W + i] - hdt * sc[_RVX * _W + i]
            for i in range(2 * _W):
                sc[_R8BAD * _W + i] = 0.0  # the flags and the face areas
            # --- lanes: kinematics of the points, face areas, cell volumes ------------------
            for q in range(8):
                _lane_point_kinematics(sc, dndxi[q], wq[q], hdt, _R8Q + _Q8_ROWS * q)
            for k in range(_W):  # the faces of HEX8_FACES as constants: SIMD over the lanes
                sc[_R8AMAX * _W + k] = 0.5 * math.sqrt(
                    max(
                        max(_lane_area4(sc, k, 0, 1, 3, 2), _lane_area4(sc, k, 4, 5, 7, 6)),
                        max(_lane_area4(sc, k, 0, 1, 5, 4), _lane_area4(sc, k, 1, 3, 7, 5)),
                        max(_lane_area4(sc, k, 3, 2, 6, 7), _lane_area4(sc, k, 2, 0, 4, 6)),
                    )
                )
            for k in range(_W):
                volm = 0.0
                vol = 0.0
                trm = 0.0
                for q in range(8):
                    b = (_R8Q + _Q8_ROWS * q) * _W + k
                    dvq = sc[b + _Q8_DVM * _W]
                    volm += dvq
                    vol += sc[b + _Q8_DET * _W] * wq[q]
                    trm += (sc[b] + sc[b + 4 * _W] + sc[b + 8 * _W]) * dvq
                sc[_R8VOL * _W + k] = vol
                sc[_R8TRM * _W + k] = trm / volm
            # --- lanes: the points' d, w, density and state into the lane update's rows ------
            # the block's cells and points as views, indices from 0 (the lanes past the range
            # read the first cell): SIMD, where p[8 cb + lq] was scalar with index wraparound
            npts = 8 * nk
            pb = 8 * cb
            v0b = vol0[cb : cb + nk]
            eb = e[pb : pb + npts]
            sb = s[pb : pb + npts]
            hb = hist[pb : pb + npts]
            pv = p[pb : pb + npts]
            cv = csound[pb : pb + npts]
            _lane_points_in(sc, m, hl, nk, selective, rho0, v0b, wq, eb, sb, hb)
            if dt > 0.0:
                update_lanes(m, dt, props, hl, update_addr)
                de_int, de_pl = _lane_points_out(m, hl, npts, use_eos, eos, eprops, pc, bulk,
                                                 shear, dt, pv, eb, cv, sb, hb)  # fmt: skip
                e_int += de_int
                e_pl += de_pl
            rv = rate[pb : pb + npts]
            for lq in range(npts):
                rv[lq] = m[_M8TRD * LANES + lq]
            # --- cell by cell: bulk viscosity, B-bar, time step -----------------------------
            for k in range(nk):
                c = cb + k
                bad = sc[_R8BAD * _W + k] != 0.0
                if bad:
                    err[0] = c
                vol = sc[_R8VOL * _W + k]
                length = -1.0  # vol^(1/3), taken where the viscosity acts (tr d < 0) only
                cmax = 0.0
                rmin = math.inf
                for q in range(8):
                    b = (_R8Q + _Q8_ROWS * q) * _W + k
                    lq = 8 * k + q
                    trd = m[_M8TRD * LANES + lq]
                    qv = 0.0
                    if trd < 0.0:
                        if length < 0.0:
                            length = vol ** (1.0 / 3.0)
                        qv = _bulk_viscosity(trd, m[LRHO * LANES + lq], length, cv[lq], q1, q2)
                        e_visc -= qv * trd * m[_M8DV * LANES + lq] * dt
                    sc[b + _Q8_PQ * _W] = pv[lq] + qv
                    cmax = max(cmax, cv[lq])
                    rmin = min(rmin, trd)
                if selective and not bad:
                    # the mean pressure, the transpose of the mean volumetric rate (B-bar; see
                    # full_step)
                    pm = 0.0
                    for q in range(8):
                        b = (_R8Q + _Q8_ROWS * q) * _W + k
                        pm += sc[b + _Q8_PQ * _W] * sc[b + _Q8_DET * _W] * wq[q]
                    pm /= vol
                    for q in range(8):
                        sc[(_R8Q + _Q8_ROWS * q + _Q8_PQ) * _W + k] = pm
                # element time step on x^n (fenics_sph.fem.timestep)
                lc = 0.0 if bad else vol / sc[_R8AMAX * _W + k]
                dte = _element_dt(lc, cmax, rmin, q1, q2)
                if dte < dtm:
                    dtm = dte
                    dtc = c
            # --- lanes: sigma = s - (p + q) I, nodal forces ---------------------------------
            for q in range(8):
                for k in range(_W):
                    b = (_R8Q + _Q8_ROWS * q) * _W + k
                    lq = 8 * k + q
                    pq = sc[b + _Q8_PQ * _W]
                    sc[b] = m[LS * LANES + lq] - pq
                    sc[b + _W] = m[(LS + 1) * LANES + lq]
                    sc[b + 2 * _W] = m[(LS + 2) * LANES + lq]
                    sc[b + 3 * _W] = m[(LS + 3) * LANES + lq]
                    sc[b + 4 * _W] = m[(LS + 4) * LANES + lq] - pq
                    sc[b + 5 * _W] = m[(LS + 5) * LANES + lq]
                    sc[b + 6 * _W] = m[(LS + 6) * LANES + lq]
                    sc[b + 7 * _W] = m[(LS + 7) * LANES + lq]
                    sc[b + 8 * _W] = m[(LS + 8) * LANES + lq] - pq
            for i in range(24 * _W):
                sc[_R8FE * _W + i] = 0.0
            for q in range(8):
                _lane_point_force(sc, dndxi[q], _R8Q + _Q8_ROWS * q)
            # --- cell by cell: scatter (no force from a bad cell) ---------------------------
            for k in range(nk):
                if sc[_R8BAD * _W + k] != 0.0:
                    continue
                c = cb + k
                for a in range(8):
                    na = cells[c, a]
                    fb[na, 0] += sc[(_R8FE + 3 * a) * _W + k]
                    fb[na, 1] += sc[(_R8FE + 3 * a + 1) * _W + k]
                    fb[na, 2] += sc[(_R8FE + 3 * a + 2) * _W + k]
        dtmin[t] = dtm
        dtcell[t] = dtc
    return e_int, e_pl, e_visc


@numba.njit(cache=True, inline="always", error_model="numpy", fastmath=_FASTMATH)
def _det3_of(xe, dndxi, jac):
    nn = xe.shape[0]
    jac[:, :] = 0.0
    for a in range(nn):
        d0 = dndxi[a, 0]
        d1 = dndxi[a, 1]
        d2 = dndxi[a, 2]
        for i in range(3):
            xi = xe[a, i]
            jac[i, 0] += xi * d0
            jac[i, 1] += xi * d1
            jac[i, 2] += xi * d2
    return _det3(jac)


@jit_variants(min_size=FE_PARALLEL_MIN, cache=True, error_model="numpy", fastmath=_FASTMATH)
def neohooke_forces(x, x_ref, cells, dndxi, wq, mu, lmbda, s, p, fe, err, nchunk):
    """Total-Lagrangian compressible Neo-Hooke element force ``fe_a = -sum_q P_q G_aq dV0_q``.

    ``P = mu (F - F^-T) + lambda ln J F^-T`` (Bonet and Wood 2008, eq. 6.28), ``F = sum_a x_a
    (x) G_a`` with the reference gradients ``G`` recomputed from ``x_ref``. The stored energy is
    ``W = mu / 2 (tr C - 3) - mu ln J + lambda / 2 (ln J)^2``. ``s`` and ``p`` receive the Cauchy
    stress ``sigma = P F^T / J`` (deviator and pressure) for output.

    Args:
        x, x_ref: (n, 3) current and reference positions. cells: (nc, nn) int32.
        dndxi: (nq, nn, 3) reference gradients. wq: (nq,) weights. mu, lmbda: Lame constants.
        s: (nc * nq, 3, 3), p: (nc * nq,) outputs. fe: (nc, nn, 3) output. err: (1,) int64.

    Returns:
        The stored strain energy on these cells.
    """
    nc = cells.shape[0]
    nn = cells.shape[1]
    nq = wq.shape[0]
    nchunk = max(1, min(nc, nchunk))
    energy = 0.0
    for ch in numba.prange(nchunk):
        xe = np.empty((nn, 3))
        xr = np.empty((nn, 3))
        g0 = np.empty((nn, 3))
        jac = np.empty((3, 3))
        jinv = np.empty((3, 3))
        fm = np.empty((3, 3))
        finv = np.empty((3, 3))
        pk = np.empty((3, 3))
        c0 = nc * ch // nchunk
        c1 = nc * (ch + 1) // nchunk
        for c in range(c0, c1):
            for a in range(nn):
                na = cells[c, a]
                for i in range(3):
                    xe[a, i] = x[na, i]
                    xr[a, i] = x_ref[na, i]
                    fe[c, a, i] = 0.0
            for q in range(nq):
                det0 = _gradients(xr, dndxi[q], jac, jinv, g0)
                dv0 = det0 * wq[q]
                for i in range(3):
                    for j in range(3):
                        sfj = 0.0
                        for a in range(nn):
                            sfj += xe[a, i] * g0[a, j]
                        fm[i, j] = sfj
                jdet = _inv3(fm, finv)
                if not jdet > 0.0:
                    err[0] = c
                    break
                lnj = math.log(jdet)
                tr_c = 0.0
                for i in range(3):
                    for j in range(3):
                        tr_c += fm[i, j] * fm[i, j]
                        pk[i, j] = mu * (fm[i, j] - finv[j, i]) + lmbda * lnj * finv[j, i]
                energy += dv0 * (0.5 * mu * (tr_c - 3.0) - mu * lnj + 0.5 * lmbda * lnj * lnj)
                for a in range(nn):
                    for i in range(3):
                        fe[c, a, i] -= dv0 * (
                            pk[i, 0] * g0[a, 0] + pk[i, 1] * g0[a, 1] + pk[i, 2] * g0[a, 2]
                        )
                # Cauchy stress sigma = P F^T / J for output
                k = c * nq + q
                tr = 0.0
                for i in range(3):
                    for j in range(3):
                        sij = 0.0
                        for m in range(3):
                            sij += pk[i, m] * fm[j, m]
                        s[k, i, j] = sij / jdet
                    tr += s[k, i, i]
                p[k] = -tr / 3.0
                for i in range(3):
                    s[k, i, i] += p[k]
    return energy


@jit_variants(min_size=FE_PARALLEL_MIN, cache=True, error_model="numpy", fastmath=_FASTMATH)
def gather_forces(fe, node_ptr, node_elem, node_local, f):
    """Sum element forces per node (gather form): ``f[n] = sum fe[c, a]`` over the (c, a) of n.

    Args:
        fe: (nc, nn, 3) element forces.
        node_ptr: (n + 1,) int64 CSR offsets; node_elem, node_local: int32 cell and local index.
        f: (n, 3) output (overwritten).
    """
    n = node_ptr.shape[0] - 1
    for i in numba.prange(n):
        f0 = 0.0
        f1 = 0.0
        f2 = 0.0
        for k in range(node_ptr[i], node_ptr[i + 1]):
            c = node_elem[k]
            a = node_local[k]
            f0 += fe[c, a, 0]
            f1 += fe[c, a, 1]
            f2 += fe[c, a, 2]
        f[i, 0] = f0
        f[i, 1] = f1
        f[i, 2] = f2


@numba.njit(cache=True, inline="always", error_model="numpy", fastmath=_FASTMATH)
def _area(xa, xb, xc, xd):
    """Area of a (possibly warped) quadrilateral a-b-c-d: |(c - a) x (d - b)| / 2."""
    u0 = xc[0] - xa[0]
    u1 = xc[1] - xa[1]
    u2 = xc[2] - xa[2]
    w0 = xd[0] - xb[0]
    w1 = xd[1] - xb[1]
    w2 = xd[2] - xb[2]
    c0 = u1 * w2 - u2 * w1
    c1 = u2 * w0 - u0 * w2
    c2 = u0 * w1 - u1 * w0
    return 0.5 * math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
