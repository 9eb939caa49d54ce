"""Reference solutions: the exact Riemann solver against Toro's tables and conservation laws."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fenics_sph.analytic import (
    MARTIN_MOYCE_1952,
    bar_wave_speed,
    dilatational_wave_speed,
    exact_riemann,
    hydrostatic_pressure,
    l1_error,
    martin_moyce_surge_front,
    riemann_star_state,
    riemann_wave_speeds,
    ritter_front_position,
    ritter_front_speed,
    shear_wave_speed,
    sod_shock_tube,
    taylor_bar_final_length,
    taylor_dynamic_yield_stress,
)

#: no communicator, part or mesh here: under mpiexec one rank runs each test (conftest)
pytestmark = pytest.mark.comm_free

GAMMA = 1.4

# Toro (2009) Table 4.1 (data) and Table 4.2 (exact p*, u*), quoted to the digits he prints.
TORO_TESTS = {
    1: ((1.0, 0.0, 1.0), (0.125, 0.0, 0.1), "0.30313", "0.92745"),
    2: ((1.0, -2.0, 0.4), (1.0, 2.0, 0.4), "0.00189", "0.00000"),
    3: ((1.0, 0.0, 1000.0), (1.0, 0.0, 0.01), "460.894", "19.5975"),
    4: ((1.0, 0.0, 0.01), (1.0, 0.0, 100.0), "46.0950", "-6.19633"),
    5: ((5.99924, 19.5975, 460.894), (5.99242, -6.19633, 46.0950), "1691.64", "8.68975"),
}
# Toro (2009) Table 4.3: star densities (rho*_L, rho*_R).
TORO_RHO_STAR = {
    1: ("0.42632", "0.26557"),
    2: ("0.02185", "0.02185"),
    3: ("0.57506", "5.99924"),
    4: ("5.99242", "0.57511"),
    5: ("14.2823", "31.0426"),
}


def half_ulp_of_printed(s: str) -> float:
    """Half a unit in the last printed digit: the rounding error of Toro's table entry."""
    decimals = len(s.split(".")[1]) if "." in s else 0
    return 0.5 * 10.0**-decimals


def input_rounding_bound(left, right, quantity, printed):
    """Bound on the change of ``quantity`` when Toro's printed inputs move by half a unit.

    Test 5's data are Test 3/4 star values rounded to 6 digits; linear sensitivity (central
    differences) times the rounding of each input bounds what that rounding can do.
    """
    states = [list(left), list(right)]
    bound = 0.0
    for k in range(2):
        for i in range(3):
            if printed[k][i] is None:
                continue
            d = half_ulp_of_printed(printed[k][i])
            plus = [list(s) for s in states]
            minus = [list(s) for s in states]
            plus[k][i] += 1e-3 * d
            minus[k][i] -= 1e-3 * d
            q_p = quantity(tuple(plus[0]), tuple(plus[1]))
            q_m = quantity(tuple(minus[0]), tuple(minus[1]))
            bound += abs(q_p - q_m) / 2e-3
    return bound


PRINTED_INPUTS = {
    5: (("5.99924", "19.5975", "460.894"), ("5.99242", "-6.19633", "46.0950")),
}


@pytest.mark.parametrize("test", sorted(TORO_TESTS))
def test_star_state_matches_toro_table(test):
    left, right, p_ref, u_ref = TORO_TESTS[test]
    printed = PRINTED_INPUTS.get(test, ((None,) * 3, (None,) * 3))
    w = riemann_wave_speeds(left=left, right=right, gamma=GAMMA)
    refs = {"p_star": p_ref, "u_star": u_ref}
    refs.update(zip(("rho_star_left", "rho_star_right"), TORO_RHO_STAR[test], strict=True))
    for key, ref in refs.items():

        def quantity(lft, rgt, key=key):
            return riemann_wave_speeds(left=lft, right=rgt, gamma=GAMMA)[key]

        tol = half_ulp_of_printed(ref) + input_rounding_bound(left, right, quantity, printed)
        assert abs(w[key] - float(ref)) <= tol, (key, w[key], ref, tol)


def test_star_state_is_a_root_of_the_pressure_function():
    """Independent check: both sides' velocities agree at p* (u*_L(p*) == u*_R(p*))."""
    left, right = TORO_TESTS[1][:2]
    p, u = riemann_star_state(left=left, right=right)
    g = GAMMA
    rho_l, u_l, p_l = left
    c_l = math.sqrt(g * p_l / rho_l)
    # left rarefaction: u*_L = u_L - 2 c_L / (g - 1) ((p*/p_L)^z - 1)
    u_left = u_l - 2.0 * c_l / (g - 1.0) * ((p / p_l) ** ((g - 1.0) / (2.0 * g)) - 1.0)
    rho_r, u_r, p_r = right
    a_r, b_r = 2.0 / ((g + 1.0) * rho_r), (g - 1.0) / (g + 1.0) * p_r
    u_right = u_r + (p - p_r) * math.sqrt(a_r / (p + b_r))  # right shock
    eps = np.finfo(float).eps
    assert abs(u_left - u) < 100 * eps
    assert abs(u_right - u) < 100 * eps


