"""The half-list velocity-gradient pass against a pair-by-pair NumPy oracle over full lists."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from fenics_sph.sph import _dynamics_kernels as K
from fenics_sph.sph.kernels import CUBIC_SPLINE
from fenics_sph.sph.neighbours import NeighbourMode, build_neighbours

#: no communicator, part or mesh here: under mpiexec one rank runs each test (conftest)
pytestmark = pytest.mark.comm_free


def cloud(dim: int, seed: int = 3):
    """A jittered lattice with varying h, random velocities, some ghosts and inactive particles."""
    rng = np.random.default_rng(seed)
    side = {1: 40, 2: 14, 3: 7}[dim]
    grid = np.stack(np.meshgrid(*[np.arange(side)] * dim, indexing="ij"), -1).reshape(-1, dim)
    n_all = grid.shape[0]
    x = (grid + 0.2 * rng.standard_normal((n_all, dim))) * 0.1
    h = 0.13 * (1.0 + 0.15 * rng.random(n_all))
    v = rng.standard_normal((n_all, dim))
    m = 1.0 + 0.1 * rng.random(n_all)
    rho = 1000.0 * (1.0 + 0.05 * rng.random(n_all))
    n_owned = int(0.8 * n_all)  # the last 20 % play ghosts (they get no row)
    active = rng.random(n_all) > 0.05
    return x, h, v, m, rho, n_owned, active


def oracle(dim, x, h, v, m, rho, form, active, nl, no):
    """L_i = (raw_i / rho_i) (B_i / rho_i)^-1 and C_i = (B_i / rho_i)^-T, pair by pair.

    raw_i = sum_j m_j f_ij (v_j - v_i) (x) d and B_i = -sum_j m_j f_ij d (x) d over the full
    list of i, d = x_i - x_j, f_ij = dtheta(r / hb) / hb^(dim + 1) / r, hb = h_i (gather) or
    (h_i + h_j) / 2 (averaged); B is used only for renormalised particles.
    """
    lg = np.zeros((no, 3, 3))
    cm = np.zeros((no, 3, 3))
    for i in range(no):
        cm[i] = np.eye(3)
        if not active[i]:
            continue
        raw = np.zeros((dim, dim))
        b = np.zeros((dim, dim))
        for j in nl.indices[nl.offsets[i] : nl.offsets[i + 1]]:
            if not active[j]:
                continue
            d = x[i] - x[j]
            r = np.linalg.norm(d)
            hb = 0.5 * (h[i] + h[j]) if form[i] & 1 else h[i]
            q = r / hb
            if r == 0.0 or q >= CUBIC_SPLINE.support:
                continue
            f = CUBIC_SPLINE.dtheta(q, dim) / hb ** (dim + 1) / r
            raw += m[j] * f * np.outer(v[j] - v[i], d)
            b -= m[j] * f * np.outer(d, d)
        if form[i] & 2:
            binv = np.linalg.inv(b / rho[i])
            lg[i, :dim, :dim] = raw / rho[i] @ binv
            cm[i, :dim, :dim] = binv.T
        else:
            lg[i, :dim, :dim] = raw / rho[i]
    return lg, cm


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("forms", [(0,), (1,), (2,), (3,), (0, 1, 2, 3)])
def test_half_list_gradient_matches_the_pair_oracle(dim, forms, all_threads):
    x, h, v, m, rho, no, active = cloud(dim)
    n = x.shape[0]
    rng = np.random.default_rng(7)
    form = rng.choice(np.array(forms, dtype=np.int8), size=n)
    # symmetric lists among owned particles (ghosts listed by owned rows only), as SPHPart does
    hmax = np.full(n, h.max())
    nl = build_neighbours(x, hmax, support=CUBIC_SPLINE.support, mode=NeighbourMode.SYMMETRIC,
                          n_query=no, skin=0.05)  # fmt: skip
    zero = np.zeros(n)
    pk = np.empty((n, K.PK_WIDTH))
    K.pack(x, v, 0.0, m, h, rho, zero, np.zeros((n, 3, 3)), zero, 0, n, pk)
    l_ref, c_ref = oracle(dim, x, h, v, m, rho, form, active, nl, no)
    off, idx = K.half_lists(nl.offsets, nl.indices, no)
    assert idx.size < nl.indices.size  # each owned pair once
    buf = np.zeros((numba.get_num_threads(), no, K.vgrad_width(dim)))
    l_half = np.zeros((no, 3, 3))
    c_half = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()  # as SPHPart makes it
    ns = K.velocity_gradient_half(CUBIC_SPLINE.dtheta, dim, CUBIC_SPLINE.support, pk, form,
                                  active, off, idx, no, bool(np.any(form & 2)), buf, l_half,
                                  c_half)  # fmt: skip
    assert ns == 0
    scale = np.abs(l_ref).max()
    assert scale > 0.0
    assert np.abs(l_half - l_ref).max() <= 1e-12 * scale
    assert np.abs(c_half[:no] - c_ref).max() <= 1e-12 * max(np.abs(c_ref).max(), 1.0)
    assert not np.any(buf)  # the scratch is left zero for the next step
    assert not np.any(l_half[~active[:no]])


def force_oracle(dim, x, h, v, m, rho, cs, a_sym, cmat, form, active, nl, no, alpha, beta):
    """a_i = sum_j m_j (A_i C_i f_ij d + A_j C_j f_ji d - Pi_ij fbar_ij d), pair by pair.

    Over the full list of i: d = x_i - x_j, f_ij as in :func:`oracle` with i's smoothing
    length (h_i, or the mean for averaged i) and f_ji with j's, fbar their mean, Pi_ij
    Monaghan's viscosity with mu = hbar min(u . d, 0) / (r^2 + 0.01 hbar^2), u = v_i - v_j.
    Also the viscous heating sum_j m_j Pi_ij fbar (u . d) / 2 and max_j |mu_ij|.
    """
    acc = np.zeros((no, dim))
    evisc = np.zeros(no)
    mu_max = np.zeros(no)
    for i in range(no):
        if not active[i]:
            continue
        for j in nl.indices[nl.offsets[i] : nl.offsets[i + 1]]:
            if not active[j]:
                continue
            d = x[i] - x[j]
            r = np.linalg.norm(d)
            if r == 0.0:
                continue
            hav = 0.5 * (h[i] + h[j])
            f = []
            for k in (i, j):
                hb = hav if form[k] & 1 else h[k]
                q = r / hb
                f.append(CUBIC_SPLINE.dtheta(q, dim) / hb ** (dim + 1) / r if q < 2.0 else 0.0)
            if f[0] == 0.0 and f[1] == 0.0:
                continue  # a list entry in the skin, beyond both supports
            gi = cmat[i, :dim, :dim] @ (f[0] * d)
            gj = cmat[j, :dim, :dim] @ (f[1] * d)
            u = v[i] - v[j]
            mu = hav * min(u @ d, 0.0) / (r * r + 0.01 * hav * hav)
            pi = 2.0 * (-alpha * 0.5 * (cs[i] + cs[j]) * mu + beta * mu * mu) / (rho[i] + rho[j])
            fbar = 0.5 * (f[0] + f[1])
            acc[i] += m[j] * (a_sym[i] @ gi + a_sym[j] @ gj - pi * fbar * d)
            evisc[i] += m[j] * 0.5 * pi * fbar * (u @ d)
            mu_max[i] = max(mu_max[i], -mu)
    return acc, evisc, mu_max


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("shuffle", [False, True])
@pytest.mark.parametrize("forms", [(0, 1, 2, 3), (0, 1)])
def test_half_list_forces_match_the_pair_oracle(dim, shuffle, forms, all_threads):
    """Every formulation mixed, ghosts, inactive particles, on every thread Numba has (pairs
    of one thread's particles cross into the others' buffers; shuffled: everywhere).

    Forms (0, 1) (no renormalised particle, no artificial stress or conduction) run the
    pass's plain pair loop, (0, 1, 2, 3) its general one.
    """
    x, h, v, m, rho, no, active = cloud(dim, seed=11)
    n = x.shape[0]
    rng = np.random.default_rng(5)
    if shuffle:
        perm = np.concatenate([rng.permutation(no), np.arange(no, n)])
        x, h, v, m, rho, active = (a[perm] for a in (x, h, v, m, rho, active))
    form = rng.choice(np.array(forms, dtype=np.int8), size=n)
    cs = 10.0 * (1.0 + rng.random(n))
    s = rng.standard_normal((n, 3, 3)) * 1e3
    s[:, dim:, :] = 0.0
    s[:, :, dim:] = 0.0
    p = 1e3 * rng.standard_normal(n)
    nl = build_neighbours(x, np.full(n, h.max()), support=CUBIC_SPLINE.support,
                          mode=NeighbourMode.SYMMETRIC, n_query=no, skin=0.05)  # fmt: skip
    pk = np.empty((n, K.PK_WIDTH))
    K.pack(x, v, 0.0, m, h, rho, cs, s, p, 0, n, pk)
    off, idx = K.half_lists(nl.offsets, nl.indices, no)
    # C from the (oracle-tested) gradient pass; ghosts' C from their own rows as SPHPart
    # exchanges them
    cmat = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    K.velocity_gradient_half(CUBIC_SPLINE.dtheta, dim, CUBIC_SPLINE.support, pk, form, active,
                             off, idx, no, True,
                             np.zeros((numba.get_num_threads(), no, K.vgrad_width(dim))),
                             np.zeros((no, 3, 3)), cmat)  # fmt: skip
    cmat[no:] = cmat[rng.integers(0, no, n - no)]
    cmat[no:][(form[no:] & 2) == 0] = np.eye(3)
    alpha, beta = 1.0, 2.0
    spill = np.zeros((numba.get_num_threads(), no, K.forces_width(dim)))
    acc, edot, evisc, mu_max = np.zeros((no, dim)), np.zeros(no), np.zeros(no), np.zeros(no)
    adiss = np.zeros((no, dim))
    K.forces(CUBIC_SPLINE.theta, CUBIC_SPLINE.dtheta, dim, CUBIC_SPLINE.support, pk, cmat,
             form, active, off, idx, no, alpha, beta, 0.01, np.zeros((n, 3, 3)), 0.0,
             np.ones(n), spill, acc, edot, evisc, mu_max, adiss, 0.0, np.zeros(n), p,
             np.zeros(no))  # fmt: skip
    # the dissipative part: what the same pass without viscosity lacks
    acc0, adiss0 = np.zeros((no, dim)), np.ones((no, dim))
    K.forces(CUBIC_SPLINE.theta, CUBIC_SPLINE.dtheta, dim, CUBIC_SPLINE.support, pk, cmat,
             form, active, off, idx, no, 0.0, 0.0, 0.01, np.zeros((n, 3, 3)), 0.0,
             np.ones(n), spill, acc0, np.zeros(no), np.zeros(no), np.zeros(no),
             adiss0, 0.0, np.zeros(n), p, np.zeros(no))  # fmt: skip
    assert np.abs(adiss0).max() == 0.0 and np.abs(adiss).max() > 0.0
    assert np.abs(adiss - (acc - acc0)).max() <= 1e-12 * np.abs(acc).max()
    sym = 0.5 * (s + s.transpose(0, 2, 1))
    a_sym = (sym - p[:, None, None] * np.eye(3)) / rho[:, None, None] ** 2
    a_ref, ev_ref, mu_ref = force_oracle(dim, x[:, :dim], h, v[:, :dim], m, rho, cs,
                                         a_sym[:, :dim, :dim], cmat, form, active, nl, no,
                                         alpha, beta)  # fmt: skip
    scale = np.abs(a_ref).max()
    assert scale > 0.0 and np.abs(ev_ref).max() > 0.0
    assert np.abs(acc - a_ref).max() <= 1e-11 * scale
    assert np.abs(evisc - ev_ref).max() <= 1e-11 * np.abs(ev_ref).max()
    assert np.abs(edot - evisc).max() == 0.0  # no artificial stress
    assert np.abs(mu_max - mu_ref).max() <= 1e-12 * mu_ref.max()
    assert not np.any(spill)  # the scratch is left zero for the next step
    assert not np.any(acc[~active[:no]])

    # with the force and velocity outputs: m acc and v, and the count of first_bad's sweep
    def pass_with_outputs(pk_, eint):
        f_out, v_out = np.full((no, dim), np.nan), np.full((no, dim), np.nan)
        nbad = K.forces(CUBIC_SPLINE.theta, CUBIC_SPLINE.dtheta, dim, CUBIC_SPLINE.support, pk_,
                        cmat, form, active, off, idx, no, alpha, beta, 0.01,
                        np.zeros((n, 3, 3)), 0.0, np.ones(n), spill, np.zeros((no, dim)),
                        np.zeros(no), np.zeros(no), np.zeros(no), np.zeros((no, dim)), 0.0,
                        eint, p, np.zeros(no), f_out, v_out)  # fmt: skip
        return nbad, f_out, v_out

    nbad, f_out, v_out = pass_with_outputs(pk, np.zeros(n))
    assert nbad == 0
    np.testing.assert_array_equal(f_out, m[:no, None] * acc)
    np.testing.assert_array_equal(v_out, v[:no, :dim])
    for col, row, bad in ((K.PK_RHO, 3, -1.0), (K.PK_RHO, 5, np.inf), (K.PK_V, 7, np.nan),
                          (K.PK_X + dim - 1, 2, -np.inf)):  # fmt: skip
        pk_bad = pk.copy()
        pk_bad[row, col] = bad
        assert pass_with_outputs(pk_bad, np.zeros(n))[0] >= 1, (col, row, bad)
    e_bad = np.zeros(n)
    e_bad[no - 1] = np.nan
    assert pass_with_outputs(pk, e_bad)[0] == 1
    e_bad[no - 1] = 0.0
    e_bad[no] = np.nan  # a ghost's: not swept
    assert pass_with_outputs(pk, e_bad)[0] == 0


def test_pair_heat_books_minus_the_leapfrog_work_of_the_dissipative_forces():
    """Rescaled heating over dt sums to ``-kick sum m a . (v^{n-1/2} + v^{n+1/2}) / 2``.

    The force pass's heating pairs the dissipative acceleration with v^{n-1/2}
    (``sum m edot = -sum m a . v^{n-1/2}``); after :func:`pair_heat` it is the work the
    leapfrog has that acceleration do, with the viscous share rescaled alike.
    """
    rng = np.random.default_rng(5)
    n, dim = 40, 3
    m = rng.uniform(0.5, 2.0, n)
    a = rng.normal(size=(n, dim))
    v0 = rng.normal(size=(n, dim))
    v1 = v0 + rng.normal(size=(n, dim))
    # a per-particle split of the pair heats (any, summing to -sum m a . v0)
    w = rng.uniform(0.1, 1.0, n)
    edot = -w / np.sum(m * w) * np.sum(m[:, None] * a * v0)
    evisc = edot.copy()
    dt_last, dt = 1.0e-3, 1.2e-3
    kick = 0.5 * (dt_last + dt)
    K.pair_heat(a, v0, v1, kick, dt, edot, evisc, n)
    want = -kick * np.sum(m[:, None] * a * 0.5 * (v0 + v1))
    assert np.isclose(dt * np.sum(m * edot), want, rtol=1e-12, atol=0)
    np.testing.assert_array_equal(evisc, edot)  # no artificial stress: all of it viscous


@pytest.mark.parametrize("dim", [2, 3])
def test_first_bad_finds_the_first_active_culprit_of_each_kind(dim):
    """first_bad against a NumPy scan: the first active owned row with a non-finite x, v, rho
    or e or a density <= 0, and the first with a non-finite force, over states spoiled at
    random rows (inactive and ghost rows too, which must not count) and a clean one."""
    rng = np.random.default_rng(11)
    n_all, n = 300, 240

    def oracle(x, v, rho, e, f, active):
        bad = ~(np.isfinite(x).all(1) & np.isfinite(v).all(1) & np.isfinite(rho)
                & np.isfinite(e) & (rho > 0.0))[:n] & active[:n]  # fmt: skip
        badf = ~np.isfinite(f).all(1) & active[:n]
        first = [int(np.flatnonzero(b)[0]) if b.any() else -1 for b in (bad, badf)]
        return tuple(first)

    seen = set()
    for trial in range(60):
        x = rng.standard_normal((n_all, dim))
        v = rng.standard_normal((n_all, dim))
        rho = 1000.0 + rng.random(n_all)
        e = rng.random(n_all)
        f = rng.standard_normal((n, dim))
        active = rng.random(n_all) > 0.2
        for _ in range(trial % 4):  # 0 to 3 spoiled values
            arr = [x, v, rho, e, f][rng.integers(5)]
            row = rng.integers(arr.shape[0])
            val = [np.nan, np.inf, -np.inf, 0.0, -1.0][rng.integers(5)]
            if arr.ndim == 2:
                arr[row, rng.integers(dim)] = val
            elif val <= 0.0 and arr is e:
                arr[row] = np.nan
            else:
                arr[row] = val
        got = K.first_bad(x, v, rho, e, f, active, n)
        assert got == oracle(x, v, rho, e, f, active), trial
        seen.add(got[0] >= 0)
        seen.add(2 + (got[1] >= 0))
    assert seen == {False, True, 2, 3}  # clean and spoiled states of both kinds were met
