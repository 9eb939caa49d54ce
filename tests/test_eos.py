"""Equations of state against their formulas, the Hugoniot and the isentropic sound speed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fenics_sph.materials import (
    SOUND_SPEED_FLOOR,
    Gruneisen,
    IdealGas,
    LinearPolynomial,
    Tait,
    pressure_all,
)

#: no communicator, part or mesh here: under mpiexec one rank runs each test (conftest)
pytestmark = pytest.mark.comm_free

RTOL = 1.0e3 * np.finfo(float).eps  # a few hundred round-offs through the polynomials

# copper (Steinberg): RO, C, S1, GAMMA0, A in SI units
COPPER = {"c": 3940.0, "s1": 1.489, "gamma0": 2.02, "a": 0.47}


def _isentropic_c2(eos, rho: float, e: float, rel: float = 1.0e-4) -> float:
    """Central difference of p along the isentrope de = p / rho^2 drho; error O(h^2)."""
    p, _ = eos.pressure(rho, e, eos.props())
    h = rel * rho
    de = p / rho**2 * h
    pp, _ = eos.pressure(rho + h, e + de, eos.props())
    pm, _ = eos.pressure(rho - h, e - de, eos.props())
    return (pp - pm) / (2.0 * h)


def test_linear_polynomial_formula_both_branches():
    c = dict(c0=1.0e5, c1=2.2e9, c2=9.5e9, c3=1.5e10, c4=0.28, c5=0.28, c6=0.1)
    eos = LinearPolynomial(1000.0, **c)
    for rho, e in [(1050.0, 3.0e5), (950.0, 3.0e5), (1000.0, 1.0e4)]:
        mu = rho / 1000.0 - 1.0
        energy = 1000.0 * e
        c2 = c["c2"] if mu > 0 else 0.0
        c6 = c["c6"] if mu > 0 else 0.0
        expected = (
            c["c0"] + c["c1"] * mu + c2 * mu**2 + c["c3"] * mu**3
            + (c["c4"] + c["c5"] * mu + c6 * mu**2) * energy
        )  # fmt: skip
        p, _ = eos.pressure(rho, e, eos.props())
        assert p == pytest.approx(expected, rel=RTOL)


def test_linear_polynomial_pure_bulk_modulus():
    k = 1.6e11
    eos = LinearPolynomial(7800.0, c1=k)
    p, c = eos.pressure(7800.0 * 1.001, 123.0, eos.props())
    assert p == pytest.approx(k * 1.0e-3, rel=RTOL)
    assert c == pytest.approx(math.sqrt(k / 7800.0), rel=RTOL)
    assert eos.bulk_modulus() == pytest.approx(k, rel=RTOL)


@pytest.mark.parametrize("gamma", [1.4, 5.0 / 3.0])
def test_ideal_gas_from_linear_polynomial(gamma):
    lp = LinearPolynomial(1.2, c4=gamma - 1.0, c5=gamma - 1.0)
    ig = IdealGas(1.2, gamma=gamma)
    for rho, e in [(1.2, 2.0e5), (0.3, 1.0e5), (5.0, 7.0e5)]:
        p_lp, c_lp = lp.pressure(rho, e, lp.props())
        p_ig, c_ig = ig.pressure(rho, e, ig.props())
        assert p_lp == pytest.approx((gamma - 1.0) * rho * e, rel=RTOL)
        assert p_lp == pytest.approx(p_ig, rel=RTOL)
        assert c_lp == pytest.approx(c_ig, rel=RTOL)
        assert c_ig == pytest.approx(math.sqrt(gamma * p_ig / rho), rel=RTOL)


def test_tait_reference_state_and_formula():
    eos = Tait(1000.0, c0=50.0)
    p, c = eos.pressure(1000.0, 0.0, eos.props())
    assert p == 0.0
    assert c == pytest.approx(50.0, rel=RTOL)
    b = 1000.0 * 50.0**2 / 7.0
    p, c = eos.pressure(1010.0, 0.0, eos.props())
    assert p == pytest.approx(b * (1.01**7 - 1.0), rel=RTOL)
    assert c == pytest.approx(50.0 * 1.01**3, rel=RTOL)
    shifted = Tait(1000.0, c0=50.0, background_pressure=1.0e3)
    assert shifted.pressure(1000.0, 0.0, shifted.props())[0] == pytest.approx(1.0e3, rel=RTOL)
    murn = Tait.from_murnaghan(1000.0, k0=b)
    assert murn.c0 == pytest.approx(50.0, rel=RTOL)


@pytest.mark.parametrize("gamma0", [0.0, 2.02])
def test_gruneisen_on_hugoniot(gamma0):
    """With A = 0, p(rho, e_H) equals p_H = rho0 C^2 mu (1 + mu) / (1 - (S1 - 1) mu)^2."""
    rho0, c, s1 = 8930.0, COPPER["c"], COPPER["s1"]
    eos = Gruneisen(rho0, c=c, s1=s1, gamma0=gamma0)
    for mu in [1.0e-3, 0.05, 0.2, 0.4]:
        rho = rho0 * (1.0 + mu)
        p_h = rho0 * c**2 * mu * (1.0 + mu) / (1.0 - (s1 - 1.0) * mu) ** 2
        e_h = 0.5 * p_h * (1.0 / rho0 - 1.0 / rho)
        p, _ = eos.pressure(rho, e_h if gamma0 else 0.0, eos.props())
        assert p == pytest.approx(p_h, rel=RTOL)


def test_gruneisen_acoustic_limit_second_order():
    """p = rho0 C^2 mu + O(mu^2) on compression and exactly linear in tension at e = 0."""
    rho0 = 8930.0
    eos = Gruneisen(rho0, **COPPER)
    mus = np.array([1.0e-2, 5.0e-3, 2.5e-3, 1.25e-3])
    err = [abs(eos.pressure(rho0 * (1 + m), 0.0, eos.props())[0] - rho0 * COPPER["c"] ** 2 * m)
           for m in mus]  # fmt: skip
    slope = np.polyfit(np.log(mus), np.log(err), 1)[0]
    assert slope == pytest.approx(2.0, abs=0.05)
    p = eos.pressure(rho0 * 0.99, 0.0, eos.props())[0]
    assert p == pytest.approx(-rho0 * COPPER["c"] ** 2 * 0.01, rel=RTOL)
    assert eos.pressure(rho0, 0.0, eos.props())[1] == pytest.approx(COPPER["c"], rel=RTOL)


@pytest.mark.parametrize(
    ("eos", "states"),
    [
        (Gruneisen(8930.0, s2=0.2, s3=0.1, **COPPER), [(9500.0, 1.0e5), (8000.0, 5.0e4)]),
        (LinearPolynomial(1000.0, c1=2.2e9, c2=9.5e9, c3=1.5e10, c4=0.3, c5=0.2, c6=0.1),
         [(1040.0, 2.0e5), (980.0, 2.0e5)]),
        (IdealGas(1.2, gamma=1.4), [(1.5, 2.5e5)]),
        (Tait(1000.0, c0=30.0), [(1020.0, 0.0), (990.0, 0.0)]),
    ],
)  # fmt: skip
def test_sound_speed_is_isentropic_derivative(eos, states):
    for rho, e in states:
        c = eos.pressure(rho, e, eos.props())[1]
        assert c**2 == pytest.approx(_isentropic_c2(eos, rho, e), rel=1.0e-6)


def test_sound_speed_floor():
    eos = IdealGas(1.2, gamma=1.4, e0=2.5e5)
    c_ref = math.sqrt(1.4 * 0.4 * 2.5e5)
    assert eos.reference_sound_speed() == pytest.approx(c_ref, rel=RTOL)
    p, c = eos.pressure(1.2, -10.0, eos.props())  # negative energy: c^2 < 0
    assert p == pytest.approx(0.4 * 1.2 * -10.0, rel=RTOL)
    assert c == pytest.approx(SOUND_SPEED_FLOOR * c_ref, rel=RTOL)


def test_pressure_all_matches_pointwise_and_cuts_off():
    eos = Tait(1000.0, c0=40.0)
    rho = np.linspace(950.0, 1050.0, 11)
    e = np.zeros_like(rho)
    p = np.empty_like(rho)
    c = np.empty_like(rho)
    pressure_all(eos.pressure, rho, e, eos.props(), p, c)
    ref = [eos.pressure(r, 0.0, eos.props()) for r in rho]
    np.testing.assert_allclose(p, [x[0] for x in ref], rtol=RTOL)
    np.testing.assert_allclose(c, [x[1] for x in ref], rtol=RTOL)
    pc = -2.0e4
    pressure_all(eos.pressure, rho, e, eos.props(), p, c, pc)
    np.testing.assert_allclose(p, np.maximum([x[0] for x in ref], pc), rtol=RTOL)
    assert p.min() == pc


@pytest.mark.parametrize(
    ("factory", "match"),
    [
        (lambda: LinearPolynomial(-1.0), "LinearPolynomial: RO"),
        (lambda: LinearPolynomial(1.0, c1=-5.0), "LinearPolynomial: C1"),
        (lambda: LinearPolynomial(1.0, v0=0.0), "LinearPolynomial: V0"),
        (lambda: Gruneisen(8930.0, c=0.0), "Gruneisen: C must be > 0"),
        (lambda: Gruneisen(8930.0, c=3940.0, s1=math.nan), "Gruneisen: S1 must be finite"),
        (lambda: Tait(1000.0, c0=-1.0), "Tait: C0"),
        (lambda: Tait(1000.0, c0=10.0, gamma=0.5), "Tait: GAMMA"),
        (lambda: IdealGas(1.0, gamma=1.0), "IdealGas: GAMMA must be > 1"),
    ],
)
def test_bad_parameters_name_the_field(factory, match):
    with pytest.raises(ValueError, match=match):
        factory()
