"""Particle approximation operators (Lacome eqs. 1.1-2.2): consistency, order, conservation."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from fenics_sph.sph.approximation import (
    Formulation,
    FormulationSpec,
    correction_matrices,
    divergence,
    formulation_spec,
    gradient,
    interpolate,
    symmetric_gradient,
    velocity_gradient,
    weight_rate,
)
from fenics_sph.sph.kernels import CUBIC_SPLINE, QUINTIC_SPLINE, WENDLAND_C2, Kernel
from fenics_sph.sph.neighbours import NeighbourList, NeighbourMode, build_neighbours
from fenics_sph.sph.particles import ParticleSet

#: no communicator, part or mesh here: under mpiexec one rank runs each test (conftest)
pytestmark = pytest.mark.comm_free

EPS = np.finfo(float).eps
DIMS = [1, 2, 3]
PLAIN = [Formulation.GATHER, Formulation.AVERAGED]
RENORMALIZED = [Formulation.RENORMALIZED_GATHER, Formulation.RENORMALIZED_AVERAGED]
KERNELS = [CUBIC_SPLINE, QUINTIC_SPLINE, WENDLAND_C2]
# Lattice points a side of the small clouds: 40, 14 x 14, 7 x 7 x 7.
SIDE = {1: 40, 2: 14, 3: 7}


def _nlist(ps: ParticleSet, kernel: Kernel, form: Formulation, n_query: int | None = None):
    mode = formulation_spec(form).mode
    return build_neighbours(ps.x, ps.h, support=kernel.support, mode=mode, n_query=n_query)


def _lattice(dim: int, side: int, dx: float) -> np.ndarray:
    axes = [np.arange(side) * dx] * dim
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, dim)


def _irregular_cloud(dim: int, seed: int = 7, cslh: float = 1.3) -> ParticleSet:
    """Jittered lattice (+-0.25 dx) with +-15 % smoothing lengths and uneven weights."""
    rng = np.random.default_rng(seed + dim)
    side = SIDE[dim]
    dx = 1.0 / side
    x = _lattice(dim, side, dx) + rng.uniform(-0.25, 0.25, (side**dim, dim)) * dx
    n = x.shape[0]
    h = cslh * dx * rng.uniform(0.85, 1.15, n)
    m = dx**dim * rng.uniform(0.8, 1.2, n)
    rho = rng.uniform(0.9, 1.1, n)
    return ParticleSet(dim=dim, x=x, v=None, m=m, rho=rho, h=h)


def _regular_lattice(dim: int, cslh: float = 1.2) -> ParticleSet:
    side = SIDE[dim]
    dx = 1.0 / side
    x = _lattice(dim, side, dx)
    return ParticleSet(dim=dim, x=x, v=None, m=2.0 * dx**dim, rho=2.0, h=cslh * dx)


# ---- NumPy references ---------------------------------------------------------------------------
def _pairs(ps: ParticleSet, nl: NeighbourList, form: Formulation):
    spec = formulation_spec(form)
    i = np.repeat(np.arange(nl.n_query), nl.counts())
    j = nl.indices[: nl.n_pairs].astype(np.int64)
    hbar = spec.ci * ps.h[i] + spec.cj * ps.h[j]
    return i, j, hbar


def _reference_gradient(ps, nl, f, kernel, form):
    """sum_j (m_j / rho_i) (f_j - f_i) grad_i W(x_i - x_j, h_bar) with np.add.at (scalar f)."""
    i, j, hbar = _pairs(ps, nl, form)
    gw = kernel.grad(ps.x[i] - ps.x[j], hbar, ps.dim)
    out = np.zeros((nl.n_query, ps.dim))
    np.add.at(out, i, (ps.m[j] / ps.rho[i] * (f[j] - f[i]))[:, None] * gw)
    return out


def _reference_interpolation(ps, nl, f, kernel, form):
    i, j, hbar = _pairs(ps, nl, form)
    r = np.linalg.norm(ps.x[i] - ps.x[j], axis=-1)
    wij = ps.w[j] * kernel.w(r, hbar, ps.dim)
    nq = nl.n_query
    self_w = ps.w[:nq] * kernel.w(0.0, ps.h[:nq], ps.dim)
    num = self_w * f[:nq] + np.bincount(i, wij * f[j], minlength=nq)
    den = self_w + np.bincount(i, wij, minlength=nq)
    return num, den


# ---- tests --------------------------------------------------------------------------------------
def test_formulation_table() -> None:
    """LS-DYNA FORM numbers map to h_bar rules, renormalization and neighbour modes."""
    assert [int(f) for f in Formulation] == [0, 1, 2, 3]
    g, rg = formulation_spec(0), formulation_spec(Formulation.RENORMALIZED_GATHER)
    a, ra = formulation_spec(2), formulation_spec(3)
    assert (g.ci, g.cj, g.renormalized, g.mode) == (1.0, 0.0, False, NeighbourMode.GATHER)
    assert (rg.ci, rg.cj, rg.renormalized) == (1.0, 0.0, True)
    assert (a.ci, a.cj, a.renormalized, a.mode) == (0.5, 0.5, False, NeighbourMode.SYMMETRIC)
    assert ra.renormalized and ra.mode == NeighbourMode.SYMMETRIC
    with pytest.raises(ValueError, match="FORM must be"):
        formulation_spec(4)
    with pytest.raises(ValueError, match="neighbour mode"):
        FormulationSpec(0.5, 0.5, False, NeighbourMode.GATHER)
    with pytest.raises(ValueError, match="sum to 1"):
        FormulationSpec(1.0, 0.5, False, NeighbourMode.GATHER)


def test_wrong_neighbour_list_is_rejected() -> None:
    ps = _irregular_cloud(2)
    nl = _nlist(ps, CUBIC_SPLINE, Formulation.GATHER)
    with pytest.raises(ValueError, match="needs a SYMMETRIC neighbour list"):
        gradient(ps, nl, ps.x[:, 0], kernel=CUBIC_SPLINE, formulation=Formulation.AVERAGED)
    with pytest.raises(ValueError, match="rebuild it with support >= 3"):
        gradient(ps, nl, ps.x[:, 0], kernel=QUINTIC_SPLINE, formulation=Formulation.GATHER)
    with pytest.raises(ValueError, match="field must have shape"):
        interpolate(ps, nl, np.ones(3), kernel=CUBIC_SPLINE, formulation=0)


@pytest.mark.parametrize("form", list(Formulation), ids=lambda f: f.name)
@pytest.mark.parametrize("dim", DIMS)
def test_operators_match_numpy_reference(dim: int, form: Formulation) -> None:
    """Numba pair loops equal a NumPy evaluation of the same sums (plain operators)."""
    ps = _irregular_cloud(dim)
    nl = _nlist(ps, CUBIC_SPLINE, form)
    f = np.sin(3.0 * ps.x.sum(axis=1)) + ps.x[:, 0] ** 2
    num, den = _reference_interpolation(ps, nl, f, CUBIC_SPLINE, form)
    raw = interpolate(ps, nl, f, kernel=CUBIC_SPLINE, formulation=form, shepard=False)
    assert np.abs(raw - num).max() < 1e-12 * np.abs(num).max()
    shep = interpolate(ps, nl, f, kernel=CUBIC_SPLINE, formulation=form, shepard=True)
    assert np.abs(shep - num / den).max() < 1e-12 * np.abs(num / den).max()
    ref = _reference_gradient(ps, nl, f, CUBIC_SPLINE, form)
    plain = Formulation.GATHER if formulation_spec(form).ci == 1.0 else Formulation.AVERAGED
    g = gradient(ps, nl, f, kernel=CUBIC_SPLINE, formulation=plain)
    assert np.abs(g - ref).max() < 1e-12 * np.abs(ref).max()
    # The generic (k-component) loop agrees with the dimension-specialised scalar loop, and the
    # renormalized gradient is the plain one times L_i (both with the formulation's h_bar).
    if formulation_spec(form).renormalized:
        lmat = correction_matrices(ps, nl, kernel=CUBIC_SPLINE, formulation=form)
        ref = np.einsum("nb,nba->na", ref, lmat)
        g = gradient(ps, nl, f, kernel=CUBIC_SPLINE, formulation=form)
        assert np.abs(g - ref).max() < 1e-12 * np.abs(ref).max()
    g2 = gradient(ps, nl, np.stack([f, 2.0 * f], axis=1), kernel=CUBIC_SPLINE, formulation=form)
    assert g2.shape == (ps.n, 2, dim)
    assert np.abs(g2[:, 0] - g).max() < 1e-13 * np.abs(g).max()
    assert np.abs(g2[:, 1] - 2.0 * g).max() < 1e-13 * np.abs(g).max()
    # The velocity gradient (the time loop's pass, over each pair once) equals the generic loop.
    v = np.stack([f * (a + 1.0) + ps.x[:, a] ** 3 for a in range(dim)], axis=1)
    lv = velocity_gradient(ps, nl, v, kernel=CUBIC_SPLINE, formulation=form)
    generic = gradient(ps, nl, v[:, :, None], kernel=CUBIC_SPLINE, formulation=form)[:, :, 0]
    assert lv.shape == (ps.n, dim, dim)
    assert np.abs(lv - generic).max() < 1e-13 * np.abs(generic).max()


@pytest.mark.parametrize("kernel", KERNELS, ids=lambda k: k.name)
@pytest.mark.parametrize("form", list(Formulation), ids=lambda f: f.name)
@pytest.mark.parametrize("dim", DIMS)
def test_shepard_reproduces_constants(dim: int, form: Formulation, kernel: Kernel) -> None:
    """Shepard-normalised interpolation returns a constant to round-off on an irregular cloud.

    Without normalisation the same cloud gives errors of several per cent (which is why the
    renormalized formulations normalise).
    """
    ps = _irregular_cloud(dim)
    nl = _nlist(ps, kernel, form)
    c = -3.7
    got = interpolate(ps, nl, np.full(ps.n, c), kernel=kernel, formulation=form, shepard=True)
    assert np.abs(got - c).max() < 64 * EPS * abs(c)
    if formulation_spec(form).renormalized:
        default = interpolate(ps, nl, np.full(ps.n, c), kernel=kernel, formulation=form)
        assert np.array_equal(default, got)
    else:
        raw = interpolate(ps, nl, np.full(ps.n, c), kernel=kernel, formulation=form)
        assert np.abs(raw - c).max() > 1e-2 * abs(c)


@pytest.mark.parametrize("kernel", KERNELS, ids=lambda k: k.name)
@pytest.mark.parametrize("form", RENORMALIZED, ids=lambda f: f.name)
@pytest.mark.parametrize("dim", DIMS)
def test_renormalized_gradient_reproduces_linear_fields(
    dim: int, form: Formulation, kernel: Kernel
) -> None:
    """grad (a + b.x) = b and grad (A + B x) = B to round-off on an irregular cloud.

    Tolerance: the corrected gradient is G_i L_i with |G| |L| ~ |B| and a relative conditioning of
    the small matrices of O(10), so 1e3 eps |B| bounds the round-off; the plain gradient on the
    same cloud is off by more than 1e-2 |b| (measured 0.05-1), which the second assertion checks.
    """
    rng = np.random.default_rng(11)
    ps = _irregular_cloud(dim)
    nl = _nlist(ps, kernel, form)
    b = rng.normal(size=dim)
    f = 0.5 + ps.x @ b
    g = gradient(ps, nl, f, kernel=kernel, formulation=form)
    assert g.shape == (ps.n, dim)
    assert np.abs(g - b).max() < 1e3 * EPS * np.abs(b).max()
    plain = Formulation(int(form) - 1)
    g_plain = gradient(ps, nl, f, kernel=kernel, formulation=plain)
    assert np.abs(g_plain - b).max() > 1e-2 * np.abs(b).max()
    # A (2, 2)-tensor field, linear in x: every component gradient is exact.
    bt = rng.normal(size=(2, 2, dim))
    ft = 1.0 + np.einsum("cka,na->nck", bt, ps.x)
    gt = gradient(ps, nl, ft, kernel=kernel, formulation=form)
    assert gt.shape == (ps.n, 2, 2, dim)
    assert np.abs(gt - bt).max() < 1e3 * EPS * np.abs(bt).max()
    # Velocity gradient and divergence of v = c + A x. The velocity gradient is the time loop's
    # pass, compiled per kernel function: with the kernels no SPH part of the suite uses, the
    # same sums come from the field gradient (test_operators_match_numpy_reference ties them).
    a = rng.normal(size=(dim, dim))
    v = 0.1 + ps.x @ a.T
    if kernel is CUBIC_SPLINE:
        lv = velocity_gradient(ps, nl, v, kernel=kernel, formulation=form)
        div = divergence(ps, nl, v, kernel=kernel, formulation=form)
    else:
        lv = gradient(ps, nl, v, kernel=kernel, formulation=form)
        div = np.trace(lv, axis1=1, axis2=2)
    assert np.abs(lv - a).max() < 1e3 * EPS * np.abs(a).max()
    assert np.abs(div - np.trace(a)).max() < 1e3 * EPS * np.abs(a).max() * dim


@pytest.mark.parametrize("form", list(Formulation), ids=lambda f: f.name)
@pytest.mark.parametrize("dim", DIMS)
def test_difference_form_is_exact_for_constants(dim: int, form: Formulation) -> None:
    """gradient(const) = 0 exactly: the f_j - f_i form cancels pair by pair."""
    ps = _irregular_cloud(dim)
    nl = _nlist(ps, CUBIC_SPLINE, form)
    g = gradient(ps, nl, np.full(ps.n, 2.5), kernel=CUBIC_SPLINE, formulation=form)
    assert np.abs(g).max() == 0.0


@pytest.mark.parametrize("form", RENORMALIZED, ids=lambda f: f.name)
@pytest.mark.parametrize("dim", DIMS)
def test_correction_matrices(dim: int, form: Formulation) -> None:
    """L_i inverts M_i = sum_j (m_j / rho_i) (x_j - x_i) ⊗ grad_i W_ij (NumPy reference), is
    symmetric, and an isolated particle falls back to the identity and is counted."""
    ps = _irregular_cloud(dim)
    # Append a far-away isolated particle.
    far = ParticleSet(dim=dim, x=np.full((1, dim), 50.0), v=None, m=ps.m[0], rho=1.0, h=ps.h[0])
    far.gid[:] = ps.n
    ps = ParticleSet.concatenate([ps, far])
    nl = _nlist(ps, CUBIC_SPLINE, form)
    lmat, singular = correction_matrices(
        ps, nl, kernel=CUBIC_SPLINE, formulation=form, return_singular=True
    )
    assert lmat.shape == (ps.n, dim, dim)
    assert singular.sum() == 1 and singular[-1]
    assert np.array_equal(lmat[-1], np.eye(dim))
    i, j, hbar = _pairs(ps, nl, form)
    gw = CUBIC_SPLINE.grad(ps.x[i] - ps.x[j], hbar, dim)
    mref = np.zeros((nl.n_query, dim, dim))
    wij = ps.m[j] / ps.rho[i]
    np.add.at(mref, i, wij[:, None, None] * (ps.x[j] - ps.x[i])[:, :, None] * gw[:, None, :])
    prod = np.einsum("nab,nbc->nac", mref[:-1], lmat[:-1])
    assert np.abs(prod - np.eye(dim)).max() < 1e-12
    assert np.abs(lmat - lmat.transpose(0, 2, 1)).max() < 1e-12 * np.abs(lmat).max()


@pytest.mark.parametrize("form", RENORMALIZED, ids=lambda f: f.name)
def test_few_neighbours_fall_back_to_plain_gradient(form: Formulation) -> None:
    """In 2D a particle with collinear neighbours has a rank-1 M: L = I, plain gradient kept.

    Three particles on a line (singular) and a triangle (2 neighbours each, regular).
    """
    x = np.array([[0.0, 0.0], [0.1, 0.0], [-0.1, 0.0], [5.0, 5.0], [5.06, 5.02], [4.98, 5.07]])
    ps = ParticleSet(dim=2, x=x, v=None, m=0.01, rho=1.0, h=0.1)
    nl = _nlist(ps, CUBIC_SPLINE, form)
    _, singular = correction_matrices(
        ps, nl, kernel=CUBIC_SPLINE, formulation=form, return_singular=True
    )
    assert singular.tolist() == [True, True, True, False, False, False]
    f = 1.0 + 2.0 * x[:, 0] - 3.0 * x[:, 1]
    g = gradient(ps, nl, f, kernel=CUBIC_SPLINE, formulation=form)
    g_plain = gradient(ps, nl, f, kernel=CUBIC_SPLINE, formulation=Formulation(int(form) - 1))
    assert np.abs(g[:3] - g_plain[:3]).max() < 1e-14 * np.abs(g_plain[:3]).max()
    assert np.abs(g_plain[:3] - [2.0, -3.0]).max() > 0.5
    assert np.abs(g[3:] - [2.0, -3.0]).max() < 1e-12


def _mu2(kernel: Kernel, dim: int) -> float:
    """Second moment integral |q|^2 theta(q) d^d q by Gauss-Legendre on the spline pieces."""
    t, wt = np.polynomial.legendre.leggauss(12)
    sphere = {1: 2.0, 2: 2.0 * np.pi, 3: 4.0 * np.pi}[dim]
    total = 0.0
    for a, b in itertools.pairwise([0.0, 1.0, 2.0]):
        q = 0.5 * (b - a) * t + 0.5 * (a + b)
        th = np.array([kernel.theta(v, dim) for v in q])
        total += 0.5 * (b - a) * np.sum(wt * th * q ** (dim + 1))
    return sphere * total


def _lattice_around(x0: np.ndarray, h: float, dx: float) -> np.ndarray:
    """Lattice x0 + dx m covering the support ball of x0 (radius 2h), x0 first."""
    dim = x0.shape[0]
    m = int(np.ceil(2.0 * h / dx)) + 1
    g = np.stack(np.meshgrid(*[np.arange(-m, m + 1)] * dim, indexing="ij"), -1).reshape(-1, dim)
    g = g[np.argsort(np.abs(g).sum(axis=1), kind="stable")]
    return x0 + g * dx


@pytest.mark.parametrize("form", PLAIN, ids=lambda f: f.name)
@pytest.mark.parametrize("dim", DIMS)
def test_plain_gradient_converges_at_second_order(dim: int, form: Formulation) -> None:
    """Observed order 2 of the plain SPH gradient of f = sin(k.x + 0.3) on a lattice.

    Theory. At a lattice point x_i (uniform w = dx^d, h fixed) the lattice-symmetric sum
    sum_j w_j grad W_ij vanishes, and sum_j w_j f_j grad W_ij is the lattice quadrature of
    grad (W * f) = W^(k) grad f with W^(k) = 1 - mu2 |k|^2 h^2 / (2d) + O(h^4),
    mu2 = integral |q|^2 theta(q) d^dq. So the smoothing error is
    |G - grad f| / |grad f| = mu2 |k|^2 h^2 / (2d) (1 + O(h^2)): order 2 with a known constant.
    The lattice-sum (aliasing) error adds eps(h/dx) grad f, which depends on h/dx only; it does
    not vanish under refinement at fixed non-integer h/dx (measured for the cubic spline:
    2e-2 in 1D at h/dx = 1.2; 1e-2 / 2e-2 in 2D / 3D at h/dx = 1). Two clean setups:
    * 1D, h/dx = 2: the cubic B-spline has knots at spacing h and integer h/dx satisfies the
      Strang-Fix conditions, so lattice sums of cubics are exact (eps = 0);
    * 2D and 3D, where the radial spline has no such property: dx = h^2 / 0.8, i.e.
      h/dx = 0.8 / h -> infinity; measured |eps| <= 2e-4 at h/dx = 4 (the coarsest level,
      against a smoothing error of 4e-2) and <= 2e-6 from h/dx = 8 on.
    Both formulations coincide for constant h (h_bar = h) and must give the same order. As a
    contrast, the 1D error at fixed h/dx = 1.2 stalls at the aliasing floor (order ~ 0).
    """
    kernel = CUBIC_SPLINE
    x0 = np.array([0.1, 0.2, 0.3])[:dim]
    kvec = np.array([2.0, -1.3, 1.7])[:dim]
    if dim == 1:
        hs = np.array([0.2, 0.1, 0.05, 0.025])
        dxs = hs / 2.0
    else:
        hs = np.array([0.2, 0.14, 0.1, 0.07])
        dxs = hs**2 / 0.8
    errs = []
    for h, dx in zip(hs, dxs, strict=True):
        x = _lattice_around(x0, h, dx)
        ps = ParticleSet(dim=dim, x=x, v=None, m=dx**dim, rho=1.0, h=h)
        nl = _nlist(ps, kernel, form, n_query=1)
        f = np.sin(x @ kvec + 0.3)
        g = gradient(ps, nl, f, kernel=kernel, formulation=form)[0]
        exact = kvec * np.cos(x0 @ kvec + 0.3)
        errs.append(np.linalg.norm(g - exact) / np.linalg.norm(exact))
    errs = np.array(errs)
    order = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert 1.95 < order < 2.05, (order, errs)
    # The leading constant: err / (mu2 |k|^2 h^2 / 2d) -> 1 with an O((kh)^2) correction.
    predicted = _mu2(kernel, dim) * (kvec @ kvec) * hs**2 / (2 * dim)
    assert abs(errs[-1] / predicted[-1] - 1.0) < 1e-2
    if dim == 1:
        stalled = []
        for h in hs:
            x = _lattice_around(x0, h, h / 1.2)
            ps = ParticleSet(dim=1, x=x, v=None, m=h / 1.2, rho=1.0, h=h)
            g = gradient(
                ps,
                _nlist(ps, kernel, form, n_query=1),
                np.sin(x @ kvec + 0.3),
                kernel=kernel,
                formulation=form,
            )[0]
            exact = kvec * np.cos(x0 @ kvec + 0.3)
            stalled.append(np.linalg.norm(g - exact) / np.linalg.norm(exact))
        assert abs(np.polyfit(np.log(hs[-2:]), np.log(stalled[-2:]), 1)[0]) < 0.1
        assert stalled[-1] > 1e-2


@pytest.mark.parametrize("dim", DIMS)
def test_weight_rate_is_exact_for_linear_velocity(dim: int) -> None:
    """dw_i/dt = div(v) w_i (eq. 1.1 ii) exactly for v = c + A x, renormalized, on a lattice.

    Boundary particles included: renormalization makes the truncated supports exact too. The
    plain gradient is wrong at the boundary (missing half its support), checked as contrast.
    The cubic spline only: the rate runs the time loop's velocity-gradient pass, compiled per
    kernel function (the other kernels' linear exactness is checked on the field gradient).
    """
    kernel = CUBIC_SPLINE
    rng = np.random.default_rng(5)
    ps = _regular_lattice(dim)
    a = rng.normal(size=(dim, dim))
    ps.v[:] = 0.2 + ps.x @ a.T
    for form in RENORMALIZED:
        nl = _nlist(ps, kernel, form)
        rate = weight_rate(ps, nl, kernel=kernel, formulation=form)
        exact = np.trace(a) * ps.w
        assert np.abs(rate - exact).max() < 1e3 * EPS * np.abs(a).max() * dim * ps.w.max()
        plain = weight_rate(ps, nl, kernel=kernel, formulation=Formulation(int(form) - 1))
        assert np.abs(plain - exact).max() > 1e-2 * np.abs(exact).max()


@pytest.mark.parametrize("dim", DIMS)
def test_averaged_pair_term_is_antisymmetric(dim: int) -> None:
    """sum_i w_i sum_j w_j (f_i + f_j) grad_i W_ij = 0 with h_bar = (h_i + h_j) / 2.

    grad_i W(x_i - x_j, h_bar_ij) = -grad_j W(x_j - x_i, h_bar_ji) pair by pair, so the total
    cancels to round-off (relative to sum of |terms|): the property behind exact momentum
    conservation. With the gather h_bar = h_i and varying h it does not cancel.
    """
    ps = _irregular_cloud(dim)
    f = 1.0 + np.cos(4.0 * ps.x.sum(axis=1))
    totals = {}
    for form in (Formulation.AVERAGED, Formulation.GATHER):
        nl = _nlist(ps, CUBIC_SPLINE, form)
        s = symmetric_gradient(ps, nl, f, kernel=CUBIC_SPLINE, formulation=form)
        assert s.shape == (ps.n, dim)
        scale = np.abs(ps.w[:, None] * s).sum()
        totals[form] = np.abs((ps.w[:, None] * s).sum(axis=0)).max() / scale
    assert totals[Formulation.AVERAGED] < 1e3 * EPS
    assert totals[Formulation.GATHER] > 1e-4


def test_ghost_particles_contribute_but_are_not_queried() -> None:
    """Results cover the n_query owned particles; ghosts (after them) enter the sums.

    Splitting a 1D cloud into owned [0, 0.5) and ghosts gives, at the owned particles, the
    same gradient as the full cloud.
    """
    ps = _irregular_cloud(1)
    order = np.argsort(ps.x[:, 0] >= 0.5, kind="stable")
    ps = ps.subset(order)
    n_own = int(np.sum(ps.x[:, 0] < 0.5))
    ps.n_owned = n_own
    f = np.exp(ps.x[:, 0])
    for form in Formulation:
        nl_full = _nlist(ps, CUBIC_SPLINE, form)
        nl_own = _nlist(ps, CUBIC_SPLINE, form, n_query=n_own)
        full = gradient(ps, nl_full, f, kernel=CUBIC_SPLINE, formulation=form)
        part = gradient(ps, nl_own, f, kernel=CUBIC_SPLINE, formulation=form)
        assert part.shape == (n_own, 1)
        assert np.array_equal(part, full[:n_own])