def conserved(sol):
    rho, u, p = sol["rho"], sol["u"], sol["p"]
    energy = rho * (sol["e"] + 0.5 * u * u)
    return np.stack([rho, rho * u, energy]), np.stack([rho * u, rho * u * u + p, u * (energy + p)])


@pytest.mark.parametrize("test", sorted(TORO_TESTS))
def test_integrals_change_only_by_boundary_fluxes(test):
    """d/dt int U dx = F(U_L) - F(U_R) while all waves stay inside [-1/2, 1/2]."""
    left, right = TORO_TESTS[test][:2]
    w = riemann_wave_speeds(left=left, right=right)
    t = 0.4 / max(abs(w["left_head"]), abs(w["right_head"]))
    n = 200_000
    dx = 1.0 / n
    x = -0.5 + dx * (np.arange(n) + 0.5)  # midpoint rule
    u_t, _ = conserved(exact_riemann(x, t, left=left, right=right))
    u_0, flux = conserved(exact_riemann(np.array([-0.5, 0.5]), 0.0, left=left, right=right))
    expected = 0.5 * (u_0[:, 0] + u_0[:, 1]) + t * (flux[:, 0] - flux[:, 1])
    integral = u_t.sum(axis=1) * dx
    # Midpoint rule: error <= |jump| dx at each of the (at most 3) discontinuities, O(dx^2) else.
    bound = 3.0 * dx * np.abs(u_t).max(axis=1)
    assert np.all(np.abs(integral - expected) <= bound), (integral, expected, bound)


@pytest.mark.parametrize("test", [1, 3, 5])
def test_shock_speed_satisfies_rankine_hugoniot(test):
    left, right = TORO_TESTS[test][:2]
    w = riemann_wave_speeds(left=left, right=right)
    shocks = [s for s in ("left", "right") if w[f"{s}_wave"] == "shock"]
    assert shocks
    t = 0.1
    for side in shocks:
        s = w[f"{side}_head"]
        xs = s * t + np.array([-1e-9, 1e-9])  # just behind/ahead of the shock
        uu, ff = conserved(exact_riemann(xs, t, left=left, right=right))
        # All three jump conditions F(b) - F(a) = s (U(b) - U(a)) hold with the same s.
        jump_u, jump_f = uu[:, 1] - uu[:, 0], ff[:, 1] - ff[:, 0]
        assert np.all(np.abs(jump_f - s * jump_u) <= 1e-11 * np.abs(jump_f).max())
        assert abs(jump_u[0]) > 0.1 * min(left[0], right[0])  # a real jump, not a smooth point
    if test == 1:  # Sod: Toro's shock speed 1.75216 (section 4.3.3)
        assert abs(w["right_head"] - 1.75216) < 0.5e-5


def test_sampled_shock_sits_at_the_rankine_hugoniot_position():
    x = np.linspace(-0.5, 0.5, 10_001)
    sol = sod_shock_tube(x, 0.2)
    i = np.argmax(np.abs(np.diff(sol["p"])))  # the largest pressure jump is the shock
    assert x[i] <= 1.75216 * 0.2 <= x[i + 1]
    # Contact: density jumps, pressure and velocity continuous.
    j = np.argmax(np.abs(np.diff(sol["rho"])) * (x[:-1] < 0.25))
    assert x[j] <= 0.92745 * 0.2 <= x[j + 1]
    assert abs(sol["p"][j] - sol["p"][j + 1]) < 1e-14


def test_rarefaction_fan_is_isentropic_with_constant_riemann_invariant():
    x = np.linspace(-0.23, -0.02, 101)  # inside Sod's left fan at t = 0.2
    sol = sod_shock_tube(x, 0.2)
    g = GAMMA
    entropy = sol["p"] / sol["rho"] ** g
    c = np.sqrt(g * sol["p"] / sol["rho"])
    invariant = sol["u"] + 2.0 * c / (g - 1.0)
    tol = 1e-13
    assert np.ptp(entropy) < tol
    assert np.allclose(invariant, 2.0 * math.sqrt(g) / (g - 1.0), rtol=tol, atol=0)
    # Self-similar fan: u - c = x / t.
    assert np.allclose(sol["u"] - c, x / 0.2, rtol=0, atol=1e-13)
    assert np.allclose(sol["e"], sol["p"] / ((g - 1.0) * sol["rho"]), rtol=1e-15)


