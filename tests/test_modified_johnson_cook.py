"""*MAT_MODIFIED_JOHNSON_COOK (MAT 107, Borvik et al. 2001) at the material point.

On isochoric paths of constant triaxiality the coupled damage integrates in closed form:
``D = DC (eps_p - PD) / (eps_f - PD)`` above the threshold PD, the element erodes at D = DC
(``eps_p = eps_f``), and the von Mises stress is ``(1 - beta D)`` times the Johnson-Cook flow
stress ``(A + B eps_p^N)(1 + eps_dot*)^C``. With the Weldox 460 E constants of Borvik et al.
(D_C = 0.3) the stress before fracture is 70 % of the undamaged one.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fenics_sph.materials import ModifiedJohnsonCook
from fenics_sph.materials.failure import (
    STATUS_ERODE,
    failure_all,
    failure_of,
    principal_stress_range,
)

RHO0 = 7.85e-3  # g/mm^3 (mm, ms, g: MPa)
WELDOX = dict(e=200.0e3, pr=0.33, a=490.0, b=807.0, n=0.73, c=0.0114, e0dot=5.0e-7,
              d1=0.0705, d2=1.732, d3=-0.54, d4=-0.015, d5=0.0)  # fmt: skip
RATE = 0.1  # 1/ms = 100 /s


def _mjc(**kw):
    base = dict(WELDOX, beta=1.0, dc=0.3, pd=0.05)
    base.update(kw)
    return ModifiedJohnsonCook(RHO0, **base)


def _drive(mat, triax, *, dt=5.0e-3, steps=40000):
    """Isochoric stretching at RATE with p = -triax q~ (q~ = q / (1 - beta D)) each step.

    Returns (eps_p, damage, q, status) after every step, stopping at failure.
    """
    fail = failure_of(mat)
    f, props = mat.update, mat.props()
    nh = mat.n_hist
    hist = np.zeros((1, nh + 3))
    hist[:, :nh] = mat.init_hist(1)
    s = np.zeros((1, 3, 3))
    p = np.zeros(1)
    d = np.diag([RATE, -0.5 * RATE, -0.5 * RATE])
    w = np.zeros((3, 3))
    fp = fail.props()
    act = np.ones(1, dtype=bool)
    status = np.zeros(1)
    out = []
    for k in range(steps):
        dmg = hist[0, nh]
        f(s[0], d, w, dt, RHO0, 0.0, props, hist[0])
        q = math.sqrt(1.5 * float(np.sum(s[0] * s[0])))
        p[0] = -triax * q / (1.0 - mat.beta * dmg)
        failure_all(fp, s, p, hist, nh, (k + 1) * dt, dt, act, status)
        out.append((hist[0, 0], hist[0, nh], q, status[0]))
        if status[0] != 0.0:
            break
    return tuple(np.array(c) for c in zip(*out, strict=True))


@pytest.mark.parametrize("triax", [-1.0 / 3.0, 0.0, 1.0 / 3.0])
def test_coupled_damage_on_constant_triaxiality(triax):
    """Compression (-1/3, the shear band under a blunt nose), shear and tension: with D3 < 0
    and sigma* = -p / q~ the fracture strain grows with the pressure; a flipped sign swaps the
    -1/3 and 1/3 cases (eps_f 1.79 against 1.26 at this rate) and fails both."""
    mat = _mjc()
    eps, dmg, q, st = _drive(mat, triax)
    rate_star = RATE / mat.e0dot
    ef = (mat.d1 + mat.d2 * math.exp(mat.d3 * triax)) * (1.0 + rate_star) ** mat.d4
    # fracture (erosion) where D reaches DC, at eps_p = eps_f, within one strain increment
    assert st[-1] == STATUS_ERODE and np.all(st[:-1] == 0.0)
    assert abs(eps[-1] - ef) <= 1.5 * RATE * 5.0e-3
    assert dmg[-1] == mat.dc
    # D linear in eps_p above the threshold, 0 below
    below = eps < mat.pd
    assert np.all(dmg[below] == 0.0)
    sel = ~below & (st == 0.0)
    np.testing.assert_allclose(dmg[sel], mat.dc * (eps[sel] - mat.pd) / (ef - mat.pd),
                               rtol=2e-3, atol=1e-6)  # fmt: skip
    # the stress: (1 - D) sigma_y, D lagged by one step; 70 % of the flow stress at the end
    plastic = (eps > 0.01) & (st == 0.0)
    d_prev = np.concatenate([[0.0], dmg[:-1]])[plastic]
    sy = (mat.a + mat.b * eps[plastic] ** mat.n) * (1.0 + rate_star) ** mat.c
    np.testing.assert_allclose(q[plastic], (1.0 - d_prev) * sy, rtol=2e-3)
    assert q[plastic][-1] < 0.71 * sy[-1]


def test_uncoupled_and_mat15_limit():
    """BETA 0 keeps the Johnson-Cook stress; DC 1, PD 0 is MAT 15's D = int d eps_p / eps_f."""
    eps0, _, q0, _ = _drive(_mjc(beta=0.0), 0.0)
    rate_star = RATE / WELDOX["e0dot"]
    sel = eps0 > 0.01
    sy = (490.0 + 807.0 * eps0[sel] ** 0.73) * (1.0 + rate_star) ** 0.0114
    np.testing.assert_allclose(q0[sel], sy, rtol=2e-3)
    eps1, dmg1, _, st1 = _drive(_mjc(beta=0.0, dc=1.0, pd=0.0), 0.0)
    ef = (0.0705 + 1.732) * (1.0 + rate_star) ** -0.015
    assert st1[-1] == STATUS_ERODE and abs(eps1[-1] - ef) <= 1.5 * RATE * 5.0e-3
    np.testing.assert_allclose(dmg1[:-1], eps1[:-1] / ef, rtol=2e-3, atol=1e-6)


