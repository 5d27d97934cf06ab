"""The learned policy's reference-filter memory (``auv_coord_env.rl.reference_memory``):
its maps, DAgger with it (``rl.dagger --student-memory reference_filter``) and the
recurrent :class:`~auv_coord_env.rl.policy.LearnedPolicy` that carries it."""

from __future__ import annotations

import numpy as np
import pytest

from auv_coord_env.control.smc import critically_damped_step
from auv_coord_env.envs.config import EnvConfig
from auv_coord_env.envs.core import FleetCore
from auv_coord_env.rl.reference_memory import FEATURE_SCALE, KIND, ReferenceMemory
from baselines.smooth import make_teacher

FLEET_OBS = {"n_slots": 3, "message_dim": 0, "observation_memory": "integral"}


@pytest.mark.parametrize("name, value", [
    ("dt", 0.0), ("theta_scale", -1.0), ("omega_min", float("nan")), ("omega_max", True)])
def test_constants_reject_bad_values_by_name(name, value):
    kw = {"dt": 0.05, name: value}
    with pytest.raises(ValueError, match=f"policy_memory.{name}"):
        ReferenceMemory(**kw)


def test_bandwidth_range_must_be_ordered_and_dict_keys_known():
    with pytest.raises(ValueError, match="omega_min < omega_max"):
        ReferenceMemory(dt=0.05, omega_min=2.0, omega_max=1.0)
    mem = ReferenceMemory(dt=0.05)
    assert ReferenceMemory.from_dict(mem.to_dict()) == mem
    with pytest.raises(TypeError, match=r"unknown key\(s\) \['gain'\]"):
        ReferenceMemory.from_dict({**mem.to_dict(), "gain": 1.0})
    with pytest.raises(ValueError, match=f"kind {KIND!r}"):
        ReferenceMemory.from_dict({"kind": "gru", "dt": 0.05})


def test_command_encoding_round_trips_and_decoding_clips():
    mem = ReferenceMemory(dt=0.05)
    theta_f = np.array([-0.3, 0.0, 0.2])
    omega = np.array([0.33, 1.0, 1.9])
    back = mem.decode_command(mem.encode_command(theta_f, omega))
    np.testing.assert_allclose(back[0], theta_f, atol=1e-15)
    np.testing.assert_allclose(back[1], omega, atol=1e-15)
    lo = mem.decode_command(np.array([-5.0, -5.0]))
    hi = mem.decode_command(np.array([5.0, 5.0]))
    np.testing.assert_allclose(lo, (-mem.theta_scale, mem.omega_min), rtol=1e-14)
    np.testing.assert_allclose(hi, (mem.theta_scale, mem.omega_max), rtol=1e-14)


def test_step_is_the_exact_filter_26():
    mem = ReferenceMemory(dt=0.05)
    state = np.array([[0.1, -0.02], [0.0, 0.0]])
    new = mem.step(state, np.array([0.3, -0.1]), np.array([0.33, 1.0]))
    for i, om in enumerate((0.33, 1.0)):
        th, rate = critically_damped_step(state[i, 0], state[i, 1], [0.3, -0.1][i], om, 0.05)
        np.testing.assert_allclose(new[i], [th, rate], rtol=0, atol=1e-15)
    np.testing.assert_allclose(mem.features(new), new * FEATURE_SCALE)


def test_a_perfect_student_with_the_memory_flies_as_the_teacher():
    """The DAgger labels are consistent: a 'student' that outputs the teacher's labels at
    the memory's state (the teacher's filter set to the memory, as ``rl.dagger`` does;
    the command encoded and decoded) and steps the memory with them flies the
    teacher's trajectory.  So the memory holds everything the teacher's action needs
    beyond the observation (and the teacher's depth integral)."""
    cfg = EnvConfig.from_kwargs(preset="paper", **FLEET_OBS)
    mem = ReferenceMemory(dt=cfg.control_dt)
    runs = []
    for mode in ("teacher", "memory", "frozen memory"):
        slaved = mode != "teacher"
        core = FleetCore(cfg, n_worlds=2)
        teacher = make_teacher(core)
        teacher.reset()
        res = core.reset(np.random.default_rng(0))
        state = mem.initial_state(res.obs.shape[:-1])
        actions = []
        for _ in range(600):
            ctrl = teacher.batch_controller
            if slaved and ctrl is not None:
                ctrl.state.theta_d = state[..., 0].copy()
                ctrl.state.theta_d_rate = state[..., 1].copy()
            a = teacher(res.obs)[..., :1]
            if mode == "memory":
                cmd = mem.encode_command(*teacher.batch_controller.last_filter_command())
                state = mem.step(state, *mem.decode_command(cmd))
            actions.append(a[..., 0].copy())
            res = core.step(a)
        runs.append(np.array(actions))
    assert np.abs(runs[0]).max() > 0.01  # the transient moves the rudder
    np.testing.assert_allclose(runs[1], runs[0], rtol=0, atol=1e-9)
    # the check can fail: a memory that is not stepped gives another flight
    assert np.abs(runs[2] - runs[0]).max() > 1e-3


