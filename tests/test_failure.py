"""Material-point failure against the analytic integration of each damage law.

Johnson-Cook damage ``D = int d eps_p / eps_f(sigma*, eps_dot*, T*)`` on paths of prescribed
triaxiality: constant (uniaxial tension 1/3, shear 0, compression -1/3: failure at
``eps_p = eps_f``), linearly varying (closed-form integral), at a constant rate (D4) and
temperature (D5); spall, *MAT_ADD_EROSION criteria and the MAT 3 failure strain.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fenics_sph.materials import JohnsonCook, PlasticKinematic
from fenics_sph.materials.failure import (
    IMPULSE_COLUMN,
    STATUS_ERODE,
    STATUS_FAILED,
    STRAIN_COLUMN,
    Failure,
    failure_all,
    failure_of,
    principal_stress_max,
)

#: no communicator, part or mesh here: under mpiexec one rank runs each test (conftest)
pytestmark = pytest.mark.comm_free

RHO0 = 7850.0
G = 80.0e9
A = 490.0e6
# Johnson and Cook (1985), 4340 steel: D1..D5
D = (0.05, 3.44, -2.12, 0.002, 0.61)


def _jc(**kw):
    base = dict(g=G, a=A, b=0.0, n=1.0, d1=D[0], d2=D[1], d3=D[2])
    base.update(kw)
    return JohnsonCook(RHO0, **base)


def _drive(strength, fail, triax_of, *, rate=100.0, dt=1.0e-6, steps=40000, t0=None):
    """Isochoric stretching at the effective rate ``rate``; p = -triax(eps_p) q each step.

    Returns (eps_p, status, damage) after every step, stopping 3 steps after failure.
    """
    f, props = strength.update, strength.props()
    nh = strength.n_hist
    hist = np.zeros((1, nh + 3))
    hist[:, :nh] = strength.init_hist(1)
    if t0 is not None:
        hist[0, 1] = t0
    s = np.zeros((1, 3, 3))
    p = np.zeros(1)
    d = np.diag([rate, -0.5 * rate, -0.5 * rate])
    w = np.zeros((3, 3))
    fp = fail.props()
    act = np.ones(1, dtype=bool)
    status = np.zeros(1)
    eps, sts, dam = [], [], []
    left = -1
    for k in range(steps):
        f(s[0], d, w, dt, RHO0, 0.0, props, hist[0])
        q = math.sqrt(1.5 * float(np.sum(s[0] * s[0])))
        p[0] = -triax_of(hist[0, 0]) * q
        failure_all(fp, s, p, hist, nh, (k + 1) * dt, dt, act, status)
        eps.append(hist[0, 0])
        sts.append(status[0])
        dam.append(hist[0, nh])
        if status[0] != 0.0 and left < 0:
            left = 3
        if left > 0:
            left -= 1
        elif left == 0:
            break
    return np.array(eps), np.array(sts), np.array(dam)


def _bisect(fn, lo, hi):
    flo = fn(lo)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        fm = fn(mid)
        if (fm > 0.0) == (flo > 0.0):
            lo, flo = mid, fm
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _first_failure(eps, status):
    assert (status != 0).any(), "the point never failed"
    k = int(np.argmax(status != 0))
    return k, eps[k]


@pytest.mark.parametrize("triax", [1.0 / 3.0, 0.0, -1.0 / 3.0])
def test_johnson_cook_constant_triaxiality(triax):
    m = _jc()
    fail = failure_of(m)
    eps_f = D[0] + D[1] * math.exp(D[2] * triax)
    assert fail.johnson_cook_strain(triax) == pytest.approx(eps_f, rel=1e-15)
    eps, status, dam = _drive(m, fail, lambda e: triax, dt=eps_f / (100.0 * 5000))
    k, e_fail = _first_failure(eps, status)
    de = eps[k] - eps[k - 1]
    # D = eps_p / eps_f exactly on this path: failure in the step that crosses eps_f
    assert eps[k - 1] < eps_f <= e_fail <= eps_f + de
    np.testing.assert_allclose(dam[:k], eps[:k] / eps_f, rtol=1e-12)
    assert status[k] == STATUS_ERODE
    assert status[-1] == STATUS_ERODE
    # a failed point carries no deviator (the strength's own failed flag stops it)
    assert m.hist_names[2] == "failed"


def test_johnson_cook_sign_convention():
    """Published D3 < 0: tension (sigma* > 0) fails earlier than compression."""
    fail = failure_of(_jc())
    assert fail.johnson_cook_strain(1.0 / 3.0) < fail.johnson_cook_strain(-1.0 / 3.0)


def test_johnson_cook_varying_triaxiality():
    # sigma*(eps) = a + b eps: int_0^e dx / (D1 + D2 exp(c (a + b x))) in closed form
    a, b = -0.2, 8.0
    d1, d2, d3 = D[:3]
    m = _jc()
    fail = failure_of(m)

    def damage(e):
        c = d3 * b
        k = d2 * math.exp(d3 * a)
        # int dx / (d1 + k e^{cx}) = x/d1 - ln(d1 + k e^{cx}) / (c d1)
        return e / d1 - (math.log(d1 + k * math.exp(c * e)) - math.log(d1 + k)) / (c * d1)

    e_star = _bisect(lambda e: damage(e) - 1.0, 1e-6, 5.0)
    eps, status, dam = _drive(m, fail, lambda e: a + b * e, rate=50.0)
    k, e_fail = _first_failure(eps, status)
    de = eps[k] - eps[k - 1]
    # forward evaluation of eps_f: an O(de) error per unit strain, bounded here by 3 steps
    assert abs(e_fail - e_star) <= 3.0 * de
    np.testing.assert_allclose(dam[k // 2], damage(eps[k // 2]), rtol=5e-3)


def test_johnson_cook_rate_and_temperature_terms():
    rate, epso = 2000.0, 1.0
    t_room, t_melt, t_fix = 293.0, 1793.0, 893.0
    m = _jc(d4=D[3], d5=D[4], epso=epso, tr=t_room, tm=t_melt, m=1.0)
    fail = failure_of(m)
    triax = 1.0 / 3.0
    tstar = (t_fix - t_room) / (t_melt - t_room)
    eps_f = (
        (D[0] + D[1] * math.exp(D[2] * triax))
        * (1.0 + D[3] * math.log(rate / epso))
        * (1.0 + D[4] * tstar)
    )
    dt = eps_f / (rate * 5000)
    eps, status, _ = _drive(m, fail, lambda e: triax, rate=rate, dt=dt, t0=t_fix)
    k, e_fail = _first_failure(eps, status)
    de = eps[k] - eps[k - 1]
    assert eps[k - 1] < eps_f <= e_fail <= eps_f + de
    # the plastic strain rate reached the total rate (perfect plasticity) well before failure
    assert de / dt == pytest.approx(rate, rel=1e-9)


def test_efmin_bounds_failure_strain():
    fail = Failure(d1=0.0, d2=0.5, d3=-10.0, efmin=0.05)
    assert fail.johnson_cook_strain(1.0) == 0.05  # 0.5 exp(-10) < 0.05


def test_spall_hydrostatic_and_principal():
    # SPALL 3: p <= PC fails the point (no erosion), which keeps compression only
    m = _jc(pc=-1.0e9, spall=3)
    fail = failure_of(m)
    assert fail.spall == 3 and fail.pc == -1.0e9
    s = np.zeros((2, 3, 3))
    p = np.array([-0.9e9, -1.1e9])
    hist = np.zeros((2, 6))
    st = np.zeros(2)
    n = failure_all(fail.props(), s, p, hist, 3, 0.0, 1e-6, np.ones(2, bool), st)
    assert n == 1
    assert st.tolist() == [0.0, STATUS_FAILED]
    assert p.tolist() == [-0.9e9, -1.1e9]  # the pass changes no stress (the parts do)
    assert hist[1, 2] == 1.0  # the strength's failed flag
    # SPALL 2: sigma_1 >= -PC, with a deviator that makes sigma_1 exceed |PC| at p = 0
    m2 = _jc(pc=-1.0e9, spall=2)
    f2 = failure_of(m2)
    s = np.zeros((2, 3, 3))
    s[:, 0, 0] = [0.9e9, 1.2e9]
    s[:, 1, 1] = s[:, 2, 2] = -0.5 * s[:, 0, 0]
    p = np.zeros(2)
    hist = np.zeros((2, 6))
    failure_all(f2.props(), s, p, hist, 3, 0.0, 1e-6, np.ones(2, bool), st)
    assert st.tolist() == [0.0, STATUS_FAILED]
    assert hist[:, 2].tolist() == [0.0, 1.0]


def test_principal_stress_against_eigvalsh():
    rng = np.random.default_rng(7)
    for _ in range(200):
        a = rng.normal(size=(3, 3))
        sym = 0.5 * (a + a.T)
        dev = sym - np.trace(sym) / 3.0 * np.eye(3)
        p = rng.normal()
        ref = np.linalg.eigvalsh(dev - p * np.eye(3)).max()
        assert principal_stress_max(dev, p) == pytest.approx(ref, abs=1e-12 * (1 + abs(ref)))


@pytest.mark.parametrize(
    ("fail", "state", "expect"),
    [
        (Failure(mxpres=2.0e9), (0.0, 2.1e9, 0.0), True),
        (Failure(mxpres=2.0e9), (0.0, 1.9e9, 0.0), False),
        (Failure(mnpres=-1.0e9), (0.0, -1.1e9, 0.0), True),
        (Failure(mnpres=-1.0e9), (0.0, -0.9e9, 0.0), False),
        (Failure(sigvm=1.0e9), (1.0e9 / 1.5, 0.0, 0.0), True),  # q = 1.5 s_xx
        (Failure(sigvm=1.0e9), (0.9e9 / 1.5, 0.0, 0.0), False),
        (Failure(sigp1=1.0e9), (0.5e9, -0.6e9, 0.0), True),  # sigma_1 = s_xx - p = 1.1e9
        (Failure(sigp1=1.0e9), (0.5e9, -0.4e9, 0.0), False),
        (Failure(effeps=0.2), (0.0, 0.0, 0.21), True),
        (Failure(effeps=0.2), (0.0, 0.0, 0.19), False),
        (Failure(failtm=1.0e-3), (0.0, 0.0, 0.0), True),  # t = 2e-3 below
        (Failure(effeps=0.2, mxpres=2.0e9, ncs=2), (0.0, 0.0, 0.21), False),
        (Failure(effeps=0.2, mxpres=2.0e9, ncs=2), (0.0, 2.1e9, 0.21), True),
    ],
)
def test_add_erosion_criteria(fail, state, expect):
    sxx, p, ep = state
    s = np.zeros((1, 3, 3))
    s[0] = np.diag([sxx, -0.5 * sxx, -0.5 * sxx])
    hist = np.zeros((1, 4))
    hist[0, 0] = ep
    st = np.zeros(1)
    failure_all(fail.props(), s, np.array([p]), hist, 1, 2.0e-3, 1e-6, np.ones(1, bool), st)
    assert (st[0] == STATUS_ERODE) == expect


@pytest.mark.parametrize(
    ("fail", "eps", "expect"),
    [
        (Failure(mxeps=0.1), (0.1, -0.3), True),  # eps_1 reaches MXEPS
        (Failure(mxeps=0.1), (0.0999, -0.3), False),
        (Failure(mneps=-0.1), (0.3, -0.1), True),  # eps_3 falls to MNEPS
        (Failure(mneps=-0.1), (0.3, -0.0999), False),
        (Failure(mxeps=0.1, mneps=-0.1, ncs=2), (0.2, -0.05), False),
        (Failure(mxeps=0.1, mneps=-0.1, ncs=2), (0.2, -0.15), True),
        (Failure(mxeps=0.1), (math.nan, math.nan), False),  # strains not written
        # EPSSH: (eps_1 - eps_3) / 2 reaches it
        (Failure(epssh=0.2), (0.25, -0.15), True),
        (Failure(epssh=0.2), (0.25, -0.1499), False),
        # VOLEPS > 0: ln J reaches it; < 0: ln J falls to it; a dilatation never meets a
        # negative one, nor a compression a positive one
        (Failure(voleps=0.05), (0.3, -0.1, 0.05), True),
        (Failure(voleps=0.05), (0.3, -0.1, 0.0499), False),
        (Failure(voleps=0.05), (0.3, -0.1, -0.2), False),
        (Failure(voleps=-0.05), (0.3, -0.1, -0.05), True),
        (Failure(voleps=-0.05), (0.3, -0.1, -0.0499), False),
        (Failure(voleps=-0.05), (0.3, -0.1, 0.2), False),
    ],
)
def test_principal_strain_criteria(fail, eps, expect):
    """MXEPS, MNEPS, EPSSH and VOLEPS read the principal strains and ln J a part writes after
    the failure's 3 columns, and only when the criteria were packed for such a part
    (``props(strain=True)``)."""
    assert fail.n_columns(strain=True) == STRAIN_COLUMN + 3 and fail.n_columns() == Failure.n_hist
    hist = np.zeros((1, 1 + STRAIN_COLUMN + 3))
    hist[0, 1 + STRAIN_COLUMN : 1 + STRAIN_COLUMN + len(eps)] = eps
    for strain in (True, False):
        st = np.zeros(1)
        h = hist.copy()
        failure_all(fail.props(strain=strain), np.zeros((1, 3, 3)), np.zeros(1), h, 1, 0.0,
                    1e-6, np.ones(1, bool), st)  # fmt: skip
        assert (st[0] == STATUS_ERODE) == (expect and strain)


def test_plastic_kinematic_fs_erodes():
    m = PlasticKinematic(RHO0, e=210e9, pr=0.3, sigy=250e6, beta=1.0, fs=0.01)
    fail = failure_of(m)
    assert fail.fs == 0.01 and fail.failed_index == 1
    eps, status, _ = _drive(m, fail, lambda e: 1.0 / 3.0, rate=100.0, dt=1e-6)
    k, e_fail = _first_failure(eps, status)
    assert eps[k - 1] < 0.01 <= e_fail
    assert status[k] == STATUS_ERODE


def test_no_failure_without_criteria():
    assert failure_of(_jc(d1=0.0, d2=0.0, d3=0.0)) is None
    assert failure_of(PlasticKinematic(RHO0, e=210e9, pr=0.3, sigy=250e6)) is None


def test_erod_keeps_failed_points():
    m = _jc(erode=False)
    eps, status, _ = _drive(m, failure_of(m), lambda e: 0.0)
    _first_failure(eps, status)
    assert status[-1] == STATUS_FAILED


def test_bad_fields():
    with pytest.raises(ValueError, match="SPALL 3 needs a finite PC"):
        Failure(spall=3)
    with pytest.raises(ValueError, match="MXEPS must be > 0"):
        Failure(mxeps=-0.1)
    with pytest.raises(ValueError, match="MNEPS must be < 0"):
        Failure(mneps=0.1)
    with pytest.raises(ValueError, match="NUMFIP"):
        Failure(numfip=0)
    with pytest.raises(ValueError, match="EFMIN"):
        JohnsonCook(RHO0, g=G, a=A, efmin=-1.0)


@pytest.mark.parametrize(("sigma_1", "expect_steps"), [(5.0e8, 100), (3.0e8, 900), (1.9e8, None)])
def test_tuler_butcher_fails_at_its_stress_impulse(sigma_1, expect_steps):
    """*MAT_ADD_EROSION SIGTH 2e8, IMPULSE 9e10 (Pa^2 s) under a constant uniaxial stress
    sigma_1: int max(0, sigma_1 - SIGTH)^2 dt reaches IMPULSE at t_f = IMPULSE / (sigma_1 -
    SIGTH)^2 (1e-6 s, 100 steps of 1e-8 s, at 5e8; 9e-6 s at 3e8), never below the threshold;
    the impulse column holds the integral."""
    fail = Failure(sigth=2.0e8, impulse=9.0e10)
    dt = 1.0e-8
    # uniaxial tension sigma_1: deviator (2/3, -1/3, -1/3) sigma_1, pressure -sigma_1 / 3
    s = np.zeros((1, 3, 3))
    s[0] = np.diag([2.0, -1.0, -1.0]) * sigma_1 / 3.0
    p = np.array([-sigma_1 / 3.0])
    assert principal_stress_max(s[0], p[0]) == pytest.approx(sigma_1, rel=1e-12)
    hist = np.zeros((1, 1 + fail.n_columns()))
    st = np.zeros(1)
    steps = None
    for k in range(1, 1001):
        failure_all(fail.props(), s, p, hist, 1, k * dt, dt, np.ones(1, bool), st)
        if st[0] == STATUS_ERODE:
            steps = k
            break
    excess = max(sigma_1 - 2.0e8, 0.0)
    assert hist[0, 1 + IMPULSE_COLUMN] == pytest.approx(excess**2 * dt * (steps or 1000), rel=1e-12)
    if expect_steps is None:
        assert steps is None
    else:
        t_f = fail.impulse / excess**2
        assert t_f == pytest.approx(expect_steps * dt, rel=1e-9)
        assert steps in (expect_steps, expect_steps + 1)  # the step that reaches t_f