def test_heating_and_critical_temperature():
    """Adiabatic heating XSI sigma_eq d eps_p / (rho CP) (thermal softening off: TM inf); TC
    erodes the point when T reaches it."""
    mat = _mjc(d1=0.0, d2=0.0, d3=0.0, d4=0.0, beta=0.0, cp=452.0, tr=293.0, tc=400.0)
    # CP 452 J/(kg K) = 452 mJ/(g K): T rises 0.13 K a step of 5e-4 plastic strain
    fail = failure_of(mat)
    assert fail is not None and fail.tc == 400.0
    f, props = mat.update, mat.props()
    hist = np.zeros((1, 6))
    hist[:, :3] = mat.init_hist(1)
    s = np.zeros((1, 3, 3))
    d = np.diag([RATE, -0.5 * RATE, -0.5 * RATE])
    st = np.zeros(1)
    work = 0.0
    for k in range(4000):
        work += f(s[0], d, np.zeros((3, 3)), 5.0e-3, RHO0, 0.0, props, hist[0])
        failure_all(fail.props(), s, np.zeros(1), hist, 3, k * 5e-3, 5e-3, np.ones(1, bool), st)
        if st[0] != 0.0:
            break
    assert st[0] == STATUS_ERODE
    assert hist[0, 1] >= 400.0 and hist[0, 1] - 400.0 < 0.2
    assert hist[0, 1] - 293.0 == pytest.approx(0.9 * work / (RHO0 * mat.cp), rel=1e-12)


def test_principal_stress_range_against_eigvalsh():
    rng = np.random.default_rng(3)
    for _ in range(50):
        a = rng.normal(size=(3, 3))
        a = 0.5 * (a + a.T)
        s = a - np.trace(a) / 3.0 * np.eye(3)
        ev = np.linalg.eigvalsh(s)
        assert principal_stress_range(s) == pytest.approx(ev[-1] - ev[0], rel=1e-10)


def test_bad_fields():
    with pytest.raises(ValueError, match="DC"):
        _mjc(dc=0.0)
    with pytest.raises(ValueError, match="BETA"):
        _mjc(beta=1.5)
    with pytest.raises(ValueError, match="PD"):
        _mjc(pd=-0.1)


