"""Strength models at a single point against analytic uniaxial-strain and rotation solutions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fenics_sph.materials import (
    Elastic,
    ElasticPlasticHydro,
    JohnsonCook,
    LinearPolynomial,
    Material,
    Null,
    PlasticKinematic,
    StrengthModel,
    Tait,
    default_eos,
    pressure_all,
    update_stress_all,
    update_stress_all_work,
)

#: no communicator, part or mesh here: under mpiexec one rank runs each test (conftest)
pytestmark = pytest.mark.comm_free

RHO0 = 7850.0
E, PR, SIGY, ETAN = 210.0e9, 0.3, 250.0e6, 2.0e9
G = E / (2.0 * (1.0 + PR))
EP = E * ETAN / (E - ETAN)
# radial return is exact for proportional loading with linear hardening: only round-off is left
RTOL = 1.0e-9


def _drive(model, strains, *, rho=RHO0, dt=1.0e-6, d_dir=(1.0, 0.0, 0.0)):
    """Follow a piecewise-linear uniaxial strain history eps(t) given at the step ends.

    Returns s_xx, hist and cumulative plastic work after every step, (n,), (n, m), (n,).
    """
    f, props = model.update, model.props()
    hist = model.init_hist(1)[0]
    s = np.zeros((3, 3))
    w = np.zeros((3, 3))
    out_s, out_h, out_w = [], [], []
    work = 0.0
    prev = 0.0
    for eps in strains:
        d = np.diag(d_dir) * (eps - prev) / dt
        work += f(s, d, w, dt, rho, 0.0, props, hist)
        out_s.append(s[0, 0])
        out_h.append(hist.copy())
        out_w.append(work)
        prev = eps
    return np.array(out_s), np.array(out_h), np.array(out_w)


def _path(eps_max, eps_min, n):
    """Load 0 -> eps_max, then unload to eps_min, n steps each."""
    load = np.linspace(0, eps_max, n + 1)[1:]
    return np.concatenate([load, np.linspace(eps_max, eps_min, n + 1)[1:]])


def test_protocol():
    for m in (Elastic(RHO0, e=E, pr=PR), Null(1000.0), JohnsonCook(RHO0, g=G, a=SIGY)):
        assert isinstance(m, StrengthModel)
        assert m.init_hist(3).shape == (3, m.n_hist)


def test_elastic_uniaxial_strain_load_unload():
    m = Elastic(RHO0, e=E, pr=PR)
    eps = _path(2.0e-3, -1.0e-3, 20)
    sxx, hist, work = _drive(m, eps)
    np.testing.assert_allclose(sxx, 4.0 / 3.0 * G * eps, rtol=RTOL, atol=RTOL * G * 1e-3)
    assert np.all(work == 0.0)
    assert np.all(hist[:, 0] == 0.0)


def _pk_isotropic_reference(eps):
    """Analytic s_xx' and eps_p of MAT 3, BETA = 1, under uniaxial strain (monotone segments)."""
    h = 3.0 * G + EP
    s_out, ep_out = [], []
    ep = 0.0
    eps_p_signed = 0.0  # eps^p_xx: s' = 2G (eps' - eps^p), eps'_xx = 2/3 eps, eps^p = ep N
    prev = 0.0
    for x in eps:
        a = 2.0 * G * (x - 1.5 * eps_p_signed)  # trial sigma_eq, signed along diag(2/3,-1/3,-1/3)
        sy = SIGY + EP * ep
        if abs(a) > sy:
            dep = (abs(a) - sy) / h
            ep += dep
            eps_p_signed += math.copysign(dep, a)
            a = math.copysign(SIGY + EP * ep, a)
        s_out.append(2.0 / 3.0 * a)
        ep_out.append(ep)
        prev = x
    del prev
    return np.array(s_out), np.array(ep_out)


