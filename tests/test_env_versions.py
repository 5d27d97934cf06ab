"""Env versions, dtypes and infos (issue 13, points 2 and 4).

v1 (the defaults): float32 observation/action spaces, flat numeric infos, no TimeLimit;
v0 (still registered, unchanged): float64 spaces, the nested infos, a TimeLimit of 6000
steps.  The physics is float64 in both.
"""

from __future__ import annotations

import warnings
from numbers import Number

import gymnasium as gym
import numpy as np
import pytest

import auv_coord_env
from auv_coord_env.dynamics.plant import Z
from auv_coord_env.envs.infos import TERMINATION_CODES
from auv_coord_env.envs.task import TERMINATION_REASONS, Termination
from auv_coord_env.envs.vector_env import FleetVectorEnv
from auv_coord_env.registration import V0_KWARGS

V1 = ("auv_coord_env/DepthControl-v1", "auv_coord_env/FleetDepthControl-v1")
V0 = ("auv_coord_env/DepthControl-v0", "auv_coord_env/FleetDepthControl-v0")
pytestmark = pytest.mark.filterwarnings("ignore:.*out of date.*")


def _flat_numeric(info: dict) -> bool:
    """Every value a number, a bool or a numeric/bool ndarray (what TorchRL can stack)."""
    return all(isinstance(v, (Number, np.bool_, bool)) or
               (isinstance(v, np.ndarray) and v.dtype.kind in "biuf") for v in info.values())


def test_termination_code_table() -> None:
    assert TERMINATION_CODES == {0: None, 1: "max_pitch", 2: "max_depth", 3: "surface",
                                 4: "non_finite"}
    assert all(TERMINATION_CODES[int(c)] == TERMINATION_REASONS[int(c)] for c in Termination)


@pytest.mark.parametrize("env_id", V1)
def test_v1_ids_are_float32_with_flat_infos(env_id: str) -> None:
    e = gym.make(env_id, episode_steps=20)
    assert e.spec.max_episode_steps is None
    assert e.observation_space.dtype == e.action_space.dtype == np.float32
    obs, info = e.reset(seed=0)
    assert obs.dtype == np.float32 and e.observation_space.contains(obs)
    assert _flat_numeric(info) and info["termination_code"] == 0
    obs, _, _, _, info = e.step(e.action_space.sample())
    assert obs.dtype == np.float32 and e.observation_space.contains(obs)
    assert _flat_numeric(info) and "reward_terms" not in info
    assert {"reward_depth", "reward_pitch", "reward_effort", "reward_termination"} <= set(info)
    assert e.unwrapped.core.x.dtype == np.float64  # the physics stays float64


@pytest.mark.parametrize("env_id", V0)
def test_v0_ids_are_unchanged(env_id: str) -> None:
    e = gym.make(env_id, episode_steps=20)
    assert e.spec.max_episode_steps == 6000
    assert e.observation_space.dtype == e.action_space.dtype == np.float64
    obs, info = e.reset(seed=0)
    assert obs.dtype == np.float64
    assert set(info["reward_terms"]) == {"depth", "pitch", "effort", "termination"}
    assert info["termination_reason"] is None and "termination_code" not in info


def test_v0_and_v1_fly_the_same_physics() -> None:
    """Same seed and actions: the same float64 state; the v1 observation is its float32."""
    new, old = (gym.make(i).unwrapped for i in (V1[1], V0[1]))
    o1, _ = new.reset(seed=3)
    o0, _ = old.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(30):
        a = rng.uniform(-1, 1, 3)
        o1, r1, *_, i1 = new.step(a.astype(np.float32))
        o0, r0, *_, i0 = old.step(a.astype(np.float32))
        np.testing.assert_array_equal(new.core.x, old.core.x)
        np.testing.assert_array_equal(o1, o0.astype(np.float32))
        assert r1 == r0
        np.testing.assert_array_equal(i1["reward_depth"], i0["reward_terms"]["depth"])