def test_deck_card_fields(tmp_path):
    """The perforation deck's *MAT_MODIFIED_JOHNSON_COOK reads into the model field by field;
    FLAG2 = 1 (Cockcroft-Latham) is reported as not simulated, at its file and line."""
    import importlib.util
    import sys
    from pathlib import Path

    from fenics_sph.deck._common import _Log
    from fenics_sph.deck.materials import _modified_johnson_cook
    from fenics_sph.keyword import read_deck

    root = Path(__file__).resolve().parent.parent
    spec = importlib.util.spec_from_file_location(
        "make_perforation", root / "demos" / "decks" / "make_perforation.py"
    )
    mp = importlib.util.module_from_spec(spec)
    sys.modules["make_perforation"] = mp
    spec.loader.exec_module(mp)
    text = mp.deck_text(mp.PerforationSetup(h=3.0, dx_sph=5.0, r_out=24.0, growth=1.5))
    path = tmp_path / "p.k"
    path.write_text(text)
    deck = read_deck(path)
    log = _Log(deck, strict=False)
    mat = _modified_johnson_cook(deck.materials[2], log)
    assert isinstance(mat, ModifiedJohnsonCook)
    assert (mat.a, mat.b, mat.n, mat.c, mat.m) == (490.0, 807.0, 0.73, 0.0114, 0.94)
    assert (mat.dc, mat.pd, mat.beta, mat.xsi) == (0.3, 0.0, 1.0, 0.9)
    assert (mat.d1, mat.d2, mat.d3, mat.d4, mat.d5) == (0.0705, 1.732, -0.54, -0.015, 0.0)
    assert (mat.tm, mat.tr, mat.t0, mat.e0dot, mat.cp) == (1800.0, 293.0, 293.0, 5e-7, 452.0)
    assert math.isinf(mat.tc) and math.isinf(mat.tauc) and not log.issues
    fail = failure_of(mat)
    assert (fail.dc, fail.rate_form, fail.beta, fail.epso) == (0.3, 1, 1.0, 5e-7)
    flagged = text.replace(
        f"{5e-4 * 1e-3:10.4g}{293.0:10.4g}{1800.0:10.4g}{293.0:10.4g}{0:10d}{0:10d}",
        f"{5e-4 * 1e-3:10.4g}{293.0:10.4g}{1800.0:10.4g}{293.0:10.4g}{0:10d}{1:10d}",
    )
    assert flagged != text
    path.write_text(flagged)
    deck = read_deck(path)
    log = _Log(deck, strict=False)
    mat = _modified_johnson_cook(deck.materials[2], log)
    assert not mat.jc_damage and len(log.issues) == 1
    assert "FLAG2" in str(log.issues[0]) and "p.k:" in str(log.issues[0])


def _law_path(mat, triax, rate_star, p_end, n=20000):
    """RK4 in the plastic strain of Borvik's law at constant triaxiality and rate:

    ``q = (1 - beta D)(A + B p^N)(1 + eps_dot*)^C (1 - T*^M)``, ``dT/dp = XSI q / (rho CP)``,
    ``dD/dp = DC / (p_f(T) - PD)`` above PD, ``p_f = (D1 + D2 exp(D3 sigma*))(1 + eps_dot*)^D4
    (1 + D5 T*)``. Returns (p, T, D, q) at n + 1 points from p = 0.
    """

    def tstar(t):
        return min(max((t - mat.tr) / (mat.tm - mat.tr), 0.0), 1.0)

    def flow(p, t, dmg):
        sy = (mat.a + mat.b * p**mat.n) * (1.0 + rate_star) ** mat.c
        return (1.0 - mat.beta * dmg) * sy * (1.0 - tstar(t) ** mat.m)

    def rhs(p, y):
        t, dmg = y
        pf = (mat.d1 + mat.d2 * math.exp(mat.d3 * triax)) * (1.0 + rate_star) ** mat.d4
        pf *= 1.0 + mat.d5 * tstar(t)
        ddmg = mat.dc / (pf - mat.pd) if p > mat.pd else 0.0
        return np.array([mat.xsi * flow(p, t, dmg) / (RHO0 * mat.cp), ddmg])

    hp = p_end / n
    y = np.array([mat.tr, 0.0])
    out = [(0.0, y[0], y[1], flow(0.0, *y))]
    for k in range(n):
        p = k * hp
        k1 = rhs(p, y)
        k2 = rhs(p + 0.5 * hp, y + 0.5 * hp * k1)
        k3 = rhs(p + 0.5 * hp, y + 0.5 * hp * k2)
        k4 = rhs(p + hp, y + hp * k3)
        y = y + hp / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        out.append((p + hp, y[0], y[1], flow(p + hp, *y)))
    return tuple(np.array(c) for c in zip(*out, strict=True))


