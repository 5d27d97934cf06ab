"""Tests for the vertical-plane plant and its integrator.

The physical checks are the ones ``shared/design/PLANT.md`` lists (cited as PLANT);
each expected number says where it comes from.  Where a check can be derived
independently (steady states from force balances, integrals of the linear model)
the derivation is used instead of a remembered number.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve

from auv_coord_env.dynamics import (
    PAPER_AUV,
    REMUS100,
    actuate,
    coefficients,
    dynamics,
    level_flight_state,
    rk4_step,
    step,
)

U, W, Q, X, Z, TH = range(6)
WQT = [W, Q, TH]  # the paper's pitch/heave channel; u is held (constant-speed assumption)
P = coefficients(PAPER_AUV)
U0 = PAPER_AUV.cruise_speed  # 6.87 m/s for C_x = 0.20 (PLANT "Speed")
DEG = math.pi / 180.0


def jacobian(params, x0: np.ndarray, delta: float = 0.0, external=None) -> np.ndarray:
    """Full 6x6 Jacobian d(x_dot)/dx by central differences (step 1e-6)."""

    def f(x: np.ndarray) -> np.ndarray:
        return dynamics(0.0, x, delta, params, None if external is None else external(x))

    jac = np.empty((6, 6))
    for i in range(6):
        e = np.zeros(6)
        e[i] = 1e-6
        jac[:, i] = (f(x0 + e) - f(x0 - e)) / 2e-6
    return jac


def simulate(x0, command, duration, vehicle=PAPER_AUV, dt=0.05, substeps=2) -> np.ndarray:
    """States at every control step (shape (n+1, 6)), rudder command held constant."""
    p = coefficients(vehicle)
    x, rudder = np.array(x0, dtype=float), np.array(0.0)
    out = [x]
    for k in range(round(duration / dt)):
        x, rudder = step(x, rudder, np.array(command), p, dt, substeps, t=k * dt)
        out.append(x)
    return np.array(out)


def level(u=U0, depth=10.0, theta=0.0) -> np.ndarray:
    x = level_flight_state((), u, depth)
    x[TH] = theta
    return x


# ---------------------------------------------------------------- structure
def test_level_flight_is_an_equilibrium() -> None:
    # PLANT: delta = 0, w = q = theta = 0 at U0 is an exact equilibrium (B = W, x_G = 0).
    xd = dynamics(0.0, level(), 0.0, P)
    assert np.all(np.abs(xd[[U, W, Q, Z, TH]]) < 1e-10)
    assert xd[X] == pytest.approx(U0, rel=1e-15)


def test_forces_are_the_lumped_derivatives_without_added_mass_coriolis() -> None:
    # M * (dv_dot/dx) is the generalised-force Jacobian.  At level flight it must be
    # exactly the lumped derivatives plus the rigid-body m u q term and the restoring
    # moment -W z_G (docs/plant.md): no hidden C_A(v) (Munk) term in dF/dw.
    jac = jacobian(P, level())
    dforce = PAPER_AUV.mass_matrix @ jac[:3]
    v = PAPER_AUV
    assert dforce[:, W] == pytest.approx([0.0, v.Z_uw * U0, v.M_uw * U0], abs=1e-4)
    assert dforce[:, Q] == pytest.approx(
        [0.0, v.Z_uq * U0 + v.mass * U0, v.M_uq * U0 - v.mass * v.x_g * U0], abs=1e-4
    )
    assert dforce[:, TH] == pytest.approx([0.0, 0.0, -v.weight * v.z_g], abs=1e-4)
    assert dforce[0, U] == pytest.approx(2 * v.X_uu * U0, rel=1e-6)  # quadratic drag
    # nothing depends on the earth position (x, z): depth is a cyclic coordinate
    assert np.all(jac[:, X] == 0) and np.all(jac[:, Z] == 0)


def test_kinematics() -> None:
    # eq. (2): x_dot = u cos th + w sin th, z_dot = -u sin th + w cos th, th_dot = q
    x = np.array([2.0, 0.3, 0.1, 5.0, 7.0, 0.4])
    xd = dynamics(0.0, x, 0.0, P)
    assert xd[X] == pytest.approx(2.0 * math.cos(0.4) + 0.3 * math.sin(0.4), rel=1e-15)
    assert xd[Z] == pytest.approx(-2.0 * math.sin(0.4) + 0.3 * math.cos(0.4), rel=1e-15)
    assert xd[TH] == 0.1


def _skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def reference_dynamics(x: np.ndarray, delta: float, v) -> np.ndarray:
    """Independent 6-DOF matrix formulation (Fossen 2011) restricted to the vertical plane.

    M_RB = [[m I, -m S(r_g)], [m S(r_g), I_o]] (eq. 3.44), C_RB(nu) = [[m S(w), -m S(w) S(r_g)],
    [m S(r_g) S(w), -S(I_o w)]] (eq. 3.60), g(eta) of eq. 4.6 with phi = 0, added mass M_A
    (no C_A: lumped coefficients) and the lumped Prestero-form hydrodynamics of Vehicle.
    """
    u, w, q, _, _, th = x
    nu = np.array([u, 0.0, w, 0.0, q, 0.0])
    r_g = np.array([v.x_g, 0.0, v.z_g])
    i_o = np.diag([1.0, v.inertia_yy, 1.0])  # I_xx, I_zz do not enter the vertical plane
    m = v.mass
    m_rb = np.block([[m * np.eye(3), -m * _skew(r_g)], [m * _skew(r_g), i_o]])
    om = nu[3:]
    c_rb = np.block(
        [
            [m * _skew(om), -m * _skew(om) @ _skew(r_g)],
            [m * _skew(r_g) @ _skew(om), -_skew(i_o @ om)],
        ]
    )
    wb, bb = v.weight, v.buoyancy
    g = np.array(
        [
            (wb - bb) * math.sin(th),
            0.0,
            -(wb - bb) * math.cos(th),
            0.0,
            (v.z_g * wb - v.z_b * bb) * math.sin(th) + (v.x_g * wb - v.x_b * bb) * math.cos(th),
            0.0,
        ]
    )
    hydro = np.array(
        [
            v.thrust + v.X_uu * u * abs(u) + v.X_wq * w * q + v.X_qq * q * q,
            0.0,
            v.Z_uw * u * w
            + v.Z_uq * u * q
            + v.Z_uud * u * u * delta
            + v.Z_ww * w * abs(w)
            + v.Z_qq * q * abs(q),
            0.0,
            v.M_uw * u * w
            + v.M_uq * u * q
            + v.M_uud * u * u * delta
            + v.M_ww * w * abs(w)
            + v.M_qq * q * abs(q),
            0.0,
        ]
    )
    rhs = hydro - c_rb @ nu - g
    idx = [0, 2, 4]
    m_a = -np.array([[v.X_udot, 0, 0], [0, v.Z_wdot, v.Z_qdot], [0, v.M_wdot, v.M_qdot]])
    mass = m_rb[np.ix_(idx, idx)] + m_a
    assert np.allclose(mass, v.mass_matrix, rtol=1e-15, atol=0)
    vdot = np.linalg.solve(mass, rhs[idx])
    rot = np.array([u * math.cos(th) + w * math.sin(th), -u * math.sin(th) + w * math.cos(th), q])
    return np.concatenate([vdot, rot])


@settings(max_examples=60, deadline=None)
@given(
    st.sampled_from(["paper", "remus", "offset"]),
    st.floats(-2.0, 8.0),
    st.floats(-1.0, 1.0),
    st.floats(-0.5, 0.5),
    st.floats(-math.pi, math.pi),
    st.floats(-0.3, 0.3),
)
def test_dynamics_match_independent_matrix_formulation(kind, u, w, q, th, de) -> None:
    # The offset vehicle exercises x_G, z_B, B != W and the quadratic terms.
    vehicle = {"paper": PAPER_AUV, "remus": REMUS100, "offset": OFFSET}[kind]
    x = np.array([u, w, q, 3.0, 20.0, th])
    got = dynamics(0.0, x, de, coefficients(vehicle))
    want = reference_dynamics(x, de, vehicle)
    assert np.allclose(got, want, rtol=1e-10, atol=1e-12)


OFFSET = REMUS100.replace(x_g=0.01, z_b=-0.005, buoyancy=290.0)


# -------------------------------------------------------------- eigenvalues
def _sorted_eigs(jac: np.ndarray, idx) -> np.ndarray:
    ev = np.linalg.eigvals(jac[np.ix_(idx, idx)])
    return ev[np.lexsort((ev.imag, ev.real))]


def test_linearised_eigenvalues_at_u0() -> None:
    # PLANT: eigenvalues of the (w, q, theta) plant at U0 about -1.270 and -0.113 +/- 0.043j.
    # The (w, q, theta) block of the full Jacobian is the Jacobian with u held at U0.
    jac = jacobian(P, level())
    ev = _sorted_eigs(jac, WQT)
    assert ev[0] == pytest.approx(-1.270, abs=2e-3)
    assert ev[1] == pytest.approx(-0.113 - 0.043j, abs=2e-3)
    assert ev[2] == pytest.approx(-0.113 + 0.043j, abs=2e-3)
    # Letting u vary too adds the surge pole 2 X_u|u| U0 / (m - X_udot) = -0.192 and
    # moves the others by < 1e-4: surge couples only through m z_G in the mass matrix.
    ev4 = _sorted_eigs(jac, [U, W, Q, TH])
    surge = 2 * PAPER_AUV.X_uu * U0 / (PAPER_AUV.mass - PAPER_AUV.X_udot)
    assert ev4[1] == pytest.approx(surge, abs=1e-3)
    assert np.allclose(np.delete(ev4, 1), ev, atol=1e-4)
    # statically unstable (M_w > 0) but dynamically stable (PLANT)
    assert PAPER_AUV.M_uw > 0 and np.all(ev.real < 0)


def test_double_counted_munk_moment_diverges() -> None:
    # Fossen's C_A(v) (Kirchhoff: M = -(v x dT/dv)_y with T_A = -(X_udot u^2 + Z_wdot w^2)/2)
    # puts (X_udot - Z_wdot) u w = +1523 u w on the right-hand side of the pitch equation.
    # The lumped m_z^alpha already contains it; adding it again must give the eigenvalues
    # +0.127 and +0.083 that PLANT quotes.
    munk = PAPER_AUV.X_udot - PAPER_AUV.Z_wdot
    assert round(munk) == 1523
    assert round(munk / (114.1504 * 7.738), 2) == 1.72  # PLANT: in table units (/ Q L)

    def external(x: np.ndarray) -> np.ndarray:
        return np.array([0.0, 0.0, munk * x[U] * x[W]])

    ev = _sorted_eigs(jacobian(P, level(), external=external), WQT)
    assert np.all(np.abs(ev.imag) < 1e-9)
    assert ev[2].real == pytest.approx(0.127, abs=2e-3)
    assert ev[1].real == pytest.approx(0.083, abs=2e-3)
    assert ev[0].real < -1.0


def test_remus100_is_open_loop_unstable() -> None:
    # PLANT: REMUS 100 at 1.51 m/s linearises to about +0.42 +/- 0.20j (w, q, theta).
    # B > W, so w = q = theta = 0 is not an equilibrium: this is the Jacobian about that
    # point (the constant buoyancy force is an input and does not enter it).
    pr = coefficients(REMUS100)
    ev = _sorted_eigs(jacobian(pr, level(u=1.51)), WQT)
    assert ev[0].real < -1.0
    assert ev[2].real == pytest.approx(0.42, abs=0.02)
    assert abs(ev[2].imag) == pytest.approx(0.20, abs=0.03)

    # The true level-flight trim (u free, thrust constant): u_dot = w_dot = q_dot = z_dot = 0.
    def residual(y):
        u, w, th, de = y
        xd = dynamics(0.0, np.array([u, w, 0.0, 0.0, 0.0, th]), de, pr)
        return [xd[U], xd[W], xd[Q], xd[Z]]

    y = fsolve(residual, [1.5, 0.0, 0.0, 0.0], xtol=1e-13)
    assert np.max(np.abs(residual(y))) < 1e-12
    u, w, th, de = y
    assert abs(de) < REMUS100.rudder_limit  # the trim is reachable with the fins
    assert -REMUS100.X_uu * u * u == pytest.approx(
        REMUS100.thrust + (REMUS100.buoyancy - REMUS100.weight) * math.sin(th), rel=1e-9
    )
    jt = jacobian(pr, np.array([u, w, 0.0, 0.0, 0.0, th]), de)
    assert np.max(_sorted_eigs(jt, [U, W, Q, TH]).real) > 0.1  # still unstable at trim


# ---------------------------------------------------------- time responses
def test_pitch_disturbance_decays_and_depth_is_not_restored() -> None:
    # PLANT: 5 deg pitch, delta = 0: decays (about 1.2 deg left after 20 s); depth is not
    # restored.
    x0 = level(theta=5 * DEG)
    traj = simulate(x0, 0.0, 200.0)
    t = np.arange(len(traj)) * 0.05
    th_deg = np.degrees(traj[:, TH])
    at = {s: th_deg[round(s / 0.05)] for s in (0, 5, 10, 15, 20)}
    assert 0.6 < at[20] < 1.8
    assert at[0] > at[5] > at[10] > at[15] > at[20] > 0  # decreasing envelope
    assert np.max(np.abs(th_deg[t >= 20])) <= at[20]  # never grows back
    assert abs(th_deg[-1]) < 1e-3

    # Depth: the linear model predicts the total change dz = c^T (-A^-1) x0 with
    # c = d(z_dot)/d(w, q, theta) = (1, 0, -U0).  Nose up -> climb, by ~8.8 m.
    jac = jacobian(P, level())
    a = jac[np.ix_(WQT, WQT)]
    dz_pred = jac[Z, WQT] @ np.linalg.solve(-a, np.array([0.0, 0.0, 5 * DEG]))
    dz = traj[:, Z] - x0[Z]
    assert dz_pred < -5.0
    assert dz[-1] == pytest.approx(dz_pred, rel=0.01)  # measured: -8.7605 vs -8.7608 m
    assert abs(dz[-1] - dz[t == 100.0][0]) < 0.01  # stays changed: nothing restores depth
    assert abs(dynamics(0.0, traj[-1], 0.0, P)[Z]) < 1e-6


def test_steady_pitch_limit_from_force_balance() -> None:
    # Steady straight flight (q = 0): heave Z_w w + Z_delta delta = 0 and pitch
    # M_w w + M_delta delta = W z_G sin(theta), so sin(theta) = M_eff delta / (W z_G) with
    # M_eff = M_delta - M_w Z_delta / Z_w.  |sin| <= 1 gives PLANT's |delta| < ~0.74 deg.
    d = PAPER_AUV.linear_derivatives()
    m_eff = d["M_delta"] - d["M_w"] * d["Z_delta"] / d["Z_w"]
    restoring = PAPER_AUV.weight * PAPER_AUV.z_g
    assert round(restoring, 1) == 470.4  # W z_G (PLANT)
    assert math.degrees(restoring / abs(m_eff)) == pytest.approx(0.74, abs=0.01)


def test_small_held_rudder_reaches_steady_pitch() -> None:
    # 0.5 deg: steady pitch theta = asin(M_eff delta / (W z_G)) = -42.3 deg, q -> 0.
    d = PAPER_AUV.linear_derivatives()
    m_eff = d["M_delta"] - d["M_w"] * d["Z_delta"] / d["Z_w"]
    theta_ss = math.asin(m_eff * 0.5 * DEG / (PAPER_AUV.weight * PAPER_AUV.z_g))
    traj = simulate(level(), 0.5 * DEG, 120.0)
    assert abs(traj[-1, Q]) < 1e-4
    assert np.all(np.abs(traj[-200:, Q]) < 1e-3)  # settled over the last 10 s
    assert math.degrees(traj[-1, TH]) == pytest.approx(math.degrees(theta_ss), abs=0.3)


@pytest.mark.parametrize(("delta_deg", "within_s"), [(3.0, 20.0), (1.0, 60.0)])
def test_held_rudder_above_limit_loops(delta_deg: float, within_s: float) -> None:
    # PLANT: a held rudder of a few degrees has no steady state; the vehicle loops.
    # (3 deg is 4x the 0.74 deg limit; 1 deg is just above it.)
    traj = simulate(level(), delta_deg * DEG, within_s)
    assert np.max(np.abs(traj[:, TH])) > math.pi / 2  # pitched through the vertical
    assert abs(traj[-1, Q]) > 1e-2  # q does not settle


def test_descent_pitch_for_half_a_metre_per_second() -> None:
    # PLANT: a 0.5 m/s descent at U0 needs theta = -asin(0.5/6.87) = -4.17 deg.
    theta_geo = -math.asin(0.5 / U0)
    assert math.degrees(theta_geo) == pytest.approx(-4.17, abs=0.005)
    # (1) geometry: with w = 0 the kinematics give z_dot = -U0 sin(theta) = 0.5 exactly
    assert dynamics(0.0, level(theta=theta_geo), 0.0, P)[Z] == pytest.approx(0.5, rel=1e-14)

    # (2) the trim: u_dot = w_dot = q_dot = 0 with q = 0 and z_dot = 0.5 (unknowns u, w,
    # theta, delta).  Holding that pitch needs a rudder (restoring moment) and thus an
    # angle of attack alpha = atan(w/u); the paper's eq. (24) is theta = -asin(z_dot/V) + alpha.
    def residual(y):
        u, w, th, de = y
        xd = dynamics(0.0, np.array([u, w, 0.0, 0.0, 0.0, th]), de, P)
        return [xd[U], xd[W], xd[Q], xd[Z] - 0.5]

    y = fsolve(residual, [U0, 0.0, theta_geo, 0.0], xtol=1e-13)
    assert np.max(np.abs(residual(y))) < 1e-12
    u, w, th, de = y
    assert u == pytest.approx(U0, rel=1e-9)  # B = W: descending costs no speed
    alpha = math.atan2(w, u)
    speed = math.hypot(u, w)
    assert th == pytest.approx(alpha - math.asin(0.5 / speed), abs=1e-10)  # eq. (24)
    # The angle-of-attack effect predicted by the linear force balance of the previous
    # test: delta = W z_G sin(theta) / M_eff, w = -Z_delta delta / Z_w.  It is tiny
    # (-0.012 deg), so theta is within 0.3 deg of PLANT's -4.17 deg.
    d = PAPER_AUV.linear_derivatives()
    m_eff = d["M_delta"] - d["M_w"] * d["Z_delta"] / d["Z_w"]
    de_pred = PAPER_AUV.weight * PAPER_AUV.z_g * math.sin(th) / m_eff
    w_pred = -d["Z_delta"] * de_pred / d["Z_w"]
    assert de == pytest.approx(de_pred, rel=0.02)
    assert w == pytest.approx(w_pred, rel=0.02)
    assert abs(math.degrees(alpha)) < 0.05
    assert math.degrees(th) == pytest.approx(-4.17, abs=0.3)


def test_rudder_authority() -> None:
    # PLANT: 15 deg of rudder gives 17x the largest restoring moment W z_G = 470.4 N m,
    # and |b| delta_max = 0.59 rad/s^2 (far below the paper's k = 10).
    v = PAPER_AUV
    ratio = abs(v.M_uud * U0**2 * math.radians(15.0)) / (v.weight * v.z_g)
    assert round(ratio) == 17
    assert v.rudder_limit == pytest.approx(math.radians(15.0))
    assert round(abs(v.pitch_model().b) * v.rudder_limit, 2) == 0.59


# ------------------------------------------------------------------ numerics
SWITCHES = np.radians([2.0, -3.0, 1.0, 0.0, -1.0, 4.0, -2.0, 0.0, 1.5, -0.5, 0.0, 0.0])


def test_rk4_matches_dop853_over_60_s() -> None:
    # Piecewise-constant rudder switching every 5 s (on control-step boundaries), no rate
    # limit, so the actual rudder equals the command and both solvers see the same input.
    dt, substeps = 0.05, 2
    x0 = level(theta=0.05)
    x, rudder = x0.copy(), np.array(0.0)
    for k in range(1200):
        x, rudder = step(x, rudder, np.array(SWITCHES[k // 100]), P, dt, substeps, t=k * dt)
    ref = x0.copy()
    for i, de in enumerate(SWITCHES):
        sol = solve_ivp(
            lambda t, y, de=de: dynamics(t, y, de, P),
            (5.0 * i, 5.0 * (i + 1)),
            ref,
            method="DOP853",
            rtol=1e-10,
            atol=1e-12,
        )
        assert sol.success
        ref = sol.y[:, -1]
    err = np.abs(x - ref)
    # measured ~3e-9 in z and x, <= 3e-12 elsewhere (docs/plant.md)
    assert np.all(err < 1e-6), err
    assert abs(ref[TH]) > 0.05  # the manoeuvre actually moved the vehicle


def test_rk4_is_fourth_order() -> None:
    x0 = np.array([U0, 0.1, 0.02, 0.0, 10.0, 5 * DEG])

    def run(h: float, duration: float = 10.0) -> np.ndarray:
        x = x0.copy()
        for k in range(round(duration / h)):
            x = rk4_step(k * h, x, 1.0 * DEG, P, h)
        return x

    ref = run(0.2 / 64)
    errors = [np.max(np.abs(run(h) - ref)) for h in (0.2, 0.1, 0.05)]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 3.7) & (orders < 4.3)), (errors, orders)


def test_batched_vehicles_equal_single_calls() -> None:
    # (B=4, N=3) grid of different vehicles and states vs per-element single calls.
    kinds = [
        PAPER_AUV,
        PAPER_AUV.scaled(M_uw=1.2),
        REMUS100,
        PAPER_AUV.replace(rudder_rate_limit=math.radians(10.0)),
    ]
    grid = [[kinds[(i + j) % 4] for j in range(3)] for i in range(4)]
    pb = coefficients(grid)
    assert pb.shape == (4, 3) and pb.minv.shape == (4, 3, 3, 3)
    rng = np.random.default_rng(7)
    xs = np.stack(
        [
            rng.uniform(1, 7, (4, 3)),
            rng.normal(0, 0.2, (4, 3)),
            rng.normal(0, 0.1, (4, 3)),
            rng.normal(0, 10, (4, 3)),
            rng.uniform(0, 50, (4, 3)),
            rng.normal(0, 0.3, (4, 3)),
        ],
        axis=-1,
    )
    de = rng.normal(0, 0.1, (4, 3))
    cmd = rng.normal(0, 0.3, (4, 3))
    fb = dynamics(0.0, xs, de, pb)
    xb, rb = step(xs, de, cmd, pb, 0.05, 2)
    for i in range(4):
        for j in range(3):
            p1 = coefficients(grid[i][j])
            f1 = dynamics(0.0, xs[i, j], de[i, j], p1)
            x1, r1 = step(xs[i, j], de[i, j], cmd[i, j], p1, 0.05, 2)
            # measured: bit-identical on the development machine (docs/plant.md)
            assert np.allclose(fb[i, j], f1, rtol=1e-12, atol=1e-12)
            assert np.allclose(xb[i, j], x1, rtol=1e-12, atol=1e-12)
            assert np.allclose(rb[i, j], r1, rtol=1e-12, atol=1e-12)
    # one Vehicle broadcasts over the batch like a (4, 3) grid of copies of it
    same = coefficients([[PAPER_AUV] * 3] * 4)
    assert np.allclose(dynamics(0.0, xs, de, P), dynamics(0.0, xs, de, same), rtol=1e-12, atol=0)
    with pytest.raises(TypeError, match="vehicles"):
        coefficients([PAPER_AUV, "remus100"])


# ------------------------------------------------------------------ actuator
def test_actuator_saturation() -> None:
    # PLANT / paper: |delta| <= 15 deg.
    r = actuate(np.array([0.0, 0.0, 0.0]), np.radians([30.0, -30.0, 10.0]), P, 0.025)
    assert np.allclose(r, np.radians([15.0, -15.0, 10.0]), rtol=0, atol=1e-15)
    pr = coefficients(REMUS100)
    assert float(actuate(np.array(0.0), np.array(1.0), pr, 0.1)) == pytest.approx(
        math.radians(13.6)
    )


def test_actuator_rate_limit() -> None:
    # 10 deg/s over one 0.05 s step (2 sub-steps of 0.025 s) moves exactly 0.5 deg.
    slow = PAPER_AUV.replace(rudder_rate_limit=math.radians(10.0))
    ps = coefficients(slow)
    x0 = level()
    _, r1 = step(x0, np.array(0.0), np.array(math.radians(90.0)), ps, 0.05, 2)
    assert math.degrees(float(r1)) == pytest.approx(0.5, rel=1e-12)
    _, r1 = step(x0, np.array(0.2 * DEG), np.array(-1.0), ps, 0.05, 2)
    assert math.degrees(float(r1)) == pytest.approx(-0.3, rel=1e-12)
    # a command within reach is met exactly, not overshot
    _, r2 = step(x0, np.array(0.0), np.array(0.1 * DEG), ps, 0.05, 2)
    assert float(r2) == pytest.approx(0.1 * DEG, rel=1e-15)
    # saturation comes first: 15 deg is reached after 1.5 s and held
    r = np.array(0.0)
    for _ in range(40):
        _, r = step(x0, r, np.array(math.radians(40.0)), ps, 0.05, 2)
    assert math.degrees(float(r)) == pytest.approx(15.0, rel=1e-12)


def test_zero_order_hold_and_substeps() -> None:
    # step() = sub-steps of RK4 with the (rate-limited) rudder held within each sub-step.
    slow = PAPER_AUV.replace(rudder_rate_limit=math.radians(10.0))
    ps = coefficients(slow)
    x0 = level(theta=0.02)
    cmd = np.array(math.radians(5.0))
    x_step, r_step = step(x0, np.array(0.0), cmd, ps, 0.1, substeps=4, t=3.0)
    x, r = x0.copy(), np.array(0.0)
    for k in range(4):
        r = r + np.clip(cmd - r, -math.radians(10.0) * 0.025, math.radians(10.0) * 0.025)
        x = rk4_step(3.0 + 0.025 * k, x, r, ps, 0.025)
    assert np.allclose(x_step, x, rtol=0, atol=1e-14)
    assert float(r_step) == pytest.approx(float(r), rel=1e-15)
    # without a rate limit the held command gives the same result as one constant delta
    x_step, _ = step(x0, np.array(0.0), cmd, P, 0.1, substeps=4)
    x = x0.copy()
    for k in range(4):
        x = rk4_step(0.025 * k, x, cmd, P, 0.025)
    assert np.array_equal(x_step, x)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"dt": 0.0}, "dt"),
        ({"dt": -0.05}, "dt"),
        ({"dt": float("nan")}, "dt"),
        ({"dt": float("inf")}, "dt"),
        ({"substeps": 0}, "substeps"),
        ({"substeps": -1}, "substeps"),
        ({"substeps": 1.5}, "substeps"),
    ],
)
def test_step_rejects_bad_arguments(kwargs: dict, name: str) -> None:
    args = {"dt": 0.05, "substeps": 2, **kwargs}
    with pytest.raises(ValueError, match=name):
        step(level(), np.array(0.0), np.array(0.0), P, args["dt"], args["substeps"])


def test_step_rejects_a_state_of_the_wrong_shape() -> None:
    with pytest.raises(ValueError, match=r"x: expected a state of shape \(\.\.\., 6\)"):
        step(np.zeros((3, 5)), np.zeros(3), np.zeros(3), P, 0.05, 2)


# ------------------------------------------------------------ external force
def test_external_force_enters_through_the_inverse_mass_matrix() -> None:
    x = np.array([U0, 0.1, 0.03, 0.0, 10.0, 0.1])
    base = dynamics(0.0, x, 0.01, P)
    minv = np.linalg.inv(PAPER_AUV.mass_matrix)
    moment = 500.0  # N m, nose up
    diff = dynamics(0.0, x, 0.01, P, np.array([0.0, 0.0, moment])) - base
    assert diff[Q] == pytest.approx(minv[2, 2] * moment, rel=1e-9)
    assert diff[W] == pytest.approx(minv[1, 2] * moment, rel=1e-9)  # heave-pitch coupling
    assert diff[U] == pytest.approx(minv[0, 2] * moment, rel=1e-9)  # m z_G coupling
    assert np.all(diff[3:] == 0)  # kinematics untouched
    assert diff[Q] > 0
    force = np.array([10.0, -20.0, 30.0])
    diff = dynamics(0.0, x, 0.01, P, force) - base
    assert np.allclose(diff[:3], minv @ force, rtol=1e-9, atol=1e-15)
    # batched external forces broadcast with the state
    xs = np.broadcast_to(x, (2, 3, 6))
    ext = np.zeros((2, 3, 3))
    ext[1, 2, 2] = moment
    out = dynamics(0.0, xs, 0.01, P, ext)
    assert out[1, 2, Q] - out[0, 0, Q] == pytest.approx(minv[2, 2] * moment, rel=1e-9)