def test_plastic_kinematic_isotropic_uniaxial_strain():
    m = PlasticKinematic(RHO0, e=E, pr=PR, sigy=SIGY, etan=ETAN, beta=1.0)
    eps_y = SIGY / (2.0 * G)  # uniaxial-strain yield: s_xx' = 4/3 G eps = 2/3 SIGY
    eps_max = 10.0 * eps_y
    eps = _path(eps_max, -eps_max, 40)
    sxx, hist, work = _drive(m, eps)
    ref_s, ref_ep = _pk_isotropic_reference(eps)
    np.testing.assert_allclose(sxx, ref_s, rtol=RTOL, atol=RTOL * SIGY)
    np.testing.assert_allclose(hist[:, 0], ref_ep, rtol=RTOL, atol=1e-15)
    # closed forms: the yield point, the hardening slope, elastic unloading, reverse yield
    load = eps <= eps_max
    assert np.max(sxx[load & (eps <= eps_y)]) <= 2.0 / 3.0 * SIGY * (1 + RTOL)
    slope = 4.0 / 3.0 * G * EP / (3.0 * G + EP)
    i = 39  # last two loading steps are plastic
    assert (sxx[i] - sxx[i - 1]) / (eps[i] - eps[i - 1]) == pytest.approx(slope, rel=1e-7)
    ep1 = (2.0 * G * eps_max - SIGY) / (3.0 * G + EP)
    assert hist[39, 0] == pytest.approx(ep1, rel=RTOL)
    assert sxx[40] - sxx[39] == pytest.approx(4.0 / 3.0 * G * (eps[40] - eps[39]), rel=1e-7)
    sy1 = SIGY + EP * ep1
    unload = sxx[40:]
    assert unload.min() == pytest.approx(-2.0 / 3.0 * (SIGY + EP * hist[-1, 0]), rel=RTOL)
    first_reverse = np.argmax(hist[40:, 0] > ep1 * (1 + 1e-12))
    assert unload[first_reverse - 1] >= -2.0 / 3.0 * sy1 * (1 + RTOL)
    # plastic work = integral of sigma_y d eps_p = SIGY ep + EP ep^2 / 2
    ep = hist[:, 0]
    np.testing.assert_allclose(work, SIGY * ep + 0.5 * EP * ep**2, rtol=RTOL, atol=1e-6)
    assert work[-1] > 0.0


def test_plastic_kinematic_kinematic_reverse_yield_and_work():
    """BETA = 0: the elastic range 2 SIGY travels with the back stress (Bauschinger)."""
    m = PlasticKinematic(RHO0, e=E, pr=PR, sigy=SIGY, etan=ETAN, beta=0.0)
    h = 3.0 * G + EP
    eps_max = 10.0 * SIGY / (2.0 * G)
    eps = _path(eps_max, -eps_max, 200)
    sxx, hist, work = _drive(m, eps)
    # signed plastic strain on the two plastic branches: a - alpha = +-SIGY, alpha = EP eps_p
    ep1 = (2.0 * G * eps_max - SIGY) / h
    x = eps[200:]
    epr = (2.0 * G * x + SIGY) / h  # reverse branch
    s_rev = 2.0 / 3.0 * (2.0 * G * (x - 1.5 * epr))
    on_rev = epr < ep1
    np.testing.assert_allclose(sxx[200:][on_rev], s_rev[on_rev], rtol=RTOL, atol=RTOL * SIGY)
    # reverse yield at s_xx' = 2/3 (EP ep1 - SIGY), not at -2/3 sigma_y as in isotropic hardening
    s_start = 2.0 / 3.0 * (EP * ep1 - SIGY)
    elastic = hist[200:, 0] <= ep1 * (1.0 + 1e-12)
    assert np.all(sxx[200:][elastic] >= s_start - RTOL * SIGY)
    assert np.all(sxx[200:][~elastic] < s_start)
    assert elastic.sum() > 1 and (~elastic).sum() > 1
    ep2 = (2.0 * G * (-eps_max) + SIGY) / h
    assert hist[-1, 0] == pytest.approx(ep1 + (ep1 - ep2), rel=RTOL)
    w_load = SIGY * ep1 + 0.5 * EP * ep1**2
    w_rev = -SIGY * (ep2 - ep1) + 0.5 * EP * (ep2**2 - ep1**2)
    assert work[-1] == pytest.approx(w_load + w_rev, rel=RTOL)
    # back stress alpha_xx = 2/3 EP eps_p_xx
    assert hist[-1, 2] == pytest.approx(2.0 / 3.0 * EP * ep2, rel=RTOL)