@pytest.mark.parametrize("triax", [0.0, 1.0 / 3.0])
def test_thermal_softening_heating_and_damage_against_the_law(triax):
    """The Weldox 460 E constants with heating on (TM 1800 K, CP 452, XSI 0.9) and a
    temperature term in the fracture strain (D5 = 0.5, Weldox's is 0): the material point's
    stress, temperature and damage follow the integrated law and it erodes where D reaches DC.
    A wrong heating (undamaged stress, missing XSI or rho) or a thermal term read at the wrong
    temperature fails this by far more than the tolerance (the end temperature is ~ 560 K)."""
    mat = _mjc(cp=452.0, tr=293.0, tm=1800.0, m=0.94, xsi=0.9, d5=0.5)
    nh = mat.n_hist
    fail = failure_of(mat)
    f, props, fp = mat.update, mat.props(), fail.props()
    hist = np.zeros((1, nh + 3))
    hist[:, :nh] = mat.init_hist(1)
    s = np.zeros((1, 3, 3))
    p = np.zeros(1)
    d = np.diag([RATE, -0.5 * RATE, -0.5 * RATE])
    act, st = np.ones(1, dtype=bool), np.zeros(1)
    dt = 5.0e-3
    rows = []
    for k in range(20000):
        dmg = hist[0, nh]
        f(s[0], d, np.zeros((3, 3)), dt, RHO0, 0.0, props, hist[0])
        q = math.sqrt(1.5 * float(np.sum(s[0] * s[0])))
        p[0] = -triax * q / (1.0 - mat.beta * dmg)
        failure_all(fp, s, p, hist, nh, (k + 1) * dt, dt, act, st)
        rows.append((hist[0, 0], hist[0, 1], hist[0, nh], q, st[0]))
        if st[0] != 0.0:
            break
    eps, temp, dmg, q, status = (np.array(c) for c in zip(*rows, strict=True))
    assert status[-1] == STATUS_ERODE and np.all(status[:-1] == 0.0)
    pe, te, de, qe = _law_path(mat, triax, RATE / mat.e0dot, 1.2 * eps[-1])
    # erosion where the law's D reaches DC
    p_fail = float(np.interp(mat.dc, de, pe))
    assert abs(eps[-1] - p_fail) <= 2.0 * RATE * dt
    plastic = (eps > 0.02) & (status == 0.0)
    assert temp[plastic][-1] - mat.tr > 200.0  # the heating is not negligible on this path
    np.testing.assert_allclose(temp[plastic], np.interp(eps[plastic], pe, te), rtol=2e-3)
    np.testing.assert_allclose(dmg[plastic], np.interp(eps[plastic], pe, de), rtol=3e-3,
                               atol=2e-4)  # fmt: skip
    np.testing.assert_allclose(q[plastic], np.interp(eps[plastic], pe, qe), rtol=3e-3)
    # the thermal softening is what the law says, not a few per cent: T* ~ 0.17 takes ~ 19 %
    q_cold = (
        (1.0 - dmg[plastic])
        * (mat.a + mat.b * eps[plastic] ** mat.n)
        * (1.0 + RATE / mat.e0dot) ** mat.c
    )
    assert q[plastic][-1] < 0.85 * q_cold[-1]
