"""The paper's controllers: coordinated errors, control laws, adaptation, filter."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from auv_coord_env.comms import Inbox, SlotTable
from auv_coord_env.control import (
    AdaptationGains,
    AdaptiveSlidingModeController,
    DepthLoopGains,
    OwnMeasurements,
    SlidingModeController,
    SMCGains,
    encode_message,
    paper_adaptation_signal,
)
from auv_coord_env.control.smc import GroupedSlidingModeController, critically_damped_step
from auv_coord_env.dynamics import PAPER_AUV
from auv_coord_env.graph import chain, figure1, random_spanning_tree, star

MODEL = PAPER_AUV.pitch_model()
U0 = PAPER_AUV.cruise_speed


def _inbox(graph, z, zdot, theta, q, theta_d, theta_d_rate, zd=20.0, zd_rate=0.0):
    """Ideal delivery for one world; per-vehicle arrays of shape (N,)."""
    slots = SlotTable.from_graph(graph)
    msg = encode_message(np.asarray(theta_d)[None], np.asarray(theta_d_rate)[None])
    return slots.deliver(
        np.asarray(z, float)[None], np.asarray(zdot, float)[None],
        np.asarray(theta, float)[None], np.asarray(q, float)[None], msg, zd, zd_rate,
    )


def _own(u, w, q, z, theta):
    return OwnMeasurements(*(np.asarray(v, float)[None] for v in (u, w, q, z, theta)))


def _controller_with_reference(cls, n, theta_d, theta_d_rate, **kw):
    c = cls(MODEL, **kw)
    c.reset((1, n))
    c.state.theta_d[:] = theta_d
    c.state.theta_d_rate[:] = theta_d_rate
    return c


def test_figure1_pitch_errors_match_eq29_when_references_are_zero():
    # With theta_d = 0 everywhere, eq. (29): e1 = th1 - th_d0 (= th1), e2 = th2 - th1,
    # e3 = th3 - th2/2 - th1/2.
    g = figure1()
    th = np.array([0.1, -0.2, 0.05])
    inbox = _inbox(g, [10, 12, 8], [0, 0, 0], th, [0, 0, 0], [0, 0, 0], [0, 0, 0])
    c = _controller_with_reference(SlidingModeController, 3, 0.0, 0.0)
    e = c.loop_terms(_own([U0] * 3, [0] * 3, [0] * 3, [10, 12, 8], th), inbox)["e"][0]
    np.testing.assert_allclose(e, [0.1, -0.2 - 0.1, 0.05 + 0.1 - 0.05], atol=1e-15)


def test_figure1_depth_errors_match_eq15():
    g = figure1()
    z = np.array([10.0, 12.0, 8.0])
    inbox = _inbox(g, z, [0, 0, 0], [0] * 3, [0] * 3, [0] * 3, [0] * 3, zd=20.0)
    c = _controller_with_reference(SlidingModeController, 3, 0.0, 0.0)
    zt = c.loop_terms(_own([U0] * 3, [0] * 3, [0] * 3, z, [0] * 3), inbox)["z_tilde"][0]
    # z1 - z_d, z2 - z1, z3 - (z1 + z2)/2
    np.testing.assert_allclose(zt, [-10.0, 2.0, -3.0], atol=1e-15)


@settings(max_examples=40, deadline=None)
@given(n=st.integers(1, 9), seed=st.integers(0, 2**31 - 1), extra=st.integers(0, 4))
def test_pitch_error_is_L_times_tracking_error_and_L_inv_S_is_xi(n, seed, extra):
    # e = L (theta - theta_d) (our reading of (27)-(31)) and, eqs. (48)-(54),
    # L^{-1} S = xi with xi_i = eps_dot_i + lambda eps_i: the paper's centralised
    # adaptation signal equals a quantity each vehicle computes locally.
    rng = np.random.default_rng(seed)
    max_extra = n * (n - 1) - (n - 1)
    g = random_spanning_tree(n, rng, extra_edges=min(extra, max(max_extra, 0)))
    th, q = rng.normal(0, 0.1, n), rng.normal(0, 0.05, n)
    thd, thd_rate = rng.normal(0, 0.1, n), rng.normal(0, 0.05, n)
    z = rng.uniform(5, 30, n)
    inbox = _inbox(g, z, np.zeros(n), th, q, thd, thd_rate)
    c = _controller_with_reference(SlidingModeController, n, thd, thd_rate)
    tr = c.loop_terms(_own(np.full(n, U0), np.zeros(n), q, z, th), inbox)
    lf = g.normalized_laplacian[1:, 1:]
    np.testing.assert_allclose(tr["e"][0], lf @ (th - thd), atol=1e-12)
    np.testing.assert_allclose(np.linalg.solve(lf, tr["s"][0]), tr["xi"][0], atol=1e-10)


def test_pitch_command_for_a_10m_error_is_the_0p5_m_per_s_descent_pitch():
    # lambda_z * 10 m = 0.5 m/s; level flight alpha = 0: theta_f = -asin(0.5/U0) = -4.17 deg.
    g = star(1)
    inbox = _inbox(g, [10.0], [0.0], [0.0], [0.0], [0.0], [0.0], zd=20.0)
    c = _controller_with_reference(SlidingModeController, 1, 0.0, 0.0)
    tf = c.loop_terms(_own([U0], [0.0], [0.0], [10.0], [0.0]), inbox)["theta_f"][0, 0]
    assert math.degrees(tf) == pytest.approx(-math.degrees(math.asin(0.5 / U0)), abs=1e-12)
    assert math.degrees(tf) == pytest.approx(-4.17, abs=0.01)


def test_pitch_command_saturates_and_guards_arcsin():
    g = star(1)
    gains = DepthLoopGains(lambda_z=0.05, phi_z=10.0)
    c = SlidingModeController(MODEL, depth=gains)
    c.reset((1, 1))
    own = _own([U0], [0.0], [0.0], [0.0], [0.0])
    # 100 m error: Phi_z caps the commanded rate at lambda_z * Phi_z = 0.5 m/s.
    tf = c.loop_terms(own, _inbox(g, [0.0], [0], [0], [0], [0], [0], zd=100.0))["theta_f"][0, 0]
    assert tf == pytest.approx(-math.asin(0.5 / U0), abs=1e-12)
    # A desired-depth rate of 50 m/s (|mu| > 1): guarded at the max path angle.
    tf = c.loop_terms(own, _inbox(g, [0.0], [0], [0], [0], [0], [0], zd=0.0, zd_rate=50.0))
    assert tf["theta_f"][0, 0] == pytest.approx(-gains.max_path_angle, abs=1e-12)


def test_angle_of_attack_enters_with_the_ned_sign():
    # Flying level with w > 0 (sinking through the water), holding depth needs the nose
    # up by alpha = atan2(w, u): then z_dot = -u sin(theta) + w cos(theta) = 0.
    g = star(1)
    c = _controller_with_reference(SlidingModeController, 1, 0.0, 0.0)
    w = 0.3
    tf = c.loop_terms(_own([U0], [w], [0], [20.0], [0]), _inbox(g, [20.0], [0], [0], [0], [0], [0]))
    theta_f = tf["theta_f"][0, 0]
    assert theta_f == pytest.approx(math.atan2(w, U0), abs=1e-12)
    assert -U0 * math.sin(theta_f) + w * math.cos(theta_f) == pytest.approx(0.0, abs=1e-12)


def test_smc_law_realises_the_reaching_law_on_the_nominal_model():
    # Eq. (37) into (35): with the controller's own model and no neighbour
    # accelerations, s_dot = -t s - k sgn(s) exactly.
    g = star(1)
    gains = SMCGains(lam=1.0, t=0.05, k=10.0)
    thd, thd_rate = 0.03, -0.01
    c = _controller_with_reference(SlidingModeController, 1, thd, thd_rate, smc=gains)
    own = _own([U0], [0.1], [0.02], [15.0], [-0.05])
    inbox = _inbox(g, [15.0], [0.0], [-0.05], [0.02], [thd], [thd_rate])
    tr = c.loop_terms(own, inbox)
    delta = c.compute(own, inbox, 0.05).rudder[0, 0]
    y = np.array([U0 * 0.1, 0.02, 0.02 * 0.02, math.sin(-0.05), math.cos(-0.05)])
    q_dot = y @ MODEL.a + MODEL.b * delta  # eq. (32) with n = 0
    s = tr["s"][0, 0]
    s_dot = q_dot - tr["theta_d_acc"][0, 0] + gains.lam * tr["e_rate"][0, 0]  # eq. (34)
    assert s_dot == pytest.approx(-gains.t * s - gains.k * np.sign(s), rel=1e-12)


def test_rudder_sign_raises_a_nose_that_is_too_low():
    # theta below its reference: the controller must ask for a nose-up moment, i.e.
    # delta < 0 (trailing edge up), because M_delta < 0.
    g = star(1)
    c = _controller_with_reference(SlidingModeController, 1, 0.0, 0.0)
    own = _own([U0], [0.0], [0.0], [20.0], [-0.05])
    out = c.compute(own, _inbox(g, [20.0], [0], [-0.05], [0], [0], [0]), 0.05)
    assert out.surface[0, 0] < 0
    assert out.rudder[0, 0] < 0
    assert MODEL.b < 0


def test_boundary_layer_replaces_sgn_by_saturation():
    c = SlidingModeController(MODEL, smc=SMCGains(boundary_layer=0.5))
    np.testing.assert_allclose(c._switch(np.array([-1.0, -0.25, 0.0, 0.1, 2.0])),
                               [-1.0, -0.5, 0.0, 0.2, 1.0])
    c0 = SlidingModeController(MODEL)
    np.testing.assert_array_equal(c0._switch(np.array([-0.001, 0.0, 3.0])), [-1.0, 0.0, 1.0])


def test_reference_filter_step_is_exact():
    # Closed form of (26) against a fine RK4 integration of the same ODE.
    om, dt, target = 0.5, 0.7, 0.2
    x, v = -0.1, 0.05
    xe, ve = critically_damped_step(np.array(x), np.array(v), target, om, dt)
    n = 20000
    h = dt / n

    def f(s):
        return np.array([s[1], om * om * (target - s[0]) - 2 * om * s[1]])

    s = np.array([x, v])
    for _ in range(n):
        k1 = f(s)
        k2 = f(s + h / 2 * k1)
        k3 = f(s + h / 2 * k2)
        k4 = f(s + h * k3)
        s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert float(xe) == pytest.approx(s[0], abs=1e-13)
    assert float(ve) == pytest.approx(s[1], abs=1e-13)


def test_message_carries_the_advanced_reference():
    g = star(1)
    c = _controller_with_reference(SlidingModeController, 1, 0.0, 0.0)
    own = _own([U0], [0.0], [0.0], [10.0], [0.0])
    c.compute(own, _inbox(g, [10.0], [0], [0], [0], [0], [0]), 0.05)
    msg = c.message()
    assert msg.shape == (1, 1, 2)
    # the filter moved towards theta_f < 0 (descend): theta_d_rate < 0 after one step
    assert msg[0, 0, 1] < 0
    assert np.all(np.abs(msg) <= 1)


def test_adaptive_estimates_respect_projection():
    ad = AdaptationGains(k2=50.0, k3=100.0, c_bounds=(0.5, 2.0), n_max=3.0)
    c = AdaptiveSlidingModeController(MODEL, adaptation=ad)
    c.reset((1, 2))
    g = chain(2)
    c_nom = 1.0 / MODEL.b
    for k in range(200):
        th = 0.2 * math.sin(0.3 * k)
        own = _own([U0, U0], [0.2, -0.2], [0.05, -0.05], [10.0, 12.0], [th, -th])
        inbox = _inbox(g, [10.0, 12.0], [0, 0], [th, -th], [0.05, -0.05],
                       [0.0, 0.0], [0.0, 0.0])
        c.compute(own, inbox, 0.05)
        est = c.estimates
        assert np.all(est["c_hat"] <= 0.5 * c_nom + 1e-15)  # c < 0: |c_hat| >= 0.5 |c|
        assert np.all(est["c_hat"] >= 2.0 * c_nom - 1e-15)
        assert np.all((est["n_hat"] >= 0) & (est["n_hat"] <= 3.0))
    assert np.any(est["n_hat"] > 0)  # it did adapt


@settings(max_examples=30, deadline=None)
@given(n=st.integers(2, 8), seed=st.integers(0, 2**31 - 1))
def test_paper_adaptation_signal_is_the_proofs_cross_term(n, seed):
    # (65)-(72): S^T L^-1 (a_tilde y) = sum_i sigma_i a_tilde_i y_i needs sigma = L^-T S
    # (a column of L^-1 per vehicle), not the distributed L^-1 S = xi.
    rng = np.random.default_rng(seed)
    g = random_spanning_tree(n, rng)
    lf = g.normalized_laplacian[1:, 1:]
    s, y = rng.normal(size=(2, 3, n))  # 3 worlds
    sigma = paper_adaptation_signal(s, lf)
    assert sigma.shape == (3, n)
    linv = np.linalg.inv(lf)
    np.testing.assert_allclose(np.sum(sigma * y, axis=-1),
                               np.einsum("bi,ij,bj->b", s, linv, y), atol=1e-10)


def test_paper_signal_differs_from_xi_on_figure1():
    lf = figure1().normalized_laplacian[1:, 1:]
    # L^-1 = [[1, 0, 0], [1, 1, 0], [1, 0.5, 1]] (v2 hears v1, v3 hears v1 and v2)
    s = np.array([0.0, 0.0, 1.0])  # only vehicle 3 (nobody listens to it) is off its surface
    # L^-1 S (= xi) keeps it to vehicle 3; the proof's L^-T S also makes vehicles 1 and
    # 2, whom vehicle 3 listens to, adapt on vehicle 3's surface
    np.testing.assert_allclose(np.linalg.solve(lf, s), [0.0, 0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(paper_adaptation_signal(s, lf), [1.0, 0.5, 1.0], atol=1e-15)


def test_anti_windup_pauses_adaptation_while_the_command_saturates():
    g = chain(2)
    own = _own([U0, U0], [0.2, -0.2], [0.05, -0.05], [10.0, 12.0], [0.2, -0.2])
    inbox = _inbox(g, [10.0, 12.0], [0, 0], [0.2, -0.2], [0.05, -0.05], [0, 0], [0, 0])
    est = {}
    for limit in (math.inf, 100.0, 1e-9):
        c = AdaptiveSlidingModeController(
            MODEL, smc=SMCGains(boundary_layer=0.5),
            adaptation=AdaptationGains(anti_windup_limit=limit))
        c.reset((1, 2))
        before = c.estimates
        out = c.compute(own, inbox, 0.05)
        est[limit] = c.estimates
        moved = [not np.array_equal(est[limit][k], before[k]) for k in before]
        saturated = np.abs(out.rudder) > limit
        if limit == 1e-9:
            assert saturated.all() and not any(moved)  # frozen while saturated
        else:
            assert not saturated.any() and all(moved)
    for k in est[math.inf]:  # a limit that does not bind changes nothing
        np.testing.assert_array_equal(est[100.0][k], est[math.inf][k])


def test_adaptive_c_hat_moves_the_right_way_for_a_weak_rudder():
    # If the rudder is weaker than modelled, |c| should grow.  Closed loop on the
    # paper model q_dot = a Y + b_true delta with b_true = 0.5 b, single vehicle.
    ad = AdaptationGains(k1=(0, 0, 0, 0, 0), k2=0.05, k3=0.0)
    gains = SMCGains(boundary_layer=0.5)
    c = AdaptiveSlidingModeController(MODEL, smc=gains, adaptation=ad)
    c.reset((1, 1))
    g = star(1)
    th, q, dt = 0.0, 0.0, 0.01
    for k in range(3000):
        own = _own([U0], [0.0], [q], [20.0], [th])
        ref = 0.05 * math.sin(0.5 * k * dt)  # a moving reference keeps s busy
        c.state.theta_d[:] = ref
        c.state.theta_d_rate[:] = 0.025 * math.cos(0.5 * k * dt)
        out = c.compute(own, _inbox(g, [20.0], [0], [th], [q], [ref], [0]), dt)
        delta = float(np.clip(out.rudder[0, 0], -0.26, 0.26))
        y = np.array([0.0, q, q * abs(q), math.sin(th), math.cos(th)])
        q += dt * (y @ MODEL.a + 0.5 * MODEL.b * delta)
        th += dt * q
    assert abs(c.estimates["c_hat"][0, 0]) > abs(1.0 / MODEL.b)


@pytest.mark.parametrize(
    "factory, match",
    [
        (lambda: DepthLoopGains(lambda_z=-1.0), "lambda_z"),
        (lambda: DepthLoopGains(phi_z=0.0), "phi_z"),
        (lambda: DepthLoopGains(max_path_angle=2.0), "max_path_angle"),
        (lambda: SMCGains(k=-1.0), "k"),
        (lambda: SMCGains(lam=0.0), "lam"),
        (lambda: SMCGains(boundary_layer=float("nan")), "boundary_layer"),
        (lambda: AdaptationGains(k1=(1.0, 2.0)), "k1"),
        (lambda: AdaptationGains(k2=-1.0), "k2"),
        (lambda: AdaptationGains(c_bounds=(2.0, 3.0)), "c_bounds"),
        (lambda: AdaptationGains(adaptation_signal="global"), "adaptation_signal"),
        (lambda: AdaptationGains(anti_windup_limit=0.0), "anti_windup_limit"),
        (lambda: AdaptationGains(anti_windup_limit=float("nan")), "anti_windup_limit"),
    ],
)
def test_bad_gains_name_the_parameter(factory, match):
    with pytest.raises(ValueError, match=match):
        factory()


def test_unknown_gain_keyword_is_an_error():
    with pytest.raises(TypeError, match="lamda"):
        SMCGains(lamda=1.0)  # type: ignore[call-arg]


def test_controller_misuse_errors():
    with pytest.raises(TypeError, match="model"):
        SlidingModeController("paper")  # type: ignore[arg-type]
    c = SlidingModeController(MODEL)
    with pytest.raises(RuntimeError, match="reset"):
        c.message()
    ac = AdaptiveSlidingModeController(
        MODEL, adaptation=AdaptationGains(adaptation_signal="centralised")
    )
    ac.reset((1, 1))
    g = star(1)
    with pytest.raises(ValueError, match="sigma"):
        ac.compute(_own([U0], [0], [0], [10], [0]), _inbox(g, [10], [0], [0], [0], [0], [0]), 0.05)


def _random_step_inputs(rng, b, n, k):
    """Own measurements and an inbox of random values in the ranges a run meets."""
    own = OwnMeasurements(u=rng.uniform(1.0, 2.5, (b, n)), w=rng.uniform(-0.2, 0.2, (b, n)),
                          q=rng.uniform(-0.1, 0.1, (b, n)), z=rng.uniform(0, 40, (b, n)),
                          theta=rng.uniform(-0.4, 0.4, (b, n)))
    weight = rng.uniform(0, 1, (b, n, k)) * (rng.random((b, n, k)) < 0.7)
    inbox = Inbox(
        leader_weight=rng.uniform(0, 1, (b, n)) * (rng.random((b, n)) < 0.5),
        leader_depth=rng.uniform(0, 40, (b, n)), leader_depth_rate=rng.uniform(-1, 1, (b, n)),
        weight=weight, valid=weight > 0, age=np.zeros((b, n, k)),
        depth=rng.uniform(0, 40, (b, n, k)), depth_rate=rng.uniform(-1, 1, (b, n, k)),
        pitch=rng.uniform(-0.4, 0.4, (b, n, k)), pitch_rate=rng.uniform(-0.1, 0.1, (b, n, k)),
        message=rng.uniform(-0.3, 0.3, (b, n, k, 3)))  # a third float the law ignores
    return own, inbox


def test_the_compiled_grouped_step_is_the_numpy_one():
    """GroupedSlidingModeController's compiled step (control/compiled.py) against its
    numpy reference, step by step on random inputs, for worlds that take every branch:
    sgn and boundary layer, fixed and adaptive gains, the three adaptation signals (the
    centralised one given as an array and as a function of s), dead zone, anti-windup,
    the projections (large adaptation rates drive c_hat and N_hat to their bounds)."""
    from auv_coord_env.control.compiled import COMPILED_AVAILABLE

    if not COMPILED_AVAILABLE:
        pytest.skip("needs numba (the 'fast' extra)")
    fast = {"k1": (50.0, 50.0, 50.0, 50.0, 50.0), "k2": 5.0, "k3": 500.0}
    worlds = [
        SlidingModeController(MODEL),
        SlidingModeController(MODEL, smc=SMCGains(boundary_layer=0.05, n=0.3, t=0.2)),
        AdaptiveSlidingModeController(MODEL),
        AdaptiveSlidingModeController(MODEL, smc=SMCGains(boundary_layer=0.02),
                                      adaptation=AdaptationGains(adaptation_signal="surface",
                                                                 **fast)),
        AdaptiveSlidingModeController(
            MODEL, smc=SMCGains(boundary_layer=0.1, lam=0.5),
            adaptation=AdaptationGains(adaptation_signal="centralised",
                                       anti_windup_limit=0.05, adaptation_deadzone=0.01,
                                       **fast)),
        AdaptiveSlidingModeController(MODEL, adaptation=AdaptationGains(
            adaptation_deadzone=0.02, c_bounds=(0.9, 1.1), n_max=0.5, **fast)),
    ]
    b, n, k = len(worlds), 4, 3
    ref = GroupedSlidingModeController(worlds, backend="numpy")
    compiled = GroupedSlidingModeController(worlds, backend="numba")
    assert compiled.compiled and not ref.compiled
    for c in (ref, compiled):
        c.reset((b, n))
    rng = np.random.default_rng(7)
    fields = ("rudder", "depth_error", "theta_f", "theta_d", "pitch_error", "surface", "xi")
    saturated = np.zeros(b, bool)
    for step in range(60):
        own, inbox = _random_step_inputs(rng, b, n, k)
        lap = np.eye(n) + np.diag(np.full(n - 1, -0.5), -1)
        if step % 2:
            sigma = (lambda s, lap=lap: paper_adaptation_signal(s, lap))
        else:
            sigma = rng.normal(size=(b, n))
        want, got = ref.compute(own, inbox, 0.05, sigma=sigma), \
            compiled.compute(own, inbox, 0.05, sigma=sigma)
        for f in fields:
            np.testing.assert_allclose(getattr(got, f), getattr(want, f), rtol=1e-12,
                                       atol=1e-14, err_msg=f"step {step}: {f}")
        np.testing.assert_allclose(compiled.state.theta_d, ref.state.theta_d, rtol=1e-12,
                                   atol=1e-14)
        np.testing.assert_allclose(compiled.state.theta_d_rate, ref.state.theta_d_rate,
                                   rtol=1e-12, atol=1e-14)
        for key in ("a_hat", "c_hat", "n_hat"):
            np.testing.assert_allclose(compiled.state.extra[key], ref.state.extra[key],
                                       rtol=1e-12, atol=1e-14, err_msg=f"step {step}: {key}")
        ex = ref.state.extra
        lo, hi = np.sort(np.array([0.9, 1.1]) / MODEL.b)
        saturated[5] |= bool(np.any((ex["c_hat"][5] == lo) | (ex["c_hat"][5] == hi)))
        saturated[3] |= bool(np.any(ex["n_hat"][3] == 10.0))
    assert saturated[[3, 5]].all(), "the projection branches were not reached"
    # the worlds' estimates moved (adaptive) or stayed at the nominal values (fixed)
    a_hat = compiled.state.extra["a_hat"]
    assert np.all(a_hat[:2] == MODEL.a) and not np.allclose(a_hat[2:], MODEL.a)
    with pytest.raises(ValueError, match="sigma: a world with the 'centralised'"):
        compiled.compute(*_random_step_inputs(rng, b, n, k), 0.05)


def test_grouped_controller_backend_is_checked():
    with pytest.raises(ValueError, match="backend: expected 'auto', 'numba' or 'numpy'"):
        GroupedSlidingModeController([SlidingModeController(MODEL)], backend="cuda")