def test_initial_time_returns_the_initial_data():
    sol = exact_riemann([-1.0, -1e-12, 0.0, 2.0], 0.0, left=(2.0, 0.5, 3.0), right=(1.0, 0.1, 1.0))
    assert np.array_equal(sol["rho"], [2.0, 2.0, 1.0, 1.0])
    assert np.array_equal(sol["u"], [0.5, 0.5, 0.1, 0.1])


def test_vacuum_generating_data_raise():
    with pytest.raises(ValueError, match="vacuum"):
        riemann_star_state(left=(1.0, -4.0, 0.4), right=(1.0, 4.0, 0.4))
    with pytest.raises(ValueError, match="rho > 0 and p > 0"):
        exact_riemann([0.0], 0.1, left=(1.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="t must be >= 0"):
        exact_riemann([0.0], -0.1)


def test_l1_error():
    x = np.linspace(0.0, 1.0, 11)
    rng = np.random.default_rng(0)
    perm = rng.permutation(11)
    # trapezoid weights integrate |f - g| = x exactly: mean 1/2; unsorted input is sorted first
    assert abs(l1_error(x[perm], x[perm], np.zeros(11)) - 0.5) < 1e-15
    w = np.full(11, 2.0)
    assert abs(l1_error(x, x + 3.0, x, weights=w) - 3.0) < 1e-15
    with pytest.raises(ValueError):
        l1_error(x, x, x[:-1])


def test_elastic_wave_speeds():
    E, nu, rho = 210e9, 0.3, 7850.0
    assert abs(bar_wave_speed(E, rho) - math.sqrt(E / rho)) < 1e-9
    assert abs(bar_wave_speed(E, rho) - 5172.2) < 0.1
    lam = E * nu / ((1 + nu) * (1 - 2 * nu))
    mu = E / (2 * (1 + nu))
    assert abs(dilatational_wave_speed(E, nu, rho) - math.sqrt((lam + 2 * mu) / rho)) < 1e-9
    assert abs(shear_wave_speed(E, nu, rho) - math.sqrt(mu / rho)) < 1e-9
    assert abs(dilatational_wave_speed(E, 0.0, rho) - bar_wave_speed(E, rho)) < 1e-9
    with pytest.raises(ValueError, match="Poisson"):
        dilatational_wave_speed(E, 0.5, rho)


def test_hydrostatic_pressure():
    p = hydrostatic_pressure([0.0, 10.0], rho=1000.0, g=9.81, p0=101325.0)
    assert np.allclose(p, [101325.0, 101325.0 + 98100.0], rtol=1e-15)


def test_dam_break_references():
    assert MARTIN_MOYCE_1952.shape == (15, 2)
    assert not MARTIN_MOYCE_1952.flags.writeable
    T, Z = MARTIN_MOYCE_1952.T
    assert np.all(np.diff(T) > 0) and np.all(np.diff(Z) > 0)
    # In Martin & Moyce's variables (H = 2a) Ritter's front is Z = 1 + 2T: the measured
    # front is slower (friction, the non-hydrostatic start).
    assert np.all(Z < 1.0 + 2.0 * T)
    a, g = 0.05715, 9.81  # 2.25 in
    t, xf = martin_moyce_surge_front(a=a, g=g).T
    assert np.allclose(t * math.sqrt(2 * g / a), T, rtol=1e-14)
    assert np.allclose(xf / a, Z, rtol=1e-14)
    assert abs(ritter_front_speed(1.0, g=9.81) - 2 * math.sqrt(9.81)) < 1e-15
    assert np.allclose(ritter_front_position([0.0, 2.0], 0.5, g=2.0, x0=1.0), [1.0, 5.0])


def test_taylor_bar_estimate_is_consistent_with_taylors_relation():
    L0, U, rho, Y = 0.0254, 190.0, 8930.0, 0.4e9  # about Wilkins & Guinan's copper
    L1 = taylor_bar_final_length(L0, U, rho, Y)
    assert abs(L1 / L0 - math.exp(-rho * U**2 / (2 * Y))) < 1e-15
    assert abs(taylor_dynamic_yield_stress(L0, L1, L1, U, rho) / Y - 1.0) < 1e-12
    # Taylor's general relation tends to the X = L1 limit continuously.
    y_near = taylor_dynamic_yield_stress(L0, L1, L1 * (1 - 1e-7), U, rho)
    assert abs(y_near / Y - 1.0) < 1e-6
