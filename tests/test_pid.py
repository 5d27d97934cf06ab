"""The cascaded PID baseline: signs and physics, anti-windup, validation, tuning smoke test."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv_coord_env.comms import Inbox
from auv_coord_env.control.depth_loop import coordinated_depth_reference, pitch_command
from auv_coord_env.control.pid import PIDController, PIDGains
from auv_coord_env.control.smc import (
    DepthLoopGains,
    OwnMeasurements,
    SlidingModeController,
    decode_message,
)
from auv_coord_env.dynamics import PAPER_AUV, coefficients
from auv_coord_env.dynamics.plant import THETA, Z
from auv_coord_env.envs.config import EnvConfig
from auv_coord_env.envs.pettingzoo_env import parallel_env
from auv_coord_env.graph import figure1
from auv_coord_env.sim import DepthSchedule, simulate
from baselines import PIDPolicy, make_policy
from baselines.pid import TuningResult, evaluate_pid, tune_pid

pytestmark = pytest.mark.filterwarnings(
    "ignore:.*(infinity|recommend|should).*:UserWarning"
)

LIMIT = PAPER_AUV.rudder_limit
U0 = PAPER_AUV.cruise_speed


def _single(z, theta=0.0, q=0.0, w=0.0, zd=20.0, shape=(1, 1)):
    """Own measurements and inbox of lone vehicles that hear the leader (no slots)."""
    f = lambda v: np.full(shape, float(v))
    own = OwnMeasurements(u=f(U0), w=f(w), q=f(q), z=f(z), theta=f(theta))
    empty = np.zeros(shape + (0,))
    inbox = Inbox(
        leader_weight=f(1.0), leader_depth=f(zd), leader_depth_rate=f(0.0), weight=empty,
        valid=empty.astype(bool), age=empty, depth=empty, depth_rate=empty, pitch=empty,
        pitch_rate=empty, message=np.zeros(shape + (0, 2)),
    )
    return own, inbox


def _controller(**gains):
    c = PIDController(LIMIT, gains=PIDGains(**gains), model=PAPER_AUV.pitch_model())
    c.reset((1, 1))
    return c


# ------------------------------------------------------------------ signs
def test_vehicle_above_the_desired_depth_pitches_nose_down():
    c = _controller()
    terms = c.compute(*_single(z=15.0), 0.05)
    assert terms.depth_error[0, 0] == -5.0
    assert terms.theta_f[0, 0] < 0.0  # nose-down pitch command
    assert terms.rudder[0, 0] > 0.0  # delta > 0: trailing edge down, nose-down moment
    deeper = _controller().compute(*_single(z=25.0), 0.05)
    assert deeper.theta_f[0, 0] > 0.0 and deeper.rudder[0, 0] < 0.0
    # pitch already below the command, or pitching down: the rudder opposes
    own, inbox = _single(z=20.0, theta=-0.1)
    assert _controller().compute(own, inbox, 0.05).rudder[0, 0] < 0.0
    own, inbox = _single(z=20.0, q=-0.1)
    assert _controller().compute(own, inbox, 0.05).rudder[0, 0] < 0.0
    # b > 0 (a hypothetical vehicle) flips the rudder, not the pitch command
    flipped = PIDController(LIMIT, model=PAPER_AUV.replace(M_uud=-PAPER_AUV.M_uud).pitch_model())
    flipped.reset((1, 1))
    assert flipped.compute(*_single(z=15.0), 0.05).rudder[0, 0] < 0.0


def test_in_the_env_a_shallow_vehicle_noses_down_and_dives():
    e = parallel_env(preset="paper")
    policy = PIDPolicy.from_env(e)
    obs, _ = e.reset(seed=0)
    for _ in range(100):  # 5 s
        obs, *_ = e.step(policy.act(obs))
    x = e.state()[:18].reshape(3, 6)
    assert np.all(x[:2, THETA] < 0.0)  # vehicles 1 and 2 (10 and 12 m) pitch nose-down
    assert np.all(x[:2, Z] > np.array([10.0, 12.0]))


def test_message_is_the_pitch_command_and_zero():
    c = _controller()
    terms = c.compute(*_single(z=15.0), 0.05)
    theta, rate = decode_message(c.message())
    np.testing.assert_allclose(theta, terms.theta_f, rtol=0, atol=1e-15)
    assert np.all(rate == 0.0)


# --------------------------------------------------------------- the scenario
def test_nominal_paper_scenario_reaches_20m_with_rudder_within_limits():
    e = parallel_env(preset="paper")
    policy = PIDPolicy.from_env(e)
    obs, _ = e.reset(seed=0)
    max_cmd, zs = 0.0, []
    while e.agents:
        act = policy.act(obs)
        max_cmd = max(max_cmd, *(abs(t.rudder[0, 0]) for t in policy.last_terms.values()))
        obs, _, term, _, _ = e.step(act)
        assert not any(term.values())
        zs.append(e.state()[:18].reshape(3, 6)[:, Z])
    zs = np.array(zs)
    assert len(zs) == 6000  # 300 s
    assert np.abs(zs[-1] - 20.0).max() < 0.2
    assert max_cmd <= LIMIT  # the autopilot never asks for more than the fin gives
    assert zs.max() < 21.0  # overshoot below 1 m


def test_policy_in_the_env_equals_the_controller_in_simulate():
    e = parallel_env(preset="paper", dtype="float64")  # compared with simulate exactly
    policy = PIDPolicy.from_env(e)
    obs, _ = e.reset(seed=0)
    x0 = e.state()[:18].reshape(3, 6)
    tr = simulate(
        PIDController(LIMIT, model=PAPER_AUV.pitch_model()), figure1(), coefficients(PAPER_AUV),
        x0, DepthSchedule.constant(20.0), dt=0.05, substeps=2, n_steps=400,
    )
    for k in range(400):
        obs, *_ = e.step(policy.act(obs))
        s = e.state()
        np.testing.assert_allclose(s[:18].reshape(3, 6), tr.x[k + 1], rtol=0, atol=1e-9)
        np.testing.assert_allclose(s[18:21], tr.rudder[k], rtol=0, atol=1e-9)


def test_runs_without_message_channel_and_batched_on_the_vector_env():
    import gymnasium as gym

    import auv_coord_env  # noqa: F401

    venv = gym.make_vec("auv_coord_env/FleetDepthControl-v0", num_envs=2,
                        vectorization_mode="vector_entry_point",
                        initial_depth_range=[5.0, 15.0], episode_steps=200)
    policy = make_policy("pid", venv)
    n, d = 3, policy.layout.obs_dim
    obs, _ = venv.reset(seed=1)
    for _ in range(199):
        act = policy(obs.reshape(2, n, d))
        assert act.shape == (2, n, 1)
        obs, _, term, _, _ = venv.step(act[..., 0])
        assert not term.any()
    venv.close()


# ------------------------------------------------------------ anti-windup
def test_anti_windup_bounds_and_freezes_the_integrator():
    g = PIDGains(k_i=0.05, integral_zone=1.0, integral_limit=0.1)
    c = _controller(**g.__dict__)
    own, inbox = _single(z=20.5)  # inside the zone, not saturated
    for _ in range(2000):  # 100 s of a held 0.5 m error
        c.compute(own, inbox, 0.05)
    assert c.integral[0, 0] == pytest.approx(g.integral_limit)  # clamped, not 2.5 m/s
    # outside the integration zone nothing accumulates
    c = _controller(**g.__dict__)
    far = _single(z=25.0)
    for _ in range(100):
        c.compute(*far, 0.05)
    assert c.integral[0, 0] == 0.0
    # with the rudder saturated in the direction integration would push, it is frozen
    # (integrating z_tilde > 0 raises theta_c and so lowers the rudder)
    c = _controller(**g.__dict__)
    own, inbox = _single(z=20.5, theta=-0.5)  # deep, nose far too low: delta << -limit
    assert c.compute(own, inbox, 0.05).rudder[0, 0] < -LIMIT
    own, inbox = _single(z=19.5, theta=0.5)  # shallow, nose far too high: delta >> limit
    assert c.compute(own, inbox, 0.05).rudder[0, 0] > LIMIT
    assert c.integral[0, 0] == 0.0
    # ... but not in the direction that unwinds it
    c = _controller(**g.__dict__)
    own, inbox = _single(z=19.5, theta=-0.5)  # shallow, rudder at -limit: I may fall
    assert c.compute(own, inbox, 0.05).rudder[0, 0] < -LIMIT
    assert c.integral[0, 0] < 0.0


# -------------------------------------------------------------- validation
@pytest.mark.parametrize(
    ("field", "value"),
    [("k_p", 0.0), ("k_p", -1.0), ("k_i", -0.1), ("k_theta", math.nan), ("k_q", 0.0),
     ("phi_z", math.inf), ("integral_zone", 0.0), ("integral_limit", -1.0),
     ("max_path_angle", 2.0), ("max_path_angle", 0.0)],
)
def test_bad_gains_raise_naming_the_parameter(field, value):
    with pytest.raises(ValueError, match=field):
        PIDGains(**{field: value})


def test_bad_types_and_unknown_keywords_raise():
    with pytest.raises(TypeError, match="k_p"):
        PIDGains(k_p="fast")
    with pytest.raises(TypeError, match="k_d"):
        PIDGains(k_d=1.0)
    with pytest.raises(TypeError, match="pid"):
        PIDPolicy.from_env(parallel_env(), pid={"k_p": 1.0})
    with pytest.raises(TypeError, match="k_p"):
        PIDPolicy.from_env(parallel_env(), k_p=1.0)  # gains go in pid=PIDGains(...)
    with pytest.raises(ValueError, match="rudder_limit"):
        PIDController(0.0)
    with pytest.raises(TypeError, match="gains"):
        PIDController(LIMIT, gains=DepthLoopGains())
    with pytest.raises(RuntimeError, match="reset"):
        PIDController(LIMIT).compute(*_single(z=10.0), 0.05)


# ------------------------------------- the outer loop is the SMC's outer loop
def test_outer_loop_helpers_match_the_smc():
    rng = np.random.default_rng(3)
    shape, k = (4, 3), 2
    own = OwnMeasurements(
        u=rng.uniform(1, 7, shape), w=rng.normal(0, 0.3, shape), q=rng.normal(0, 0.1, shape),
        z=rng.uniform(0, 40, shape), theta=rng.normal(0, 0.2, shape),
    )
    inbox = Inbox(
        leader_weight=rng.uniform(0, 1, shape), leader_depth=rng.uniform(0, 40, shape),
        leader_depth_rate=rng.normal(0, 0.5, shape), weight=rng.uniform(0, 1, shape + (k,)),
        valid=np.ones(shape + (k,), bool), age=np.zeros(shape + (k,)),
        depth=rng.uniform(0, 40, shape + (k,)), depth_rate=rng.normal(0, 1, shape + (k,)),
        pitch=rng.normal(0, 0.2, shape + (k,)), pitch_rate=rng.normal(0, 0.1, shape + (k,)),
        message=rng.uniform(-0.1, 0.1, shape + (k, 2)),
    )
    g = DepthLoopGains()
    smc = SlidingModeController(PAPER_AUV.pitch_model(), depth=g)
    smc.reset(shape)
    terms = smc.compute(own, inbox, 0.05)
    z_ref, z_ref_rate = coordinated_depth_reference(inbox)
    z_tilde = own.z - z_ref
    rate = z_ref_rate - g.lambda_z * g.phi_z * np.clip(z_tilde / g.phi_z, -1.0, 1.0)
    theta_c, guard = pitch_command(rate, own.u, own.w, g.max_path_angle)
    np.testing.assert_array_equal(z_tilde, terms.depth_error)
    np.testing.assert_array_equal(theta_c, terms.theta_f)
    assert set(np.unique(guard)) <= {-1.0, 0.0, 1.0} and np.any(guard != 0)
    # and the PID with k_p = lambda_z and no integral commands the same pitch
    pid = PIDController(LIMIT, gains=PIDGains(k_p=g.lambda_z, k_i=0.0))
    pid.reset(shape)
    np.testing.assert_array_equal(pid.compute(own, inbox, 0.05).theta_f, terms.theta_f)


# ------------------------------------------------------------------ tuning
def test_tune_pid_smoke():
    cfg = EnvConfig.from_kwargs(preset="paper", episode_duration=5.0)
    res = tune_pid({"k_p": (0.1, 0.2), "k_theta": (1.0,)}, config=cfg, final_error_limit=math.inf)
    assert isinstance(res, TuningResult) and len(res.rows) == 2
    assert [r["k_p"] for r in res.rows] == [0.1, 0.2]
    assert all(r["feasible"] == (r["max_command_deg"] <= 15.0) for r in res.rows)
    feasible = [r for r in res.rows if r["feasible"]]
    if feasible:
        best = min(feasible, key=lambda r: r["depth_iae_m_s"])
        assert res.best.k_p == best["k_p"] and res.best.k_theta == 1.0
    # the batched evaluation is the policy in the env: same IAE as one world alone
    alone = evaluate_pid([res.best or PIDGains(k_p=0.1, k_theta=1.0)], config=cfg)[0]
    match = next(r for r in res.rows if r["k_p"] == (res.best.k_p if res.best else 0.1))
    assert alone["depth_iae_m_s"] == match["depth_iae_m_s"]
    with pytest.raises(TypeError, match="k_d"):
        tune_pid({"k_d": (1.0,)}, config=cfg)


@pytest.mark.slow
def test_default_gains_are_the_tuning_result():
    # the full documented procedure (240 candidates, minutes): `pytest -m slow`
    res = tune_pid()
    assert res.best == PIDGains()