def _tiny(**kw):
    from auv_coord_env.rl.dagger import DaggerSettings

    return DaggerSettings(**{"iterations": 2, "configs_per_iter": 1, "worlds": 2,
                             "episode_duration": 2.0, "epochs": 1, "polish_epochs": 0,
                             "subsample": 4, "randomise": False, "teacher": "smooth",
                             "student_memory": KIND, **kw})


def test_dagger_memory_needs_the_smooth_teacher_and_no_features_hook():
    pytest.importorskip("torch")
    pytest.importorskip("stable_baselines3")
    from auv_coord_env.rl.dagger import train_dagger

    with pytest.raises(ValueError, match="student_memory: unknown memory 'gru'"):
        train_dagger(_tiny(student_memory="gru"))
    with pytest.raises(ValueError, match="needs teacher 'smooth'"):
        train_dagger(_tiny(teacher="pid"))
    with pytest.raises(ValueError, match="features: not with student_memory"):
        train_dagger(_tiny(), features=lambda t, o: o[..., :2], extra_dim=2)


def test_dagger_with_the_memory_saves_a_recurrent_learned_policy(tmp_path):
    pytest.importorskip("torch")
    pytest.importorskip("stable_baselines3")
    import yaml

    from auv_coord_env.rl.dagger import train_dagger
    from auv_coord_env.rl.policy import LearnedPolicy

    train_dagger(_tiny(), tmp_path / "run")
    cfg = yaml.safe_load((tmp_path / "run" / "config.yaml").read_text())
    assert cfg["policy_memory"] == ReferenceMemory(dt=0.05).to_dict()
    pol = LearnedPolicy.load(tmp_path / "run")
    core = FleetCore(EnvConfig.from_kwargs(preset="paper", **FLEET_OBS), n_worlds=2)
    # the env's spaces: the memory's floats are the policy's own
    assert (pol.obs_dim, pol.act_dim) == (core.obs_dim, 1)
    assert pol.model.observation_space.shape == (core.obs_dim + 2,)
    assert pol.model.action_space.shape == (3,)
    obs = core.reset(np.random.default_rng(1)).obs
    pol.reset()
    first = pol(obs)
    assert first.shape == (2, core.n_vehicles, 1)
    state = pol._state.copy()
    second = pol(obs)  # the same observation, another memory state
    assert np.abs(state).max() > 0 and np.abs(second - first).max() > 0
    pol.reset()
    np.testing.assert_array_equal(pol(obs), first)
    with pytest.raises(ValueError, match="call reset"):
        pol(obs[:1])
    # the network's input is the observation and the scaled state, as in training
    pol.reset()
    pol(obs)
    x = np.concatenate([obs, np.zeros(obs.shape[:-1] + (2,))], -1).reshape(-1, core.obs_dim + 2)
    out = np.clip(pol.model.policy.predict(x, deterministic=True)[0], -1, 1)
    cmd = out[:, 1:].reshape(obs.shape[:-1] + (2,))
    want = pol.memory.step(np.zeros(state.shape), *pol.memory.decode_command(cmd))
    np.testing.assert_allclose(pol._state, want, rtol=0, atol=1e-6)


def test_the_benchmark_refuses_the_memory_at_another_control_period(tmp_path):
    pytest.importorskip("torch")
    pytest.importorskip("stable_baselines3")
    from auv_coord_env.experiments.benchmark import (
        NotApplicable,
        resolve_policy,
        resolve_scenario,
    )
    from auv_coord_env.rl.dagger import train_dagger

    train_dagger(_tiny(), tmp_path / "run")
    spec = resolve_policy(f"ppo:{tmp_path / 'run'}")
    scenario = resolve_scenario("paper")
    cfg = spec.config_for(scenario.config)
    spec.bind(FleetCore(cfg, n_worlds=1), scenario)  # same period: flies
    other = FleetCore(cfg.replace(control_dt=0.1), n_worlds=1)
    with pytest.raises(NotApplicable, match="memory steps every 0.05 s"):
        spec.bind(other, scenario)
