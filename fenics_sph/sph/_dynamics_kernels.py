"""Numba pair loops of the SPH conservation equations (private: arrays and scalars only).

Notation (owned particle i, neighbour j, dx = x_i - x_j, r = |dx|):

* ``g_ij = grad_i W(dx, hbar_ij) = dtheta(r / hbar) / hbar^(d + 1) * dx / r`` (i's side), and
  ``g_ji = grad_j W(-dx, hbar_ji)`` (j's side). hbar_ij = h_i for the gather formulation and
  (h_i + h_j) / 2 for the averaged one, so ``g_ji = -g_ij`` whenever hbar is symmetric.
* ``G_ij = C_i g_ij`` with the renormalisation matrix ``C_i = B_i^{-T}``,
  ``B_i = sum_j (m_j / rho_i) (x_j - x_i) (x) g_ij`` (identity when not renormalised), so that
  the velocity gradient ``L_i = sum_j (m_j / rho_i) (v_j - v_i) (x) G_ij`` is exact for linear
  velocity fields.
* ``A_i = sigma_i / rho_i^2`` with ``sigma = -p I + s``.

Momentum ``dv_i/dt = sum_j m_j (A_i G_ij - A_j G_ji)``; energy
``de_i/dt = sigma_i : L_i / rho_i``; continuity ``drho_i/dt = -rho_i tr L_i``. The pair force
is antisymmetric under i <-> j, so linear momentum is conserved exactly (to round-off) for
every formulation whose lists are symmetric, and the stress work balances the kinetic energy
change of the semi-discrete system.

The ``form`` array holds per-particle flags: bit 0 = averaged hbar, bit 1 = renormalised,
bit 2 = grad-h (``C_i = I / Omega_i``, set by the driver from :func:`summation_density`).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from fenics_sph._numba_cache import (
    HELPER_OPTIONS,
    KERNEL_OPTIONS,
    THREADED_PARTICLE_MIN,
    jit_variants,
    numpy_twin,
)
from fenics_sph.materials.eos import pressure_from_address
from fenics_sph.materials.strength import update_from_address, update_point

AVERAGED = 1
RENORMALIZED = 2
GRADH = 4


@numba.njit(inline="always")
def _ihd1(hb: float, dim: int) -> float:
    """1 / hbar^(dim + 1)."""
    ih = 1.0 / hb
    if dim == 1:
        return ih * ih
    if dim == 2:
        return ih * ih * ih
    return ih * ih * ih * ih


@numba.njit(inline="always")
def _ihd(hb: float, dim: int) -> float:
    """1 / hbar^dim."""
    ih = 1.0 / hb
    if dim == 1:
        return ih
    if dim == 2:
        return ih * ih
    return ih * ih * ih


@numba.njit(**HELPER_OPTIONS)
def invert_transpose(b: np.ndarray, dim: int, out: np.ndarray) -> bool:
    """Write B^{-T} of the leading dim x dim block of ``b`` (3, 3) into ``out`` (3, 3).

    Returns False (and writes the identity) when B is singular to working precision, which
    happens for particles with too few neighbours (isolated or nearly so).
    """
    for a in range(3):
        for c in range(3):
            out[a, c] = 1.0 if a == c else 0.0
    if dim == 1:
        if abs(b[0, 0]) < 1e-12:
            return False
        out[0, 0] = 1.0 / b[0, 0]
        return True
    if dim == 2:
        det = b[0, 0] * b[1, 1] - b[0, 1] * b[1, 0]
        scale = abs(b[0, 0] * b[1, 1]) + abs(b[0, 1] * b[1, 0])
        if not abs(det) > 1e-12 * max(scale, 1e-300):
            return False
        idet = 1.0 / det
        # inverse = [[b11, -b01], [-b10, b00]] / det; out = inverse^T
        out[0, 0] = b[1, 1] * idet
        out[0, 1] = -b[1, 0] * idet
        out[1, 0] = -b[0, 1] * idet
        out[1, 1] = b[0, 0] * idet
        return True
    c00 = b[1, 1] * b[2, 2] - b[1, 2] * b[2, 1]
    c01 = b[1, 2] * b[2, 0] - b[1, 0] * b[2, 2]
    c02 = b[1, 0] * b[2, 1] - b[1, 1] * b[2, 0]
    det = b[0, 0] * c00 + b[0, 1] * c01 + b[0, 2] * c02
    scale = abs(b[0, 0] * c00) + abs(b[0, 1] * c01) + abs(b[0, 2] * c02)
    if not abs(det) > 1e-12 * max(scale, 1e-300):
        return False
    idet = 1.0 / det
    # cofactor matrix C_ac; inverse = C^T / det; inverse^T = C / det
    out[0, 0] = c00 * idet
    out[0, 1] = c01 * idet
    out[0, 2] = c02 * idet
    out[1, 0] = (b[0, 2] * b[2, 1] - b[0, 1] * b[2, 2]) * idet
    out[1, 1] = (b[0, 0] * b[2, 2] - b[0, 2] * b[2, 0]) * idet
    out[1, 2] = (b[0, 1] * b[2, 0] - b[0, 0] * b[2, 1]) * idet
    out[2, 0] = (b[0, 1] * b[1, 2] - b[0, 2] * b[1, 1]) * idet
    out[2, 1] = (b[0, 2] * b[1, 0] - b[0, 0] * b[1, 2]) * idet
    out[2, 2] = (b[0, 0] * b[1, 1] - b[0, 1] * b[1, 0]) * idet
    return True


# Packed particle layout read by the pair loops: one row of 16 float64 (two cache lines) per
# particle instead of seven arrays, so a neighbour costs two cache lines, not seven.
PK_X = 0  # x, y, z (padded with zeros below 3D, but see PK_IH)
PK_H = 3
PK_M = 4
PK_RHO = 5
PK_V = 6  # vx, vy, vz
PK_CS = 9
PK_A = 10  # A = sigma / rho^2: xx, yy, zz, xy, yz, xz
PK_WIDTH = 16
#: 1 / h, in 1D and 2D only: the slot of the missing z (a division less a pair of the pair loops)
PK_IH = 2


@numba.njit(inline="always")
def _pack_state(pk, i, x, h, rho, cs, s, p, dim):
    """Row i of the packed particles but m and v: position x_i (no shift), h, rho, c, A."""
    for c in range(dim):
        pk[i, PK_X + c] = x[i, c]
    pk[i, PK_H] = h[i]
    pk[i, PK_RHO] = rho[i]
    pk[i, PK_CS] = cs[i]
    ir2 = 1.0 / (rho[i] * rho[i])
    pk[i, PK_A + 0] = (s[i, 0, 0] - p[i]) * ir2
    pk[i, PK_A + 1] = (s[i, 1, 1] - p[i]) * ir2
    pk[i, PK_A + 2] = (s[i, 2, 2] - p[i]) * ir2
    pk[i, PK_A + 3] = 0.5 * (s[i, 0, 1] + s[i, 1, 0]) * ir2
    pk[i, PK_A + 4] = 0.5 * (s[i, 1, 2] + s[i, 2, 1]) * ir2
    pk[i, PK_A + 5] = 0.5 * (s[i, 0, 2] + s[i, 2, 0]) * ir2


def _pack_np(x, v, shift, m, h, rho, cs, s, p, start, n, pk):
    """NumPy twin of :func:`pack` (below ``numpy_max()`` rows)."""
    dim = x.shape[1]
    r = slice(start, n)
    xr = x[r]
    vr = v[r]
    pk[r, PK_X : PK_X + dim] = xr + shift * vr
    pk[r, PK_V : PK_V + dim] = vr
    pk[r, PK_V + dim : PK_V + 3] = 0.0
    pk[r, PK_X + dim : PK_X + 3] = 0.0
    if dim < 3:
        pk[r, PK_IH] = 1.0 / h[r]
    pk[r, PK_H] = h[r]
    pk[r, PK_M] = m[r]
    pk[r, PK_RHO] = rho[r]
    pk[r, PK_CS] = cs[r]
    ir2 = 1.0 / (rho[r] * rho[r])
    sr = s[r]
    pr = p[r]
    pk[r, PK_A + 0] = (sr[:, 0, 0] - pr) * ir2
    pk[r, PK_A + 1] = (sr[:, 1, 1] - pr) * ir2
    pk[r, PK_A + 2] = (sr[:, 2, 2] - pr) * ir2
    pk[r, PK_A + 3] = 0.5 * (sr[:, 0, 1] + sr[:, 1, 0]) * ir2
    pk[r, PK_A + 4] = 0.5 * (sr[:, 1, 2] + sr[:, 2, 1]) * ir2
    pk[r, PK_A + 5] = 0.5 * (sr[:, 0, 2] + sr[:, 2, 0]) * ir2


@numpy_twin(_pack_np)
@jit_variants(threaded_min_size=THREADED_PARTICLE_MIN)
def pack(x, v, shift, m, h, rho, cs, s, p, start, n, pk):
    """Fill the packed rows start..n-1 of pk (rows, PK_WIDTH): x + shift v, h, m, rho, v, c, A.

    Below 3D the z slot holds 1 / h (:data:`PK_IH`) and the other padded x slot (1D) zero.

    :func:`advance_state` repacks the rows it updates itself, so after it only the ghost rows
    need this pass.
    """
    dim = x.shape[1]
    for i in numba.prange(start, n):
        _pack_state(pk, i, x, h, rho, cs, s, p, dim)
        ih = 1.0 / h[i]
        for c in range(3):
            if c < dim:
                pk[i, PK_X + c] = x[i, c] + shift * v[i, c]
                pk[i, PK_V + c] = v[i, c]
            else:
                pk[i, PK_X + c] = ih if PK_X + c == PK_IH else 0.0
                pk[i, PK_V + c] = 0.0
        pk[i, PK_M] = m[i]


@numba.njit(inline="always")
def _pair_terms(dtheta, dim, support, pk, form, j, xi0, xi1, xi2, hi, ihi, ihd1_i, avg_i):
    """The geometry and both kernel-gradient factors of the pair (i, j) of the pair loops.

    Returns (live, d0, d1, d2, r2, fij, fji, hav): d = x_i - x_j (zero beyond ``dim``, which
    the per-dimension kernels pass as a constant), r2 = |d|^2, hav the mean h, f_ij =
    dtheta(r / hbar_ij) / hbar_ij^(d+1) / r with i's hbar (h_i, or hav when averaged) and f_ji
    with j's; ``live`` is False for coincident particles and pairs beyond both supports.
    """
    d0 = xi0 - pk[j, 0]
    d1 = xi1 - pk[j, 1] if dim > 1 else 0.0
    d2 = xi2 - pk[j, 2] if dim > 2 else 0.0
    r2 = d0 * d0 + d1 * d1 + d2 * d2
    hj = pk[j, PK_H]
    # every hbar of the pair is at most max(h_i, h_j): beyond that support both factors are 0
    # (a quarter of the list entries in 2D, a third in 3D are the Verlet skin's), so such a
    # pair costs no square root, division or kernel call
    rmax = support * max(hi, hj)
    if r2 == 0.0 or r2 >= rmax * rmax:
        return False, d0, d1, d2, r2, 0.0, 0.0, 0.0
    r = math.sqrt(r2)
    ir = 1.0 / r
    hav = 0.5 * (hi + hj)
    if avg_i:
        hb = hav
        q = r / hav
        fij = dtheta(q, dim) * _ihd1(hav, dim) * ir if q < support else 0.0
    else:
        hb = hi
        q = r * ihi
        fij = dtheta(q, dim) * ihd1_i * ir if q < support else 0.0
    avg_j = (form[j] & AVERAGED) != 0
    hbj = hav if avg_j else hj
    if hbj == hb:
        fji = fij
    elif dim < 3 and not avg_j:
        ihj = pk[j, PK_IH]  # 1 / h_j, packed: no division
        q = r * ihj
        fji = dtheta(q, dim) * (ihj * ihj * (ihj if dim == 2 else 1.0)) * ir if q < support else 0.0
    else:
        q = r / hbj
        fji = dtheta(q, dim) * _ihd1(hbj, dim) * ir if q < support else 0.0
    return not (fij == 0.0 and fji == 0.0), d0, d1, d2, r2, fij, fji, hav


@numba.njit(inline="always")
def _stress_pair(
    dim, ai00, ai11, ai22, ai01, ai12, ai02, gi0, gi1, gi2,
    aj00, aj11, aj22, aj01, aj12, aj02, gj0, gj1, gj2,
):  # fmt: skip
    """X = A_i G_ij + A_j (-G_ji) for symmetric A, the padded terms left out below 3D.

    Below 3D the components of G beyond ``dim`` are zeros, but ``a * 0.0`` does not fold
    without the no-NaN/no-inf flags the kernels do not set: the sums name only the live terms.
    """
    x0 = ai00 * gi0 + aj00 * gj0
    x1 = 0.0
    x2 = 0.0
    if dim > 1:
        x0 += ai01 * gi1 + aj01 * gj1
        x1 = ai01 * gi0 + ai11 * gi1 + aj01 * gj0 + aj11 * gj1
    if dim > 2:
        x0 += ai02 * gi2 + aj02 * gj2
        x1 += ai12 * gi2 + aj12 * gj2
        x2 = ai02 * gi0 + ai12 * gi1 + ai22 * gi2 + aj02 * gj0 + aj12 * gj1 + aj22 * gj2
    return x0, x1, x2


def vgrad_width(dim: int) -> int:
    """Scratch slots per row of the velocity-gradient pass: L's dim^2, then B's upper triangle."""
    return dim * dim + dim * (dim + 1) // 2


def _make_velocity_gradient(DIM: int, NEED_B: bool):
    """The velocity-gradient pass for one dimension (the padded components fold away below 3D).

    ``NEED_B``: some particle is renormalised and the loop sums the B matrices; a compile-time
    constant, so each kernel compiles one of the two loops.

    Scratch layout per row: raw_ab at a * DIM + b, then B_00, B_01, (B_02,) B_11, (B_12, B_22).
    """
    NB = vgrad_width(DIM)
    B00 = DIM * DIM
    B01 = B00 + 1
    B02 = B00 + 2
    B11 = B00 + DIM
    B12 = B00 + DIM + 1
    B22 = B00 + 2 * DIM - 1

    @jit_variants()
    def kernel(
        dtheta, support, pk, form, active, offsets, indices, n_owned, need_b, buf, lgrad, cmat,
        heat, adiss, vlast, vel, kick, dt, edot, evisc, mass,
    ):  # pragma: no cover - jitted  # fmt: skip
        for i in numba.prange(n_owned):
            if not active[i]:
                continue
            tid = numba.uint64(numba.get_thread_id())  # (unsigned: see j below)
            r00 = r01 = r02 = r10 = r11 = r12 = r20 = r21 = r22 = 0.0
            b00 = b01 = b02 = b11 = b12 = b22 = 0.0
            fi = form[i]
            avg_i = (fi & AVERAGED) != 0
            xi0 = pk[i, 0]
            xi1 = pk[i, 1]
            xi2 = pk[i, 2]
            vi0 = pk[i, PK_V]
            vi1 = pk[i, PK_V + 1]
            vi2 = pk[i, PK_V + 2]
            hi = pk[i, PK_H]
            mi = pk[i, PK_M]
            ihi = 1.0 / hi
            ihd1_i = _ihd1(hi, DIM)
            # NEED_B is a compile-time constant: without renormalised particles the B sums
            # below are pruned from the compiled loop (0.92x the time of the loop with them)
            for k in range(numba.uint64(offsets[i]), numba.uint64(offsets[i + 1])):
                jj = indices[k]
                j = numba.uint64(jj)  # (an unsigned index: no negative-index wraparound)
                if not active[j]:
                    continue
                live, d0, d1, d2, _r2, fij, fji, _hav = _pair_terms(
                    dtheta, DIM, support, pk, form, j, xi0, xi1, xi2, hi, ihi, ihd1_i, avg_i
                )
                if not live:
                    continue
                u0 = pk[j, PK_V] - vi0
                u1 = pk[j, PK_V + 1] - vi1 if DIM > 1 else 0.0
                u2 = pk[j, PK_V + 2] - vi2 if DIM > 2 else 0.0
                # u (x) d once for both sides (the zero products fold away below 3D)
                o00 = u0 * d0
                o01 = u0 * d1
                o02 = u0 * d2
                o10 = u1 * d0
                o11 = u1 * d1
                o12 = u1 * d2
                o20 = u2 * d0
                o21 = u2 * d1
                o22 = u2 * d2
                wi = pk[j, PK_M] * fij
                wj = mi * fji
                owned_j = jj < n_owned
                r00 += wi * o00
                r01 += wi * o01
                r02 += wi * o02
                r10 += wi * o10
                r11 += wi * o11
                r12 += wi * o12
                r20 += wi * o20
                r21 += wi * o21
                r22 += wi * o22
                # buf[tid, j, c], not a row view: a view per pair costs a reference count
                if owned_j:
                    buf[tid, j, 0] += wj * o00
                    if DIM > 1:
                        buf[tid, j, 1] += wj * o01
                        buf[tid, j, DIM] += wj * o10
                        buf[tid, j, DIM + 1] += wj * o11
                    if DIM > 2:
                        buf[tid, j, 2] += wj * o02
                        buf[tid, j, 5] += wj * o12
                        buf[tid, j, 6] += wj * o20
                        buf[tid, j, 7] += wj * o21
                        buf[tid, j, 8] += wj * o22
                if NEED_B:
                    c00 = d0 * d0
                    c01 = d0 * d1
                    c02 = d0 * d2
                    c11 = d1 * d1
                    c12 = d1 * d2
                    c22 = d2 * d2
                    b00 -= wi * c00
                    b01 -= wi * c01
                    b02 -= wi * c02
                    b11 -= wi * c11
                    b12 -= wi * c12
                    b22 -= wi * c22
                    if owned_j:
                        buf[tid, j, B00] -= wj * c00
                        if DIM > 1:
                            buf[tid, j, B01] -= wj * c01
                            buf[tid, j, B11] -= wj * c11
                        if DIM > 2:
                            buf[tid, j, B02] -= wj * c02
                            buf[tid, j, B12] -= wj * c12
                            buf[tid, j, B22] -= wj * c22
            buf[tid, i, 0] += r00
            buf[tid, i, B00] += b00
            if DIM > 1:
                buf[tid, i, 1] += r01
                buf[tid, i, DIM] += r10
                buf[tid, i, DIM + 1] += r11
                buf[tid, i, B01] += b01
                buf[tid, i, B11] += b11
            if DIM > 2:
                buf[tid, i, 2] += r02
                buf[tid, i, 5] += r12
                buf[tid, i, 6] += r20
                buf[tid, i, 7] += r21
                buf[tid, i, 8] += r22
                buf[tid, i, B02] += b02
                buf[tid, i, B12] += b12
                buf[tid, i, B22] += b22
        nt = buf.shape[0]
        nsing = 0
        vsum = 0.0
        rk = kick / dt if heat else 0.0
        for i in numba.prange(n_owned):
            # the threads' sums gathered in thread 0's row, every row zeroed after use
            for t in range(1, nt):
                for c in range(NB):
                    buf[0, i, c] += buf[t, i, c]
                    buf[t, i, c] = 0.0
            act = active[i]
            ren = act and (form[i] & RENORMALIZED) != 0
            gh = act and not ren and (form[i] & GRADH) != 0
            if NEED_B:  # (compile-time: ren is never true without renormalised particles)
                if ren:
                    irho = 1.0 / pk[i, PK_RHO]
                    b = np.zeros((3, 3))
                    b[0, 0] = buf[0, i, B00] * irho
                    if DIM > 1:
                        b[0, 1] = b[1, 0] = buf[0, i, B01] * irho
                        b[1, 1] = buf[0, i, B11] * irho
                    if DIM > 2:
                        b[0, 2] = b[2, 0] = buf[0, i, B02] * irho
                        b[1, 2] = b[2, 1] = buf[0, i, B12] * irho
                        b[2, 2] = buf[0, i, B22] * irho
                    if not invert_transpose(b, DIM, cmat[i]):  # identity when singular
                        nsing += 1
                elif not gh:
                    # (without renormalised particles C stays the identity it was made: the owned
                    # rows are never written otherwise)
                    for a in range(3):
                        for c in range(3):
                            cmat[i, a, c] = 1.0 if a == c else 0.0
            irho = 1.0 / pk[i, PK_RHO] if act else 0.0
            # L = raw C^T (= raw B^{-1}), zero for inactive particles; the rows and columns
            # beyond DIM stay the zeros they were made
            for a in range(DIM):
                for e in range(DIM):
                    val = 0.0
                    if NEED_B and ren:
                        for f in range(DIM):
                            val += buf[0, i, a * DIM + f] * cmat[i, e, f]
                    elif gh:  # C = I / Omega
                        val = buf[0, i, a * DIM + e] * cmat[i, 0, 0]
                    else:
                        val = buf[0, i, a * DIM + e]
                    lgrad[i, a, e] = val * irho
            for c in range(NB):
                buf[0, i, c] = 0.0
            if heat:  # pair_heat's row (the same arithmetic), then the viscous power's term
                ch = 0.0
                for k in range(adiss.shape[1]):
                    ch += adiss[i, k] * (vel[i, k] - vlast[i, k])
                ch *= -0.5 * kick / dt
                share = min(max(evisc[i] / edot[i], 0.0), 1.0) if edot[i] != 0.0 else 1.0
                edot[i] = rk * edot[i] + ch
                evisc[i] = rk * evisc[i] + share * ch
                if act:
                    vsum += mass[i] * evisc[i]
        return nsing, vsum

    return kernel


_VELOCITY_GRADIENT = {
    (dim, need_b): _make_velocity_gradient(dim, need_b)
    for dim in (1, 2, 3)
    for need_b in (False, True)
}


def velocity_gradient_half(
    dtheta, dim, support, pk, form, active, offsets, indices, n_owned, need_b, buf, lgrad, cmat,
    heat=None,
):  # fmt: skip
    """Velocity gradient L_i (and renormalisation matrices C_i) of the owned particles.

    L_i = sum_j (m_j / rho_i) (v_j - v_i) (x) C_i g_ij over half lists, each pair's kernel
    gradient evaluated once. With u = v_j - v_i and d = x_i - x_j, the pair adds
    ``m_j f_ij u (x) d`` to i's raw sum and ``m_i f_ji u (x) d`` to j's, and
    ``-m_j f_ij d (x) d`` / ``-m_i f_ji d (x) d`` to their (symmetric) renormalisation
    matrices, where ``f_ij = dtheta(r / hbar_ij) / hbar_ij^(d+1) / r`` (hbar_ij = h_i for
    gather, the mean h for averaged particles). Ghost neighbours (j >= n_owned) receive
    nothing. One compiled kernel per dimension: below 3D the padded components cost nothing.
    This pass is also the public :func:`~fenics_sph.sph.approximation.velocity_gradient`,
    whose module docstring says why the weights are m_j / rho_i (the stress power is then the
    exact adjoint of :func:`forces`, for every formulation).

    Args:
        dtheta: jitted kernel derivative dtheta(q, d).
        dim: the space dimension (1, 2, 3).
        pk: (n, PK_WIDTH) packed particles (owned and ghosts), see :func:`pack`.
        form: (n,) int8 formulation flags (AVERAGED, RENORMALIZED bits).
        active: (n,) bool.
        offsets, indices: half lists of the owned particles (:func:`half_lists`).
        need_b: whether any particle is renormalised (else the B sums are skipped).
        buf: (n_threads, n_owned, >= vgrad_width(dim)) float64 scratch, zero on entry and left
            zero on exit.
        lgrad: (n_owned, 3, 3) output, L_ab = d v_a / d x_b; the rows and columns beyond dim
            are not written (the caller keeps them zero).
        cmat: (n, 3, 3) for the owned rows: C_i of the renormalised particles and the identity
            of the others; the caller makes it the identity, and with ``need_b`` False it is
            not written at all.

        heat: None, or ``(adiss, vlast, v, kick, dt, edot, evisc, m, out)``: the driver's
            :func:`pair_heat` of the rows ``[0, n_owned)`` in the same pass (after the rows' L:
            it reads none of this pass's inputs), and ``out[0]`` = sum over the active rows of
            ``m_i evisc_i`` after it (the viscous power, :func:`masked_dot` in the same order
            on one thread): two serial passes a step less.

    Returns:
        The number of renormalised particles whose B matrix was singular (C set to identity).
    """
    if buf.shape[2] < vgrad_width(dim):
        raise ValueError(f"velocity_gradient_half: {dim}D needs {vgrad_width(dim)} scratch "
                         f"slots a row, got {buf.shape[2]}")  # fmt: skip
    if heat is None:
        e2, e1 = np.empty((0, dim)), np.empty(0)
        heat = (e2, e2, e2, 0.0, 1.0, e1, e1, e1, None)
        on = False
    else:
        on = True
    adiss, vlast, v, kick, dt, edot, evisc, m, out = heat
    nsing, vsum = _VELOCITY_GRADIENT[dim, bool(need_b)](
        dtheta, support, pk, form, active, offsets, indices, n_owned, need_b, buf, lgrad, cmat,
        on, adiss, vlast, v, kick, dt, edot, evisc, m,
    )  # fmt: skip
    if out is not None:
        out[0] = vsum
    return nsing


@jit_variants()
def half_lists(offsets, indices, n_owned):
    """Each pair once: the neighbours j > i of every owned i, plus all its ghosts (j >= n_owned).

    Needs symmetric full lists (j in N(i) exactly when i in N(j) among owned particles), which
    the driver builds. Returns CSR (offsets (n_owned + 1,) int64, indices int32).
    """
    cnt = np.zeros(n_owned, np.int64)
    for i in numba.prange(n_owned):
        c = 0
        for k in range(offsets[i], offsets[i + 1]):
            if indices[k] > i:
                c += 1
        cnt[i] = c
    off = np.zeros(n_owned + 1, np.int64)
    for i in range(n_owned):
        off[i + 1] = off[i] + cnt[i]
    idx = np.empty(off[n_owned], np.int32)
    for i in numba.prange(n_owned):
        c = off[i]
        for k in range(offsets[i], offsets[i + 1]):
            j = indices[k]
            if j > i:
                idx[c] = j
                c += 1
    return off, idx


_BIG = 1.7976931348623157e308  # DBL_MAX


def forces_width(dim: int) -> int:
    """Scratch slots per row of the force pass.

    Acceleration, heating, viscous heating, mu max, the dissipative (viscous and artificial
    stress) part of the acceleration and the conduction heating.
    """
    return 2 * dim + 4


def _make_forces(DIM: int, PLAIN: bool):
    """The force pass for one dimension (the padded components fold away below 3D).

    ``PLAIN``: the run has no renormalised or grad-h particle, no artificial stress and no
    conduction, and the pair loop leaves their terms out (fewer live values: the general loop
    spilled registers, 0.82x its time on the 2D dam break). A compile-time constant, so each
    kernel compiles one of the two loops: a run pays the first-run compile of the one it uses.
    """
    ED = DIM
    EV = DIM + 1
    MU = DIM + 2
    AD = DIM + 3
    CD = 2 * DIM + 3
    NB = forces_width(DIM)

    @jit_variants()
    def kernel(
        theta, dtheta, support, pk, cmat, form, active, offsets, indices, n_owned, alpha, beta,
        eps_visc, rstress, as_n, as_dp, buf, acc, edot, evisc, mu_max, adiss, alpha_u, eint,
        pres, econd, force, vlast,
    ):  # pragma: no cover - jitted  # fmt: skip
        use_as = as_n > 0.0
        put_f = force.shape[0] > 0  # (the caller's m a and v rows: no passes of its own)
        use_cd = alpha_u > 0.0
        use_av = alpha > 0.0 or beta > 0.0
        nt = buf.shape[0]
        nbad = 0
        # buf arrives zeroed (the reduction below zeroes what it reads): one parallel region less
        for i in numba.prange(n_owned):
            if not active[i]:
                continue
            tid = numba.uint64(numba.get_thread_id())  # (unsigned: see j below)
            a0 = 0.0
            a1 = 0.0
            a2 = 0.0
            ed = 0.0
            ev = 0.0
            mumax = 0.0
            b0 = 0.0
            b1 = 0.0
            b2 = 0.0
            cd = 0.0
            fi = form[i]
            avg_i = (fi & AVERAGED) != 0
            ren_i = (fi & (RENORMALIZED | GRADH)) != 0
            ai00 = pk[i, PK_A]
            ai11 = pk[i, PK_A + 1]
            ai22 = pk[i, PK_A + 2]
            ai01 = pk[i, PK_A + 3]
            ai12 = pk[i, PK_A + 4]
            ai02 = pk[i, PK_A + 5]
            xi0 = pk[i, 0]
            xi1 = pk[i, 1]
            xi2 = pk[i, 2]
            vi0 = pk[i, PK_V]
            vi1 = pk[i, PK_V + 1]
            vi2 = pk[i, PK_V + 2]
            hi = pk[i, PK_H]
            ihi = 1.0 / hi
            ihd1_i = _ihd1(hi, DIM)
            csi = pk[i, PK_CS]
            rhoi = pk[i, PK_RHO]
            mi = pk[i, PK_M]
            ei = eint[i] if use_cd else 0.0
            pi = pres[i] if use_cd else 0.0
            if PLAIN:
                # the common fluid pass (no renormalisation, grad-h, artificial stress or
                # conduction in the run): the same arithmetic as the general loop below
                # with its rare terms' loads, branches and live values out of the hot loop
                for k in range(numba.uint64(offsets[i]), numba.uint64(offsets[i + 1])):
                    jj = indices[k]
                    j = numba.uint64(jj)  # (an unsigned index: no negative-index wraparound)
                    if not active[j]:
                        continue
                    live, d0, d1, d2, r2, fij, fji, hav = _pair_terms(
                        dtheta, DIM, support, pk, form, j, xi0, xi1, xi2, hi, ihi, ihd1_i, avg_i
                    )
                    if not live:
                        continue
                    gi0 = fij * d0
                    gi1 = fij * d1
                    gi2 = fij * d2
                    gj0 = fji * d0
                    gj1 = fji * d1
                    gj2 = fji * d2
                    aj00 = pk[j, PK_A]
                    aj11 = pk[j, PK_A + 1]
                    aj22 = pk[j, PK_A + 2]
                    aj01 = pk[j, PK_A + 3]
                    aj12 = pk[j, PK_A + 4]
                    aj02 = pk[j, PK_A + 5]
                    x0, x1, x2 = _stress_pair(
                        DIM, ai00, ai11, ai22, ai01, ai12, ai02, gi0, gi1, gi2,
                        aj00, aj11, aj22, aj01, aj12, aj02, gj0, gj1, gj2,
                    )  # fmt: skip
                    mj = pk[j, PK_M]
                    owned_j = jj < n_owned
                    if use_av:
                        fbar = 0.5 * (fij + fji)
                        u0 = vi0 - pk[j, PK_V]
                        u1 = vi1 - pk[j, PK_V + 1] if DIM > 1 else 0.0
                        u2 = vi2 - pk[j, PK_V + 2] if DIM > 2 else 0.0
                        ux = u0 * d0 + u1 * d1 + u2 * d2
                        mu = hav * min(ux, 0.0) / (r2 + eps_visc * hav * hav)
                        cbar = 0.5 * (csi + pk[j, PK_CS])
                        pi_ij = 2.0 * (-alpha * cbar * mu + beta * mu * mu) / (rhoi + pk[j, PK_RHO])
                        tv = pi_ij * fbar
                        y0 = 0.0 - tv * d0
                        y1 = 0.0 - tv * d1
                        y2 = 0.0 - tv * d2
                        evp = 0.5 * tv * ux
                        x0 += y0
                        x1 += y1
                        x2 += y2
                        ev += mj * evp
                        mumax = max(mumax, -mu)
                        b0 += mj * y0
                        if DIM > 1:
                            b1 += mj * y1
                        if DIM > 2:
                            b2 += mj * y2
                        if owned_j:
                            buf[tid, j, EV] += mi * evp
                            buf[tid, j, MU] = max(buf[tid, j, MU], -mu)
                            buf[tid, j, AD] -= mi * y0
                            if DIM > 1:
                                buf[tid, j, AD + 1] -= mi * y1
                            if DIM > 2:
                                buf[tid, j, AD + 2] -= mi * y2
                    a0 += mj * x0
                    if DIM > 1:
                        a1 += mj * x1
                    if DIM > 2:
                        a2 += mj * x2
                    if owned_j:
                        buf[tid, j, 0] -= mi * x0
                        if DIM > 1:
                            buf[tid, j, 1] -= mi * x1
                        if DIM > 2:
                            buf[tid, j, 2] -= mi * x2
            else:
                for k in range(numba.uint64(offsets[i]), numba.uint64(offsets[i + 1])):
                    jj = indices[k]
                    j = numba.uint64(jj)  # (an unsigned index: no negative-index wraparound)
                    if not active[j]:
                        continue
                    live, d0, d1, d2, r2, fij, fji, hav = _pair_terms(
                        dtheta, DIM, support, pk, form, j, xi0, xi1, xi2, hi, ihi, ihd1_i, avg_i
                    )
                    if not live:
                        continue
                    fj = form[j]
                    # G_ij = C_i g_ij, g_ij = fij d
                    if ren_i:
                        gi0 = fij * (cmat[i, 0, 0] * d0 + cmat[i, 0, 1] * d1 + cmat[i, 0, 2] * d2)
                        gi1 = fij * (cmat[i, 1, 0] * d0 + cmat[i, 1, 1] * d1 + cmat[i, 1, 2] * d2)
                        gi2 = fij * (cmat[i, 2, 0] * d0 + cmat[i, 2, 1] * d1 + cmat[i, 2, 2] * d2)
                    else:
                        gi0 = fij * d0
                        gi1 = fij * d1
                        gi2 = fij * d2
                    # -G_ji = C_j (fji d)
                    if (fj & (RENORMALIZED | GRADH)) != 0:
                        gj0 = fji * (cmat[j, 0, 0] * d0 + cmat[j, 0, 1] * d1 + cmat[j, 0, 2] * d2)
                        gj1 = fji * (cmat[j, 1, 0] * d0 + cmat[j, 1, 1] * d1 + cmat[j, 1, 2] * d2)
                        gj2 = fji * (cmat[j, 2, 0] * d0 + cmat[j, 2, 1] * d1 + cmat[j, 2, 2] * d2)
                    else:
                        gj0 = fji * d0
                        gj1 = fji * d1
                        gj2 = fji * d2
                    aj00 = pk[j, PK_A]
                    aj11 = pk[j, PK_A + 1]
                    aj22 = pk[j, PK_A + 2]
                    aj01 = pk[j, PK_A + 3]
                    aj12 = pk[j, PK_A + 4]
                    aj02 = pk[j, PK_A + 5]
                    # X_ij = A_i G_ij - A_j G_ji (antisymmetric in i, j)
                    x0, x1, x2 = _stress_pair(
                        DIM, ai00, ai11, ai22, ai01, ai12, ai02, gi0, gi1, gi2,
                        aj00, aj11, aj22, aj01, aj12, aj02, gj0, gj1, gj2,
                    )  # fmt: skip
                    # symmetric kernel gradient for the dissipative terms: gbar = (g_ij - g_ji) / 2
                    fbar = 0.5 * (fij + fji)
                    u0 = vi0 - pk[j, PK_V]
                    u1 = vi1 - pk[j, PK_V + 1] if DIM > 1 else 0.0
                    u2 = vi2 - pk[j, PK_V + 2] if DIM > 2 else 0.0
                    ux = u0 * d0 + u1 * d1 + u2 * d2
                    evp = 0.0
                    edp = 0.0
                    mu = 0.0
                    y0 = 0.0  # the dissipative part of X_ij
                    y1 = 0.0
                    y2 = 0.0
                    if use_av:
                        # branch-free (mu = 0 for receding pairs): approach is a coin toss per pair
                        # and a mispredicted branch cost more than the arithmetic
                        mu = hav * min(ux, 0.0) / (r2 + eps_visc * hav * hav)
                        cbar = 0.5 * (csi + pk[j, PK_CS])
                        pi_ij = 2.0 * (-alpha * cbar * mu + beta * mu * mu) / (rhoi + pk[j, PK_RHO])
                        tv = pi_ij * fbar
                        y0 -= tv * d0
                        y1 -= tv * d1
                        y2 -= tv * d2
                        evp = 0.5 * tv * ux
                    if use_as:
                        wdp = theta(as_dp[i] / hav, DIM)
                        if wdp > 0.0:
                            ff = theta(math.sqrt(r2) / hav, DIM) / wdp
                            ff = ff**as_n
                            r00 = rstress[i, 0, 0] + rstress[j, 0, 0]
                            r01 = rstress[i, 0, 1] + rstress[j, 0, 1]
                            r02 = rstress[i, 0, 2] + rstress[j, 0, 2]
                            r11 = rstress[i, 1, 1] + rstress[j, 1, 1]
                            r12 = rstress[i, 1, 2] + rstress[j, 1, 2]
                            r22 = rstress[i, 2, 2] + rstress[j, 2, 2]
                            t0 = ff * fbar * (r00 * d0 + r01 * d1 + r02 * d2)
                            t1 = ff * fbar * (r01 * d0 + r11 * d1 + r12 * d2)
                            t2 = ff * fbar * (r02 * d0 + r12 * d1 + r22 * d2)
                            y0 += t0
                            y1 += t1
                            y2 += t2
                            edp = -0.5 * (u0 * t0 + u1 * t1 + u2 * t2)
                    x0 += y0
                    x1 += y1
                    x2 += y2
                    mj = pk[j, PK_M]
                    ecp = 0.0
                    if use_cd:
                        # Price (2008): alpha_u v_sig (e_i - e_j) / rho_ij (x_ij / r) . gbar_ij
                        rhob = 0.5 * (rhoi + pk[j, PK_RHO])
                        vsu = math.sqrt(abs(pi - pres[j]) / rhob)
                        ecp = alpha_u * vsu * (ei - eint[j]) / rhob * fbar * math.sqrt(r2)
                        cd += mj * ecp
                    a0 += mj * x0
                    if DIM > 1:
                        a1 += mj * x1
                    if DIM > 2:
                        a2 += mj * x2
                    ev += mj * evp
                    ed += mj * edp
                    mumax = max(mumax, -mu)
                    b0 += mj * y0
                    if DIM > 1:
                        b1 += mj * y1
                    if DIM > 2:
                        b2 += mj * y2
                    if jj < n_owned:  # buf[tid, j, c], not a row view (a reference count a pair)
                        buf[tid, j, 0] -= mi * x0
                        if DIM > 1:
                            buf[tid, j, 1] -= mi * x1
                        if DIM > 2:
                            buf[tid, j, 2] -= mi * x2
                        if use_as:  # (the heating slots only when a term can heat)
                            buf[tid, j, ED] += mi * edp
                        if use_av:
                            buf[tid, j, EV] += mi * evp
                            buf[tid, j, MU] = max(buf[tid, j, MU], -mu)
                        if use_cd:
                            buf[tid, j, CD] -= mi * ecp
                        if use_av or use_as:
                            buf[tid, j, AD] -= mi * y0
                            if DIM > 1:
                                buf[tid, j, AD + 1] -= mi * y1
                            if DIM > 2:
                                buf[tid, j, AD + 2] -= mi * y2
            buf[tid, i, 0] += a0
            if DIM > 1:
                buf[tid, i, 1] += a1
            if DIM > 2:
                buf[tid, i, 2] += a2
            buf[tid, i, ED] += ed
            buf[tid, i, EV] += ev
            buf[tid, i, MU] = max(buf[tid, i, MU], mumax)
            buf[tid, i, AD] += b0
            buf[tid, i, CD] += cd
            if DIM > 1:
                buf[tid, i, AD + 1] += b1
            if DIM > 2:
                buf[tid, i, AD + 2] += b2
        for i in numba.prange(n_owned):
            s0 = 0.0
            s1 = 0.0
            s2 = 0.0
            se = 0.0
            sv = 0.0
            sm = 0.0
            q0 = 0.0
            q1 = 0.0
            q2 = 0.0
            sc = 0.0
            for t in range(nt):
                s0 += buf[t, i, 0]
                if DIM > 1:
                    s1 += buf[t, i, 1]
                if DIM > 2:
                    s2 += buf[t, i, 2]
                se += buf[t, i, ED]
                sc += buf[t, i, CD]
                sv += buf[t, i, EV]
                sm = max(sm, buf[t, i, MU])
                q0 += buf[t, i, AD]
                if DIM > 1:
                    q1 += buf[t, i, AD + 1]
                if DIM > 2:
                    q2 += buf[t, i, AD + 2]
                for c in range(NB):
                    buf[t, i, c] = 0.0
            if not active[i]:
                s0 = s1 = s2 = se = sv = sm = q0 = q1 = q2 = sc = 0.0
            adiss[i, 0] = q0
            if DIM > 1:
                adiss[i, 1] = q1
            if DIM > 2:
                adiss[i, 2] = q2
            acc[i, 0] = s0
            if DIM > 1:
                acc[i, 1] = s1
            if DIM > 2:
                acc[i, 2] = s2
            edot[i] = se + sv
            evisc[i] = sv
            mu_max[i] = sm
            econd[i] = sc
            if put_f:
                mi = pk[i, PK_M]
                f0 = mi * s0
                force[i, 0] = f0
                vlast[i, 0] = pk[i, PK_V]
                # first_bad's sweep on the packed row (x, v, rho as the state has them) and f:
                # |a| <= DBL_MAX is false for inf and NaN, and folds under no flag the kernels set
                rho_i = pk[i, PK_RHO]
                good = (rho_i > 0.0) & (rho_i <= _BIG) & (abs(eint[i]) <= _BIG)
                good &= (abs(pk[i, 0]) <= _BIG) & (abs(pk[i, PK_V]) <= _BIG) & (abs(f0) <= _BIG)
                if DIM > 1:
                    f1 = mi * s1
                    force[i, 1] = f1
                    vlast[i, 1] = pk[i, PK_V + 1]
                    good &= (abs(pk[i, 1]) <= _BIG) & (abs(pk[i, PK_V + 1]) <= _BIG)
                    good &= abs(f1) <= _BIG
                if DIM > 2:
                    f2 = mi * s2
                    force[i, 2] = f2
                    vlast[i, 2] = pk[i, PK_V + 2]
                    good &= (abs(pk[i, 2]) <= _BIG) & (abs(pk[i, PK_V + 2]) <= _BIG)
                    good &= abs(f2) <= _BIG
                if not good:
                    nbad += 1
        return nbad

    return kernel


_FORCES = {(dim, plain): _make_forces(dim, plain) for dim in (1, 2, 3) for plain in (False, True)}


def forces(
    theta, dtheta, dim, support, pk, cmat, form, active, offsets, indices, n_owned, alpha, beta,
    eps_visc, rstress, as_n, as_dp, buf, acc, edot, evisc, mu_max, adiss, alpha_u, eint, pres,
    econd, force=None, vlast=None,
):  # fmt: skip
    """Accelerations and the artificial-viscosity/stress heating rates of the owned particles.

    Every pair is visited once (half lists, see :func:`half_lists`): the pair term is
    antisymmetric, so i gets + m_j X_ij and an owned j gets - m_i X_ij (Newton's third law, the
    reason momentum is exact), through per-thread buffers that are summed at the end.

    Args:
        theta, dtheta: jitted kernel functions.
        dim: the space dimension (1, 2, 3).
        pk: (n, PK_WIDTH) packed particles (owned and ghosts), see :func:`pack`.
        cmat: (n, 3, 3) renormalisation matrices C (identity when not renormalised).
        offsets, indices: half lists of the owned particles.
        alpha, beta: Monaghan viscosity coefficients (linear, quadratic); eps_visc the 0.01 h^2
            regularisation.
        rstress: (n, 3, 3) Monaghan artificial stress R (zeros when disabled), as_n its
            exponent, as_dp: (n,) initial particle spacing (the reference W(dp, h)).
        buf: (n_threads, n_owned, >= forces_width(dim)) scratch (acceleration, heating,
            viscous heating, mu max), zero on entry and left zero on exit.
        acc: (n_owned, dim) output accelerations (gravity not included).
        edot: (n_owned,) output heating rate per unit mass from viscosity and artificial stress.
        evisc: (n_owned,) output heating rate per unit mass from the viscosity alone.
        mu_max: (n_owned,) output max |mu_ij| (for the viscous time-step criterion).
        adiss: (n_owned, dim) output: the part of ``acc`` from the viscosity and the artificial
            stress (whose work ``edot`` books as heat; the driver pairs it with the step's
            velocities, see :meth:`SPHPart.compute_forces`).
        alpha_u: artificial conductivity coefficient (Price 2008; 0 switches it off, and then
            ``eint`` and ``pres`` are not read).
        eint, pres: (n,) specific internal energies and pressures (owned and ghosts).
        econd: (n_owned,) output conduction heating rate per unit mass (not in ``edot``: it is
            no force's work and needs no pairing with velocities); sum_i m_i econd_i = 0.
        force, vlast: None, or (>= n_owned, dim) outputs of the owned rows: the force
            ``m_i acc_i`` (the packed mass times ``acc``, as ``m[:, None] * acc``) and the
            packed velocity ``v_i`` (the driver's copy of the velocities the pass saw), written
            in the reduction (two passes over the rows less for the caller).

    Returns:
        With ``force``: the number of owned rows (active or not) whose packed x, v or rho,
        whose ``eint`` or whose force is not finite, or whose rho is not positive, the sweep
        of :func:`first_bad` on the state the pass read (for the rows the state update packed,
        the driver's own x, v, rho: 0 means first_bad finds nothing, and it need not run).
        Without: 0.
    """
    if buf.shape[2] < forces_width(dim):
        raise ValueError(f"forces: {dim}D needs {forces_width(dim)} scratch slots a row, "
                         f"got {buf.shape[2]}")  # fmt: skip
    if (force is None) != (vlast is None):
        raise ValueError("forces: give both force and vlast, or neither")
    if force is None:
        force = vlast = np.empty((0, dim))
    plain = not (as_n > 0.0 or alpha_u > 0.0 or np.any(form & (RENORMALIZED | GRADH)))
    return _FORCES[dim, bool(plain)](
        theta, dtheta, support, pk, cmat, form, active, offsets, indices, n_owned, alpha, beta,
        eps_visc, rstress, as_n, as_dp, buf, acc, edot, evisc, mu_max, adiss, alpha_u, eint,
        pres, econd, force, vlast,
    )  # fmt: skip


@numba.njit(**KERNEL_OPTIONS)
def pair_heat(adiss, vlast, v, kick, dt, edot, evisc, n):  # pragma: no cover - jitted
    """Heating rates of a force pass rescaled to the step that pass drove (in place).

    ``edot_i <- (kick edot_i - kick a_i . (v_i - vlast_i) / 2) / dt``: over ``dt`` it books
    minus the leapfrog work of the dissipative acceleration ``a_i`` (``adiss``, paired with
    ``vlast`` = v^{n-1/2} in ``edot``), ``kick a_i . (vlast_i + v_i) / 2``, with ``v`` =
    v^{n+1/2}. ``evisc`` (the viscosity's share) is rescaled by the same factor as ``edot``'s
    pair part and given the correction in proportion to its share (all of it without
    artificial stress).

    Args:
        adiss, vlast, v: (>= n, dim) dissipative acceleration, the velocities it was computed
            with and the velocities after the step.
        kick: the velocity update's step ``(dt^{n-1/2} + dt^{n+1/2}) / 2``; dt: ``dt^{n+1/2}``.
        edot, evisc: (>= n,) heating rates per unit mass, overwritten.
    """
    dim = adiss.shape[1]
    r = kick / dt
    for i in range(n):
        c = 0.0
        for k in range(dim):
            c += adiss[i, k] * (v[i, k] - vlast[i, k])
        c *= -0.5 * kick / dt
        share = min(max(evisc[i] / edot[i], 0.0), 1.0) if edot[i] != 0.0 else 1.0
        edot[i] = r * edot[i] + c
        evisc[i] = r * evisc[i] + share * c


@jit_variants()
def summation_density(
    theta, dtheta, dim, support, x, m, h, form, active, offsets, indices, n_owned, out, omega
):  # pragma: no cover - jitted
    """rho_i = sum_j m_j W(x_i - x_j, hbar_ij), self term included (out: (n_owned,)).

    ``omega`` (n_owned,) gets the grad-h factor of the gather particles (Springel and
    Hernquist 2002, Price 2012 eq. 29) for h_i ~ rho_i^(-1/d): ``Omega_i = 1 - (dh_i/drho_i)
    drho_i/dh_i = 1 - sum_j m_j (d theta(q) + q theta'(q)) / (d rho_i h_i^d)``, clamped to
    [0.5, 2] (a particle with few neighbours has Omega near 0); 1 for averaged particles.
    On a lattice at CSLH 1.2 (cubic spline, 1D) it is 1.0205: without it the pressure
    gradient is 2 % too steep for the density the summation gives.
    """
    for i in numba.prange(n_owned):
        hi = h[i]
        avg = (form[i] & AVERAGED) != 0
        acc = m[i] * theta(0.0, dim) * _ihd(hi, dim)
        dacc = m[i] * dim * theta(0.0, dim)
        for k in range(offsets[i], offsets[i + 1]):
            j = indices[k]
            if not active[j]:
                continue
            r2 = 0.0
            for c in range(dim):
                dc = x[i, c] - x[j, c]
                r2 += dc * dc
            hb = 0.5 * (hi + h[j]) if avg else hi
            q = math.sqrt(r2) / hb
            if q < support:
                th = theta(q, dim)
                acc += m[j] * th * _ihd(hb, dim)
                dacc += m[j] * (dim * th + q * dtheta(q, dim))
        out[i] = acc
        if avg:
            omega[i] = 1.0
        else:
            om = 1.0 - dacc * _ihd(hi, dim) / (dim * acc)
            omega[i] = min(max(om, 0.5), 2.0)


@numba.njit(**HELPER_OPTIONS)
def _sym_eig3(a, vals, vecs):
    """Eigen-decomposition of a symmetric 3 x 3 matrix by cyclic Jacobi rotations."""
    m = a.copy()
    for r in range(3):
        for c in range(3):
            vecs[r, c] = 1.0 if r == c else 0.0
    for _sweep in range(30):
        off = m[0, 1] * m[0, 1] + m[0, 2] * m[0, 2] + m[1, 2] * m[1, 2]
        diag = m[0, 0] * m[0, 0] + m[1, 1] * m[1, 1] + m[2, 2] * m[2, 2]
        if off <= 1e-30 * max(diag, 1e-300):
            break
        for pp in range(2):
            for qq in range(pp + 1, 3):
                apq = m[pp, qq]
                if apq == 0.0:
                    continue
                theta = (m[qq, qq] - m[pp, pp]) / (2.0 * apq)
                t = (1.0 if theta >= 0.0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                sn = t * c
                for k in range(3):
                    mkp = m[k, pp]
                    mkq = m[k, qq]
                    m[k, pp] = c * mkp - sn * mkq
                    m[k, qq] = sn * mkp + c * mkq
                for k in range(3):
                    mpk = m[pp, k]
                    mqk = m[qq, k]
                    m[pp, k] = c * mpk - sn * mqk
                    m[qq, k] = sn * mpk + c * mqk
                for k in range(3):
                    vkp = vecs[k, pp]
                    vkq = vecs[k, qq]
                    vecs[k, pp] = c * vkp - sn * vkq
                    vecs[k, qq] = sn * vkp + c * vkq
    for k in range(3):
        vals[k] = m[k, k]


@jit_variants()
def artificial_stress(s, p, rho, eps, dim, n, out):
    """Monaghan (2000) artificial stress R_i of every particle, out: (n, 3, 3).

    R = sum over the positive principal stresses sigma_a of -eps sigma_a / rho^2 e_a e_a^T
    (Gray, Monaghan and Swift 2001).
    """
    for i in numba.prange(n):
        sig = np.empty((3, 3))
        vals = np.empty(3)
        vecs = np.empty((3, 3))
        for a in range(3):
            for b in range(3):
                sig[a, b] = s[i, a, b] - (p[i] if a == b else 0.0)
        # only the in-plane block matters in 1D and 2D
        for a in range(dim, 3):
            for b in range(3):
                if a != b:
                    sig[a, b] = 0.0
                    sig[b, a] = 0.0
        _sym_eig3(sig, vals, vecs)
        irho2 = 1.0 / (rho[i] * rho[i])
        for a in range(3):
            for b in range(3):
                out[i, a, b] = 0.0
        for k in range(3):
            if vals[k] > 0.0:
                rk = -eps * vals[k] * irho2
                for a in range(dim):
                    for b in range(dim):
                        out[i, a, b] += rk * vecs[a, k] * vecs[b, k]


# Blocks of the particles for the parallel scans (the time step, the state update): each block
# keeps the first index it finds (so a scan's result is the serial one) and its own scratch.
_N_BLOCKS = 64


@numba.njit(inline="always")
def _block(b, n):
    return b * n // _N_BLOCKS, (b + 1) * n // _N_BLOCKS


def _particle_dt_np(h, cs, shear, rho, v, mu_max, alpha, beta, active, n_owned, dim):
    """NumPy twin of :func:`particle_dt` (below ``numpy_max()`` rows)."""
    n = n_owned
    vv = np.zeros(n)
    for c in range(dim):
        vv += v[:n, c] * v[:n, c]
    with np.errstate(all="ignore"):
        c = np.sqrt(cs[:n] * cs[:n] + 4.0 / 3.0 * shear[:n] / rho[:n])
        sig = c + np.sqrt(vv) + 1.2 * (alpha * c + beta * mu_max[:n])
        dt = np.where(active[:n] & (sig > 0.0), h[:n] / sig, np.inf)
    if n == 0:
        return np.inf, -1
    i = int(np.argmin(dt))  # the first particle attaining it, as the kernel's strict <
    if not dt[i] < np.inf:
        return np.inf, -1
    return float(dt[i]), i


@numpy_twin(_particle_dt_np)
@jit_variants(threaded_min_size=THREADED_PARTICLE_MIN)
def particle_dt(h, cs, shear, rho, v, mu_max, alpha, beta, active, n_owned, dim):
    """min_i h_i / (c_i + |v_i| + 1.2 (alpha c_i + beta mu_max_i)) over active owned particles.

    LS-DYNA's SPH criterion h / (c + |v|), with Monaghan's (1992) viscous term added; c is the
    longitudinal wave speed sqrt(c_eos^2 + 4/3 G / rho) (shear: (n,) elastic shear moduli).
    Returns (dt, the first particle attaining it) or (inf, -1).
    """
    # every block writes its entry (np.full would compile its own overloads in a first run)
    bdt = np.empty(_N_BLOCKS)
    bidx = np.empty(_N_BLOCKS, np.int64)
    for b in numba.prange(_N_BLOCKS):
        lo, hi = _block(b, n_owned)
        best = np.inf
        ib = -1
        for i in range(lo, hi):
            if not active[i]:
                continue
            vv = 0.0
            for c in range(dim):
                vv += v[i, c] * v[i, c]
            ci = cs[i]
            if shear[i] == 0.0 and 1e-150 <= ci <= 1e150:
                # a fluid's: sqrt(fl(c^2)) is c exactly (no over- or underflow), without the
                # square root and the division by rho (a third of the pass's time)
                c = ci
            else:
                c = math.sqrt(ci * ci + 4.0 / 3.0 * shear[i] / rho[i])
            sig = c + math.sqrt(vv) + 1.2 * (alpha * c + beta * mu_max[i])
            if sig > 0.0 and h[i] / sig < best:
                best = h[i] / sig
                ib = i
        bdt[b] = best
        bidx[b] = ib
    out = np.inf
    imin = -1
    for b in range(_N_BLOCKS):
        if bdt[b] < out:
            out = bdt[b]
            imin = bidx[b]
    return out, imin


def _first_bad_np(x, v, rho, e, f, active, n_owned):
    """NumPy twin of :func:`first_bad` (below ``numpy_max()`` rows)."""
    n = n_owned
    act = active[:n]
    ok = (rho[:n] > 0.0) & np.isfinite(rho[:n]) & np.isfinite(e[:n])
    ok &= np.isfinite(x[:n]).all(axis=1) & np.isfinite(v[:n]).all(axis=1)
    bad_s = np.flatnonzero(act & ~ok)
    bad_f = np.flatnonzero(act & ~np.isfinite(f[:n]).all(axis=1))
    return (int(bad_s[0]) if bad_s.size else -1), (int(bad_f[0]) if bad_f.size else -1)


@numpy_twin(_first_bad_np)
@numba.njit(**KERNEL_OPTIONS)
def first_bad(x, v, rho, e, f, active, n_owned):
    """First active owned particles with a bad state and with a non-finite force (-1: none).

    A bad state is a non-finite x, v, rho or e, or rho <= 0. Returns (state index, force index).
    One serial pass: in parallel it paid a thread wake-up for a scan of microseconds. It first
    tests every value without a branch (``|a| <= DBL_MAX`` is false for an infinite or NaN
    ``a``, and without the no-NaN/no-inf fast-math flags it cannot fold; a sum of ``a - a``
    would, under ``reassoc``): only when that sweep finds something (an inactive particle's
    too) does the scan below look for the first active culprit.
    """
    dim = x.shape[1]
    nf = f.shape[1]
    big = 1.7976931348623157e308
    ok = True
    for i in range(n_owned):
        r = rho[i]
        good = (r > 0.0) & (r <= big) & (abs(e[i]) <= big)
        for c in range(dim):
            good &= (abs(x[i, c]) <= big) & (abs(v[i, c]) <= big)
        for c in range(nf):
            good &= abs(f[i, c]) <= big
        ok &= good
    if ok:
        return -1, -1
    i_s = -1
    i_f = -1
    for i in range(n_owned):
        if not active[i]:
            continue
        if i_s < 0:
            ok = rho[i] > 0.0 and math.isfinite(rho[i]) and math.isfinite(e[i])
            for c in range(dim):
                ok = ok and math.isfinite(x[i, c]) and math.isfinite(v[i, c])
            if not ok:
                i_s = i
        if i_f < 0:
            for c in range(f.shape[1]):
                if not math.isfinite(f[i, c]):
                    i_f = i
        if i_s >= 0 and i_f >= 0:
            break
    return i_s, i_f


# An eager signature with the strength and EOS functions given by their addresses (as the FE
# kernels take them): with dispatcher-typed arguments the disk cache never hit (every process
# compiled a new overload into the index) and the index's pickled dispatcher weakrefs died
# ("ReferenceError: underlying object has vanished" on saving); as first-class FunctionTypes
# every call paid about 40 us a function to unbox them.
_T = numba.types
_C1 = _T.Array(_T.float64, 1, "C")
_C2 = _T.Array(_T.float64, 2, "C")
_C3 = _T.Array(_T.float64, 3, "C")
_A1 = _T.Array(_T.float64, 1, "A")
_B1 = _T.Array(_T.boolean, 1, "A")
_N1 = _T.Array(_T.int64, 1, "C")
_ADVANCE_SIGNATURE = _T.float64(
    _N1, _N1, _C1, _C1,
    _T.float64, _B1, _T.int64, _T.float64, _C3, _A1, _A1, _A1, _A1, _A1, _A1, _A1, _B1,
    _T.boolean, _C3, _A1, _A1, _A1, _C2, _A1, _T.boolean, _C2, _C2, _T.boolean, _T.boolean,
)  # fmt: skip


@numba.njit(forceinline=True, **HELPER_OPTIONS)
def _advance_block(
    blk, scratch, hscratch, update_addr, eos_addr, sprops, eprops, pc, mask, dim, dt, lgrad, edot,
    rho_prev, rho, h, h0, hmin, hmax, evolve_h, continuity, s, e, p, cs, hist, m, energy_dependent,
    x, pk, zero_deviator, hold_dilatation,
):  # fmt: skip
    """Block ``blk`` of :func:`advance_state` (serial: one ``prange`` iteration), its work."""
    update_fn = update_from_address(update_addr[0], update_addr[1])
    eos_fn = pressure_from_address(eos_addr[0], eos_addr[1])
    n = mask.shape[0]
    inv_d = 1.0 / dim
    ss = scratch[blk, 0]
    dd = scratch[blk, 1]
    ww = scratch[blk, 2]
    hh = hscratch[blk]
    wb = 0.0
    lo_i, hi_i = _block(blk, n)
    for i in range(lo_i, hi_i):
        if not mask[i]:
            continue
        tr = 0.0
        for a in range(3):
            tr += lgrad[i, a, a]
        if not zero_deviator:
            for a in range(3):
                for b in range(3):
                    la = lgrad[i, a, b]
                    lb = lgrad[i, b, a]
                    dd[a, b] = 0.5 * (la + lb)
                    ww[a, b] = 0.5 * (la - lb)
        old = rho_prev[i]
        if continuity:
            if hold_dilatation and tr > 0.0 and p[i] <= 0.0:
                new = old  # a failed particle in tension: its cracks open, it does not dilate
            else:
                new = old * (2.0 - dt * tr) / (2.0 + dt * tr)
            rho[i] = new
        else:
            new = rho[i]
        rmid = 0.5 * (old + new)
        if evolve_h[i]:
            ratio = old / new
            if dim == 1:
                hn = h[i] * ratio
            elif dim == 2:
                hn = h[i] * math.sqrt(ratio)
            else:
                hn = h[i] * ratio**inv_d
            lo = hmin[i] * h0[i]
            hi = hmax[i] * h0[i]
            h[i] = lo if hn < lo else (hi if hn > hi else hn)
        sd = 0.0
        if zero_deviator:
            # the update is s^{n+1} = 0 without work (MAT_NULL with MU = 0): no call, scratch
            # or history copies; s_mid : D = s^n : D / 2 (zero unless s^n was given)
            for a in range(3):
                for b in range(3):
                    sd += 0.5 * s[i, a, b] * (0.5 * (lgrad[i, a, b] + lgrad[i, b, a]))
                    s[i, a, b] = 0.0
        else:
            dwp, sd = update_point(update_fn, s, hist, i, ss, dd, ww, hh, dt, rmid, e[i], sprops)
            wb += dwp * m[i] / rmid
        p_old = p[i]
        e_old = e[i]
        if energy_dependent:
            e_pred = e_old + dt * ((sd - p_old * tr) / rmid + edot[i])
            pp, _c = eos_fn(new, e_pred, eprops)
            pp = max(pp, pc)
            e_new = e_old + dt * ((sd - 0.5 * (p_old + pp) * tr) / rmid + edot[i])
            pn, cn = eos_fn(new, e_new, eprops)
        else:
            pn, cn = eos_fn(new, e_old, eprops)
            pp = max(pn, pc)
            e_new = e_old + dt * ((sd - 0.5 * (p_old + pp) * tr) / rmid + edot[i])
        e[i] = e_new
        p[i] = max(pn, pc)
        cs[i] = cn
        _pack_state(pk, i, x, h, rho, cs, s, p, dim)  # for the force pass
        if dim < 3:  # (here, not in _pack_state: there it made pack's serial loop 5x slower)
            pk[i, PK_IH] = 1.0 / h[i]
    return wb


@jit_variants(_ADVANCE_SIGNATURE, threaded_min_size=THREADED_PARTICLE_MIN)
def advance_state(
    update_addr,
    eos_addr,
    sprops,
    eprops,
    pc,
    mask,
    dim,
    dt,
    lgrad,
    edot,
    rho_prev,
    rho,
    h,
    h0,
    hmin,
    hmax,
    evolve_h,
    continuity,
    s,
    e,
    p,
    cs,
    hist,
    m,
    energy_dependent,
    x,
    pk,
    zero_deviator,
    hold_dilatation,
):
    """Advance the state of the particles where ``mask`` is set over dt (one fused pass).

    Per particle: D and W from L; continuity rho^{n+1} = rho^n (2 - dt tr D)/(2 + dt tr D) (or
    the summation density already in ``rho``); h ~ rho^(-1/d) clamped to [hmin, hmax] h0; the
    strength model's deviatoric update at the mid-step density; the energy equation
    e^{n+1} = e^n + dt ((s_mid : D - p_mid tr D) / rho_mid + edot), with p_mid from a predictor
    of the EOS at t^{n+1}; then p (cut off at pc) and the sound speed.

    Args:
        update_addr, eos_addr: (2,) int64 addresses (``_numba_cache.function_address``) of the
            part's jitted strength update and EOS pressure.
        sprops, eprops: their parameters; pc: the pressure cutoff.
        mask: (n_owned,) bool, the part's active particles.
        lgrad: (n_owned, 3, 3) velocity gradients; edot: (n_owned,) heating rates.
        rho_prev: (n_owned,) densities at t^n (may be ``rho`` itself for the continuity update).
        rho, h, e, p, cs: (n,) updated in place; h0, hmin, hmax: smoothing-length bounds;
        evolve_h: (n_owned,) bool.
        s: (n, 3, 3) deviatoric stress; hist: (n_owned, n_hist) history; m: (n,) masses.
        energy_dependent: whether the EOS depends on e (else p^{n+1} needs no predictor).
        x: (n, dim) positions; pk: (n, PK_WIDTH) packed rows, whose x, h (and 1 / h below 3D),
            rho, c and A the pass rewrites for the updated particles (their m and v rows are
            left as they are).
        zero_deviator: the strength model keeps no deviatoric stress and does no work (its
            ``zero_deviator``, MAT_NULL with MU = 0): s is set to 0 without calling the update.
        hold_dilatation: the particles are failed ones (no tension): with the continuity
            update, one whose pressure is 0 (cut off in tension) keeps its density (and h)
            while it expands (tr D > 0): the failed material's cracks open, its fragments do
            not dilate; with p^n = 0 its force pass did no volumetric work on the flow, so
            the energy balance does not change.
            Continuity let a failed debris particle's density fall to 0 and below: with
            m_j / rho_i weights its velocity gradient grows as rho_i falls below its
            neighbours' (a runaway; a 300 m/s converting perforation at 0.8 mm stopped so).

    Returns:
        The plastic work dissipated over the step (sum of the update's work per volume times
        the particle volume m / rho_mid).
    """
    nh = hist.shape[1]
    # the update works on a block's own 3 x 3 scratch (s, D, W) and history row: no D and W
    # arrays through memory, and no array view (a reference count) a particle; each is written
    # before it is read (np.zeros would compile its own overloads in a first run)
    scratch = np.empty((_N_BLOCKS, 3, 3, 3))
    hscratch = np.empty((_N_BLOCKS, nh))
    bwork = np.empty(_N_BLOCKS)
    for blk in numba.prange(_N_BLOCKS):
        # blk as int64: the prange index is uint64 in the parallel lowering (two compiles)
        bwork[blk] = _advance_block(
            np.int64(blk), scratch, hscratch, update_addr, eos_addr, sprops, eprops, pc, mask, dim,
            dt, lgrad, edot, rho_prev, rho, h, h0, hmin, hmax, evolve_h, continuity, s, e, p, cs,
            hist, m, energy_dependent, x, pk, zero_deviator, hold_dilatation,
        )  # fmt: skip
    work = 0.0
    for blk in range(_N_BLOCKS):
        work += bwork[blk]
    return work


def _max_displacement2_np(x, x_ref, n):
    d = x[:n] - x_ref[:n]
    d2 = np.sum(d * d, axis=1)
    return float(np.max(d2[~np.isnan(d2)], initial=0.0))  # a NaN row left out, as max()


@numpy_twin(_max_displacement2_np)
@numba.njit(**KERNEL_OPTIONS)
def max_displacement2(x, x_ref, n):
    """max_i |x_i - x_ref_i|^2 over the first n rows (the Verlet-skin test), serially."""
    dim = x.shape[1]
    out = 0.0
    for i in range(n):
        acc = 0.0
        for c in range(dim):
            dc = x[i, c] - x_ref[i, c]
            acc += dc * dc
        out = max(out, acc)
    return out


def _zero_inactive_np(v, active, n):
    v[:n][~active[:n]] = 0.0


@numpy_twin(_zero_inactive_np)
@numba.njit(**KERNEL_OPTIONS)
def zero_inactive(v, active, n):
    """v[i] = 0 for the inactive i < n (a boolean-mask assignment made two temporaries)."""
    for i in range(n):
        if not active[i]:
            for c in range(v.shape[1]):
                v[i, c] = 0.0


def _masked_dot_np(a, b, active, n):
    act = active[:n]
    return float(np.sum(a[:n][act] * b[:n][act]))


@numpy_twin(_masked_dot_np)
@numba.njit(**KERNEL_OPTIONS)
def masked_dot(a, b, active, n):
    """Sum over active i < n of a_i b_i."""
    acc = 0.0
    for i in range(n):
        if active[i]:
            acc += a[i] * b[i]
    return acc
