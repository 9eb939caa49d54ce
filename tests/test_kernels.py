"""Smoothing kernels: normalisation, moments, continuity and gradients in 1, 2 and 3D."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from fenics_sph.sph.kernels import (
    CUBIC_SPLINE,
    QUINTIC_SPLINE,
    WENDLAND_C2,
    Kernel,
    KernelType,
    get_kernel,
)

#: no communicator, part or mesh here: under mpiexec one rank runs each test (conftest)
pytestmark = pytest.mark.comm_free

KERNELS = [CUBIC_SPLINE, QUINTIC_SPLINE, WENDLAND_C2]
DIMS = [1, 2, 3]
EPS = np.finfo(float).eps

# Surface of the unit sphere in d dimensions: the radial measure is S_d r^(d-1) dr.
SPHERE = {1: 2.0, 2: 2.0 * math.pi, 3: 4.0 * math.pi}


def _breaks(kernel: Kernel) -> list[float]:
    """The q where the kernel's polynomial pieces meet (Wendland C2 is a single piece)."""
    if kernel is WENDLAND_C2:
        return [2.0]
    return [float(q) for q in range(1, int(kernel.support) + 1)]


def _radial_rule(kernel: Kernel, npts: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on each polynomial piece of [0, support].

    On each piece the integrands below are polynomials of degree <= 5 + 3 in q, so a 12-point
    rule (exact to degree 23) integrates them to round-off.
    """
    t, wt = np.polynomial.legendre.leggauss(npts)
    edges = [0.0, *_breaks(kernel)]
    q = np.concatenate([0.5 * (b - a) * t + 0.5 * (a + b) for a, b in itertools.pairwise(edges)])
    w = np.concatenate([0.5 * (b - a) * wt for a, b in itertools.pairwise(edges)])
    return q, w


@pytest.mark.parametrize("dim", DIMS)
@pytest.mark.parametrize("kernel", KERNELS, ids=lambda k: k.name)
def test_normalisation(kernel: Kernel, dim: int) -> None:
    """integral W(r, h) d^d x = S_d integral_0^R W(r, h) r^(d-1) dr = 1 for any h."""
    h = 0.7
    q, wq = _radial_rule(kernel)
    r, wr = q * h, wq * h
    total = SPHERE[dim] * np.sum(wr * kernel.w(r, h, dim) * r ** (dim - 1))
    assert abs(total - 1.0) < 1e-12


@pytest.mark.parametrize("dim", DIMS)
@pytest.mark.parametrize("kernel", KERNELS, ids=lambda k: k.name)
def test_gradient_second_moment(kernel: Kernel, dim: int) -> None:
    """integral x_a dW/dx_b dx = -delta_ab, i.e. S_d / d integral_0^R dW/dr r^d dr = -1.

    (Integration by parts of the normalisation.) This ties ``dtheta`` to ``theta``: a wrong
    derivative fails it even when theta itself is right.
    """
    h = 1.3
    q, wq = _radial_rule(kernel)
    r, wr = q * h, wq * h
    total = SPHERE[dim] / dim * np.sum(wr * kernel.dwdr(r, h, dim) * r**dim)
    assert abs(total + 1.0) < 1e-12


def _tensor_rule(radius: float, dim: int) -> tuple[np.ndarray, np.ndarray]:
    """Composite 4-point Gauss rule on [-R, R]^d, cells of width 1/2 symmetric about 0."""
    t, wt = np.polynomial.legendre.leggauss(4)
    edges = np.arange(-radius, radius + 0.25, 0.5)
    a, b = edges[:-1, None], edges[1:, None]
    x1 = (0.5 * (b - a) * t + 0.5 * (a + b)).ravel()
    w1 = (0.5 * (b - a) * wt).ravel()
    grids = np.meshgrid(*([x1] * dim), indexing="ij")
    weights = np.meshgrid(*([w1] * dim), indexing="ij")
    x = np.stack([g.ravel() for g in grids], axis=-1)
    w = np.prod(np.stack([g.ravel() for g in weights], axis=-1), axis=-1)
    return x, w


@pytest.mark.parametrize("dim", DIMS)
@pytest.mark.parametrize("kernel", KERNELS, ids=lambda k: k.name)
def test_first_moment_and_gradient_integral(kernel: Kernel, dim: int) -> None:
    """integral x W dx = 0 and integral grad W dx = 0 (to 1e-8), on a Cartesian rule.

    The rule is a tensor product of composite Gauss rules, symmetric about the kernel centre, so
    the odd moments vanish exactly for an even W and an odd grad W: the test checks that the
    implementation has these parities (W(-x) = W(x), grad W(-x) = -grad W(x)) through the
    public ``w`` and ``grad`` helpers. The same rule integrates W itself only approximately (W
    is piecewise polynomial in r, not in x), which we bound loosely as a sanity check.
    """
    h = 1.0
    x, wq = _tensor_rule(kernel.support * h, dim)
    r = np.linalg.norm(x, axis=-1)
    w = kernel.w(r, h, dim)
    first = (wq[:, None] * x * w[:, None]).sum(axis=0)
    grad_int = (wq[:, None] * kernel.grad(x, h, dim)).sum(axis=0)
    assert np.abs(first).max() < 1e-8
    assert np.abs(grad_int).max() < 1e-8
    # Cartesian quadrature of the zeroth moment: its error comes from the kinks of W in r.
    assert abs(np.sum(wq * w) - 1.0) < 1e-3


@pytest.mark.parametrize("dim", DIMS)
@pytest.mark.parametrize("kernel", KERNELS, ids=lambda k: k.name)
def test_continuity_at_breaks(kernel: Kernel, dim: int) -> None:
    """theta and dtheta are continuous where the polynomial pieces meet and vanish at support.

    The one-sided values at q = k (1 +- 1e-9) differ by |derivative| * 2e-9 for a continuous
    function; a wrong coefficient in one piece makes a jump of O(1e-2).
    """
    delta = 1e-9
    for qb in [*_breaks(kernel), 1.0]:
        for fn in (kernel.theta, kernel.dtheta):
            lo, hi = fn(qb * (1.0 - delta), dim), fn(qb * (1.0 + delta), dim)
            scale = abs(fn(0.5, dim)) + abs(kernel.theta(0.0, dim))
            assert abs(lo - hi) < 1e-7 * scale, (qb, fn, lo, hi)
    s = kernel.support
    assert kernel.theta(s, dim) == 0.0
    assert abs(kernel.theta(s * (1.0 - 1e-6), dim)) < 1e-12
    assert abs(kernel.dtheta(s * (1.0 - 1e-6), dim)) < 1e-9
    assert kernel.theta(s * 1.01, dim) == 0.0
    assert kernel.dtheta(s * 1.01, dim) == 0.0
    # The kernels are smooth at the origin: dtheta(0) = 0 (no cusp).
    assert abs(kernel.dtheta(0.0, dim)) < 1e-15


def _random_points_off_breaks(kernel: Kernel, dim: int, n: int, h: float) -> np.ndarray:
    """Points with q = r / h inside the support and at least 1e-3 away from any break."""
    rng = np.random.default_rng(1234 + dim)
    out = []
    while len(out) < n:
        p = rng.uniform(-kernel.support * h, kernel.support * h, dim)
        q = np.linalg.norm(p) / h
        if q < kernel.support - 1e-3 and min(abs(q - b) for b in _breaks(kernel)) > 1e-3:
            out.append(p)
    return np.array(out)


@pytest.mark.parametrize("dim", DIMS)
@pytest.mark.parametrize("kernel", KERNELS, ids=lambda k: k.name)
def test_gradient_matches_finite_difference(kernel: Kernel, dim: int) -> None:
    """grad W(dx) equals the central difference (W(dx + s e_a) - W(dx - s e_a)) / 2s.

    With s = 1e-6 h the truncation error is s^2 |W'''| / 6 ~ 1e-13 and the round-off
    eps |W| / s ~ 1e-10, so 1e-7 (relative to max |grad W|) separates right from wrong.
    """
    h = 0.8
    x = _random_points_off_breaks(kernel, dim, 50, h)
    grad = kernel.grad(x, h, dim)
    step = 1e-6 * h
    fd = np.empty_like(x)
    for a in range(dim):
        e = np.zeros(dim)
        e[a] = step
        wp = kernel.w(np.linalg.norm(x + e, axis=-1), h, dim)
        wm = kernel.w(np.linalg.norm(x - e, axis=-1), h, dim)
        fd[:, a] = (wp - wm) / (2.0 * step)
    scale = np.abs(grad).max()
    assert np.abs(grad - fd).max() < 1e-7 * scale
    # The jitted dtheta is the derivative of the jitted theta.
    q = np.linalg.norm(x, axis=-1) / h
    ds = 1e-6
    fdq = np.array([(kernel.theta(v + ds, dim) - kernel.theta(v - ds, dim)) / (2 * ds) for v in q])
    dq = np.array([kernel.dtheta(v, dim) for v in q])
    assert np.abs(fdq - dq).max() < 1e-7 * np.abs(dq).max()


@pytest.mark.parametrize("dim", DIMS)
def test_cubic_spline_is_lacome_eq_2_1(dim: int) -> None:
    """theta(y) = C (1 - 3/2 y^2 + 3/4 y^3) for y <= 1, C/4 (2 - y)^3 for 1 < y <= 2."""
    c = {1: 2.0 / 3.0, 2: 10.0 / (7.0 * math.pi), 3: 1.0 / math.pi}[dim]
    for y in (0.0, 0.3, 1.0, 1.5, 2.0, 2.5):
        ref = c * (1 - 1.5 * y**2 + 0.75 * y**3) if y <= 1 else c * 0.25 * max(2 - y, 0) ** 3
        assert abs(CUBIC_SPLINE.theta(y, dim) - ref) < 4 * EPS * c
    # W = theta(r / h) / h^d.
    assert abs(CUBIC_SPLINE.w(0.3, 0.5, dim) - CUBIC_SPLINE.theta(0.6, dim) / 0.5**dim) < 1e-14


def test_get_kernel_lookup() -> None:
    assert get_kernel(0) is CUBIC_SPLINE
    assert get_kernel("quintic spline") is QUINTIC_SPLINE
    assert get_kernel(KernelType.WENDLAND_C2) is WENDLAND_C2
    with pytest.raises(ValueError, match="SPHKERN"):
        get_kernel(7)
    with pytest.raises(ValueError, match="unknown kernel"):
        get_kernel("gaussian")