def test_parallel_env_infos_flat_by_default_and_rich_on_request() -> None:
    flat = auv_coord_env.parallel_env(link_faults={"loss_probability": 0.2})
    obs, infos = flat.reset(seed=0)
    assert flat.metadata["name"] == "auv_coord_v1"
    assert all(o.dtype == np.float32 for o in obs.values())
    assert flat.state().dtype == np.float32
    assert all(_flat_numeric(i) for i in infos.values())
    assert {"disconnected", "isolated"} <= set(infos["auv_1"])
    rich = auv_coord_env.parallel_env(rich_infos=True, dtype="float64")
    obs, infos = rich.reset(seed=0)
    assert obs["auv_1"].dtype == np.float64 and rich.action_space("auv_1").dtype == np.float64
    assert infos["auv_1"]["termination_reason"] is None
    assert isinstance(infos["auv_1"]["reward_terms"], dict)
    rich.core.x[0, 1, Z] = -1.0  # vehicle 2 above the surface (z < 0)
    _, _, term, _, infos = rich.step({a: np.zeros(3) for a in rich.agents})
    assert all(term.values()) and infos["auv_1"]["termination_reason"] == "surface"
    flat.core.x[0, 1, Z] = -1.0
    _, _, term, _, infos = flat.step({a: np.zeros(3) for a in flat.agents})
    assert infos["auv_2"]["termination_code"] == Termination.SURFACE


@pytest.mark.parametrize(("kw", "match"), [
    ({"dtype": "float16"}, r"dtype: must be one of \['float32', 'float64'\], got 'float16'"),
    ({"dtype": "nope"}, r"dtype: must be one of"),
    ({"rich_infos": "yes"}, r"rich_infos: must be True or False"),
])
def test_bad_dtype_and_rich_infos_are_named(kw: dict, match: str) -> None:
    with pytest.raises((ValueError, TypeError), match=match):
        auv_coord_env.parallel_env(**kw)


def test_dtype_accepts_numpy_types() -> None:
    e = auv_coord_env.parallel_env(dtype=np.float64)
    assert e.config.dtype == "float64"


def test_v0_time_limit_warns_when_it_cuts_the_episode() -> None:
    with pytest.warns(UserWarning, match="TimeLimit of 6000 steps"):
        gym.make(V0[0], episode_duration=400).reset(seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning: v1 has no TimeLimit to cut
        e = gym.make(V1[0], episode_duration=400)
        e.reset(seed=0)
    assert e.unwrapped.config.n_steps == 8000 and e.spec.max_episode_steps is None
    with pytest.warns(UserWarning, match="max_episode_steps=6000 is shorter"):
        gym.make_vec(V0[1], num_envs=2, vectorization_mode="vector_entry_point",
                     episode_duration=400)


def test_vector_reset_takes_a_seed_list() -> None:
    v = FleetVectorEnv(3, initial_depth_range=[5.0, 30.0])
    a, _ = v.reset(seed=[0, 1, 2])
    b, _ = v.reset(seed=[0, 1, 2])
    c, _ = v.reset(seed=[0, 1, 3])
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    d, _ = v.reset(seed=(0, 1, 2))
    np.testing.assert_array_equal(a, d)
    v.reset(seed=[None, None, None])  # leaves the generator as it is
    with pytest.raises(ValueError, match="num_envs = 3 entries, got 2"):
        v.reset(seed=[0, 1])
    with pytest.raises(ValueError, match="integers >= 0"):
        v.reset(seed=[0, -1, 2])
    vec = gym.make_vec(V1[1], num_envs=2, vectorization_mode="vector_entry_point",
                       initial_depth_range=[5.0, 30.0])
    o1, _ = vec.reset(seed=[5, 6])
    o2, _ = vec.reset(seed=[5, 6])
    np.testing.assert_array_equal(o1, o2)


@pytest.mark.parametrize("model", ["ppo_paper", "ppo_paper_faults"])
def test_shipped_models_fly_the_v0_and_v1_envs(model: str) -> None:
    """Both shipped models (trained on auv_coord_v0: float64 observations) load and fly
    the paper episode's first 10 s on the v0 form and on the float32 v1 default."""
    pytest.importorskip("stable_baselines3")
    from auv_coord_env.files import shipped_model
    from auv_coord_env.rl.policy import LearnedPolicy

    pol = LearnedPolicy.load(shipped_model(model))
    finals = []
    for kw in (V0_KWARGS, {}):
        env = auv_coord_env.parallel_env(preset="paper", **kw)
        pol.reset()
        obs, _ = env.reset(seed=0)
        for _ in range(200):
            obs, _, terms, truncs, _ = env.step(pol.act(obs))
            assert not any(terms.values()) and not any(truncs.values())
        finals.append(env.core.x[0].copy())
    # float32 observations change the actions only by rounding: the same flight
    np.testing.assert_allclose(finals[0], finals[1], rtol=0, atol=1e-2)