def test_plastic_kinematic_cowper_symonds_plateau():
    src, srp = 40.4, 5.0
    m = PlasticKinematic(RHO0, e=E, pr=PR, sigy=SIGY, src=src, srp=srp, beta=1.0)
    eps_dot = 500.0
    dt = 2.0e-7
    eps = eps_dot * dt * np.arange(1, 201)
    sxx, _, _ = _drive(m, eps, dt=dt)
    rate = 2.0 / 3.0 * eps_dot  # sqrt(2/3 d':d')
    plateau = 2.0 / 3.0 * SIGY * (1.0 + (rate / src) ** (1.0 / srp))
    assert sxx[-1] == pytest.approx(plateau, rel=RTOL)


def test_plastic_kinematic_failure_strain():
    fs = 0.01
    m = PlasticKinematic(RHO0, e=E, pr=PR, sigy=SIGY, beta=1.0, fs=fs)
    eps = np.linspace(0, 0.03, 301)[1:]
    sxx, hist, _ = _drive(m, eps)
    failed = hist[:, 1] == 1.0
    assert failed.any()
    first = np.argmax(failed)
    assert hist[first, 0] >= fs > hist[first - 1, 0]
    assert np.all(sxx[failed] == 0.0)
    assert sxx[first - 1] == pytest.approx(2.0 / 3.0 * SIGY, rel=RTOL)


def test_elastic_plastic_hydro_linear_equals_isotropic_plastic_kinematic():
    hydro = ElasticPlasticHydro(RHO0, g=G, sigy=SIGY, eh=EP)
    pk = PlasticKinematic(RHO0, e=E, pr=PR, sigy=SIGY, etan=ETAN, beta=1.0)
    eps = _path(5.0e-3, -5.0e-3, 30)
    s_h, h_h, w_h = _drive(hydro, eps)
    s_p, h_p, w_p = _drive(pk, eps)
    np.testing.assert_allclose(s_h, s_p, rtol=RTOL, atol=RTOL * SIGY)
    np.testing.assert_allclose(h_h[:, 0], h_p[:, 0], rtol=RTOL, atol=1e-15)
    np.testing.assert_allclose(w_h, w_p, rtol=RTOL, atol=1e-6)


def test_elastic_plastic_hydro_curve():
    eps_c = (0.0, 0.01, 0.05, 0.2)
    es = (200.0e6, 260.0e6, 300.0e6, 330.0e6)
    m = ElasticPlasticHydro(RHO0, g=G, eps=eps_c, es=es)
    eps = np.linspace(0.0, 0.2, 401)[1:]
    sxx, hist, work = _drive(m, eps)
    ep = hist[:, 0]
    sy = np.interp(ep, eps_c, es)
    plastic = ep > 0
    np.testing.assert_allclose(1.5 * sxx[plastic], sy[plastic], rtol=RTOL)
    # work = area under the piecewise-linear curve (trapezoid exact within each segment)
    grid = np.union1d(np.linspace(0, ep[-1], 2001), [x for x in eps_c if x < ep[-1]])
    area = np.trapezoid(np.interp(grid, eps_c, es), grid)
    # the trapezoid errs only in the steps that straddle a kink: <= dep^2 |jump of slope| / 4
    slopes = np.diff(es) / np.diff(eps_c)
    dep = np.diff(ep).max()
    bound = dep**2 * np.abs(np.diff(slopes)).sum() / 4.0
    assert abs(work[-1] - area) <= bound
    assert abs(work[-1] - area) > 0.0


def test_johnson_cook_constant_rate_flow_stress():
    a, b, n, c = 350.0e6, 275.0e6, 0.36, 0.022
    m = JohnsonCook(RHO0, g=G, a=a, b=b, n=n, c=c, epso=1.0, tr=293.0, cp=452.0)
    eps_dot = 3000.0
    dt = 5.0e-8
    eps = eps_dot * dt * np.arange(1, 1001)
    sxx, hist, work = _drive(m, eps, dt=dt)
    ep = hist[:, 0]
    rate = 2.0 / 3.0 * eps_dot
    flow = (a + b * ep**n) * (1.0 + c * math.log(rate))
    plastic = ep > 0
    assert plastic.sum() > 900
    np.testing.assert_allclose(1.5 * sxx[plastic], flow[plastic], rtol=1e-11)
    # adiabatic heating: T - TR = 0.9 W_p / (rho CP)
    np.testing.assert_allclose(hist[:, 1], 293.0 + 0.9 * work / (RHO0 * 452.0), rtol=1e-14)
    # W_p = (1 + C ln rate*) (A ep + B ep^(N+1)/(N+1)); the trapezoid errs where ep^N curves
    w_exact = (1.0 + c * math.log(rate)) * (a * ep + b * ep ** (n + 1) / (n + 1))
    assert work[-1] == pytest.approx(w_exact[-1], rel=1e-4)


def test_johnson_cook_rate_cutoff_and_linear_work():
    a, b = 300.0e6, 400.0e6
    m = JohnsonCook(RHO0, g=G, a=a, b=b, n=1.0, c=0.05, epso=1.0e4, cp=500.0)
    dt = 1.0e-6
    eps = 1.0e-3 * np.arange(1, 51)  # rate* = (2/3 1000) / 1e4 < 1: no rate term
    sxx, hist, work = _drive(m, eps, dt=dt)
    ep = hist[:, 0]
    np.testing.assert_allclose(1.5 * sxx[ep > 0], a + b * ep[ep > 0], rtol=1e-11)
    np.testing.assert_allclose(work, a * ep + 0.5 * b * ep**2, rtol=1e-11, atol=1e-6)
    np.testing.assert_allclose(hist[:, 1], 0.9 * work / (RHO0 * 500.0), rtol=1e-12)


def test_johnson_cook_thermal_softening_lagged():
    a, tr, tm = 300.0e6, 300.0, 1000.0
    m = JohnsonCook(RHO0, g=G, a=a, m=1.0, tr=tr, tm=tm, cp=1.0)  # tiny CP: strong heating
    eps = 2.0e-3 * np.arange(1, 41)
    sxx, hist, _ = _drive(m, eps)
    t_prev = np.concatenate([[tr], hist[:-1, 1]])
    plastic = hist[:, 0] > 0
    expected = a * (1.0 - np.clip((t_prev - tr) / (tm - tr), 0.0, 1.0))
    np.testing.assert_allclose(1.5 * sxx[plastic], expected[plastic], rtol=1e-11, atol=1e-3)
    assert tr < hist[-1, 1] < tm  # heating slows as the yield stress vanishes near TM
    # a melted point carries no deviatoric stress and dissipates nothing
    hist = np.array([0.0, tm + 1.0])
    s = np.diag([2.0, -1.0, -1.0]) * 1.0e8
    d = np.diag([1.0, 0.0, 0.0])
    dwp = m.update(s, d, np.zeros((3, 3)), 1.0e-6, RHO0, 0.0, m.props(), hist)
    assert dwp == 0.0
    assert np.abs(s).max() < 1e-12 * a


def test_null_viscous_stress():
    mu = 1.0e-3
    m = Null(1000.0, mu=mu)
    rng = np.random.default_rng(1)
    d = rng.standard_normal((3, 3))
    d = 0.5 * (d + d.T)
    dev = d - np.trace(d) / 3.0 * np.eye(3)
    s = rng.standard_normal((3, 3))  # old stress is irrelevant for a fluid
    hist = m.init_hist(1)[0]
    dt = 1.0e-4
    dwp = m.update(s, d, np.zeros((3, 3)), dt, 1000.0, 0.0, m.props(), hist)
    np.testing.assert_allclose(s, 2.0 * mu * dev, rtol=1e-14, atol=1e-18)
    assert dwp == pytest.approx(2.0 * mu * np.sum(dev * dev) * dt, rel=1e-14)


def _rotation_error(nsteps, axis):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    omega = 2.0e3
    wv = omega * axis
    w = np.array([[0.0, -wv[2], wv[1]], [wv[2], 0.0, -wv[0]], [-wv[1], wv[0], 0.0]])
    t_end = 0.5 * math.pi / omega
    dt = t_end / nsteps
    s0 = np.array([[100.0, 30.0, -20.0], [30.0, -40.0, 10.0], [-20.0, 10.0, -60.0]])
    m = Elastic(RHO0, e=E, pr=PR)
    s = s0.copy()
    hist = m.init_hist(1)[0]
    for _ in range(nsteps):
        m.update(s, np.zeros((3, 3)), w, dt, RHO0, 0.0, m.props(), hist)
    # Rodrigues: R = exp(t W) for a rotation of 90 degrees about the axis
    k = w / omega
    r = np.eye(3) + k + k @ k  # sin(pi/2) = 1, 1 - cos(pi/2) = 1
    exact = r @ s0 @ r.T
    return np.linalg.norm(s - exact) / np.linalg.norm(s0), np.linalg.norm(s), np.linalg.norm(s0)


@pytest.mark.parametrize("axis", [(0.0, 0.0, 1.0), (1.0, 2.0, -0.5)])
def test_jaumann_rotation_objective_second_order(axis):
    ns = np.array([8, 16, 32, 64])
    errs = []
    for n in ns:
        err, norm_s, norm0 = _rotation_error(int(n), axis)
        errs.append(err)
        assert norm_s == pytest.approx(norm0, rel=1e-13)  # the rotation is exactly orthogonal
    order = -np.polyfit(np.log(ns), np.log(errs), 1)[0]
    assert order == pytest.approx(2.0, abs=0.1)
    assert errs[-1] < 1e-3


def test_update_stress_all_matches_pointwise():
    m = PlasticKinematic(RHO0, e=E, pr=PR, sigy=SIGY, etan=ETAN, beta=0.5)
    n = 6
    rng = np.random.default_rng(7)
    d = rng.standard_normal((n, 3, 3)) * 50.0
    d = 0.5 * (d + d.transpose(0, 2, 1))
    w = rng.standard_normal((n, 3, 3)) * 50.0
    w = 0.5 * (w - w.transpose(0, 2, 1))
    active = np.array([True, True, False, True, True, True])
    rho = np.full(n, RHO0)
    e = np.zeros(n)
    s = np.zeros((n, 3, 3))
    hist = m.init_hist(n)
    s_ref, hist_ref = s.copy(), hist.copy()
    dt = 2.0e-6
    dwp = np.empty(n)
    tot = 0.0
    for _ in range(20):
        tot += update_stress_all_work(m.update, s, d, w, dt, rho, e, m.props(), hist, active, dwp)
    ref = 0.0
    for _ in range(20):
        for i in np.flatnonzero(active):
            ref += m.update(s_ref[i], d[i], w[i], dt, RHO0, 0.0, m.props(), hist_ref[i])
    np.testing.assert_allclose(s, s_ref, rtol=1e-12, atol=1e-6)
    np.testing.assert_allclose(hist, hist_ref, rtol=1e-12, atol=1e-18)
    assert tot == pytest.approx(ref, rel=1e-12)
    assert ref > 0.0
    assert np.all(s[2] == 0.0)
    tot2 = update_stress_all(m.update, s, d, w, dt, rho, e, m.props(), hist, active)
    assert tot2 > 0.0


def test_material_defaults_and_sound_speed():
    el = Elastic(RHO0, e=E, pr=PR)
    mat = Material(el, mid=1)
    assert isinstance(mat.eos, LinearPolynomial)
    assert mat.eos.c1 == pytest.approx(E / (3.0 * (1.0 - 2.0 * PR)), rel=1e-15)
    assert default_eos(el) == mat.eos
    c_p = math.sqrt(E * (1.0 - PR) / ((1.0 + PR) * (1.0 - 2.0 * PR) * RHO0))  # P-wave speed
    assert mat.sound_speed() == pytest.approx(c_p, rel=1e-14)
    assert (mat.mat_type, mat.eos_type, mat.pressure_cutoff) == (1, 1, -math.inf)
    water = Material(eos=Tait(1000.0, c0=20.0))
    assert isinstance(water.strength, Null)
    assert water.sound_speed() == pytest.approx(20.0, rel=1e-14)
    with pytest.raises(ValueError, match="Material: EOS rho0"):
        Material(el, Tait(1000.0, c0=20.0))
    with pytest.raises(ValueError, match=r"ElasticPlasticHydro: .* no bulk modulus"):
        Material(ElasticPlasticHydro(RHO0, g=G, sigy=SIGY))


def test_material_pressure_cutoff():
    mat = Material(Null(1000.0, pc=-500.0), Tait(1000.0, c0=20.0))
    rho = np.array([990.0, 1000.0, 1010.0])
    p = np.empty(3)
    c = np.empty(3)
    pressure_all(mat.eos.pressure, rho, np.zeros(3), mat.eos.props(), p, c, mat.pressure_cutoff)
    b = 1000.0 * 400.0 / 7.0
    assert p[0] == -500.0 > b * (0.99**7 - 1.0)
    assert p[2] == pytest.approx(b * (1.01**7 - 1.0), rel=1e-14)


_EL = {"e": E, "pr": PR}
_PK = {"e": E, "pr": PR, "sigy": SIGY}
_JC = {"g": G, "a": SIGY}


@pytest.mark.parametrize(
    ("cls", "kwargs", "match"),
    [
        (Elastic, {"e": -1.0, "pr": PR}, "Elastic: E must be > 0"),
        (Elastic, {"e": E, "pr": 0.5}, r"Elastic: PR must be in \(-1, 0.5\)"),
        (PlasticKinematic, {**_PK, "etan": E}, "PlasticKinematic: ETAN must be < E"),
        (PlasticKinematic, {**_PK, "sigy": 0.0}, "PlasticKinematic: SIGY"),
        (PlasticKinematic, {**_PK, "beta": 1.5}, "PlasticKinematic: BETA"),
        (PlasticKinematic, {**_PK, "src": 40.0}, "PlasticKinematic: SRP"),
        (PlasticKinematic, {**_PK, "fs": 0.0}, "PlasticKinematic: FS"),
        (JohnsonCook, {**_JC, "tm": 200.0, "tr": 300.0}, "JohnsonCook: TM must be > TR"),
        (JohnsonCook, {**_JC, "epso": 0.0}, "JohnsonCook: EPSO"),
        (JohnsonCook, {**_JC, "b": -1.0}, "JohnsonCook: B"),
        (JohnsonCook, {**_JC, "cp": 0.0}, "JohnsonCook: CP"),
        (ElasticPlasticHydro, {"g": G, "sigy": SIGY, "pc": 10.0}, "ElasticPlasticHydro: PC"),
        (ElasticPlasticHydro, {"g": G}, "ElasticPlasticHydro: SIGY"),
        (ElasticPlasticHydro, {"g": G, "eps": (0.0, 0.1), "es": (1.0,)}, "EPS and ES"),
        (ElasticPlasticHydro, {"g": G, "eps": (0.0, 0.0), "es": (1.0, 2.0)}, "EPS must increase"),
        (Null, {"mu": -1.0}, "Null: MU"),
        (Null, {"pc": 1.0}, "Null: PC"),
    ],
)
def test_bad_parameters_name_the_field(cls, kwargs, match):
    with pytest.raises(ValueError, match=match):
        cls(RHO0, **kwargs)


@pytest.mark.parametrize(
    ("cls", "kwargs"),
    [(Elastic, _EL), (PlasticKinematic, _PK), (JohnsonCook, _JC),
     (ElasticPlasticHydro, {"g": G, "sigy": SIGY}), (Null, {})],
)  # fmt: skip
def test_bad_density_names_ro(cls, kwargs):
    cls(RHO0, **kwargs)  # valid
    with pytest.raises(ValueError, match=f"{cls.__name__}: RO must be > 0, got -1.0"):
        cls(-1.0, **kwargs)
    with pytest.raises(ValueError, match="Material: give"):
        Material()


def test_johnson_cook_bulk_modulus_needs_pr_or_e():
    with pytest.raises(ValueError, match="JohnsonCook: no bulk modulus"):
        JohnsonCook(RHO0, g=G, a=SIGY).bulk_modulus()
    k = JohnsonCook(RHO0, g=G, a=SIGY, pr=PR).bulk_modulus()
    assert k == pytest.approx(E / (3.0 * (1.0 - 2.0 * PR)), rel=1e-14)


def test_plastic_kinematic_mixed_hardening_reverse_yield():
    """BETA = 1/2: radius SIGY + EP ep / 2 and back stress EP ep / 2 give reverse yield at -SIGY."""
    m = PlasticKinematic(RHO0, e=E, pr=PR, sigy=SIGY, etan=ETAN, beta=0.5)
    eps_max = 10.0 * SIGY / (2.0 * G)
    eps = _path(eps_max, -eps_max, 200)
    sxx, hist, _ = _drive(m, eps)
    ep1 = (2.0 * G * eps_max - SIGY) / (3.0 * G + EP)  # the total hardening slope is still EP
    assert hist[199, 0] == pytest.approx(ep1, rel=RTOL)
    assert sxx[199] == pytest.approx(2.0 / 3.0 * (SIGY + EP * ep1), rel=RTOL)
    s_start = -2.0 / 3.0 * SIGY
    elastic = hist[200:, 0] <= ep1 * (1.0 + 1e-12)
    assert np.all(sxx[200:][elastic] >= s_start - RTOL * SIGY)
    assert np.all(sxx[200:][~elastic] < s_start)
    assert elastic.sum() > 1 and (~elastic).sum() > 1
