"""The PettingZoo env: API tests, seeding, pickling, observation isolation, core equivalence."""

from __future__ import annotations

import pickle
import warnings

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test, render_test

from auv_coord_env.control.smc import AdaptiveSlidingModeController, SlidingModeController
from auv_coord_env.dynamics import PAPER_AUV, coefficients
from auv_coord_env.dynamics.plant import THETA, Z
from auv_coord_env.envs.infos import TERMINATION_CODES
from auv_coord_env.envs.pettingzoo_env import AUVCoordParallelEnv, env, parallel_env
from auv_coord_env.graph import figure1
from auv_coord_env.sim import DepthSchedule, simulate

pytestmark = pytest.mark.filterwarnings(
    "ignore:.*(infinity|recommend|should).*:UserWarning"
)


def _random_actions(e, rng):
    return {a: rng.uniform(-1, 1, size=e.action_space(a).shape) for a in e.agents}


def _assert_same(o1, o2):
    assert o1.keys() == o2.keys()
    for k in o1:
        np.testing.assert_array_equal(o1[k], o2[k])


# ------------------------------------------------------------- PettingZoo tests
def test_parallel_api():
    parallel_api_test(parallel_env(episode_steps=40), num_cycles=50)


def test_parallel_seed():
    parallel_seed_test(lambda: parallel_env(preset="chain5", episode_steps=30), num_cycles=30)


def test_aec_api():
    api_test(env(episode_steps=25), num_cycles=30)


def test_render_modes():
    def env_fn(render_mode=None):
        return env(render_mode=render_mode, episode_steps=20)

    frames = []
    render_test(env_fn, custom_tests={"rgb_array": lambda f: frames.append(f) or True})
    assert frames and all(f.shape == frames[0].shape and f.ndim == 3 for f in frames)
    assert len({f.tobytes() for f in frames}) > 1  # the picture changes as the fleet moves


# ---------------------------------------------------------------- structure
def test_agents_spaces_and_state():
    e = parallel_env()
    assert e.possible_agents == ["auv_1", "auv_2", "auv_3"]
    assert e.metadata["name"] == "auv_coord_v1"
    assert e.observation_space("auv_2") is e.observation_space("auv_2")
    assert e.action_space("auv_2") is e.action_space("auv_2")
    assert e.observation_space("auv_1") is not e.observation_space("auv_2")
    assert e.observation_space("auv_1").shape == (e.layout.obs_dim,) == (27,)
    assert e.action_space("auv_1").shape == (3,)
    obs, infos = e.reset(seed=0)
    assert all(e.observation_space(a).contains(obs[a]) for a in e.agents)
    assert obs["auv_1"].dtype == np.float32  # the spaces' default; the physics is float64
    assert e.action_space("auv_1").dtype == e.state_space.dtype == np.float32
    assert set(infos["auv_1"]) == {"t", "z_tilde", "pitch_error", "reward_depth",
                                   "reward_pitch", "reward_effort", "reward_termination",
                                   "termination_code"}
    assert infos["auv_1"]["z_tilde"] == -10.0  # 10 m vs z_d = 20 m
    assert infos["auv_3"]["z_tilde"] == pytest.approx(8.0 - (10.0 + 12.0) / 2)
    s = e.state()
    assert s.shape == e.state_space.shape == (3 * (6 + 1 + 2) + 3,)
    assert e.state_space.contains(s)
    assert s[-3] == 20.0 and s[-1] == 0.0
    assert parallel_env(message_dim=0).action_space("auv_1").shape == (1,)


def test_unknown_config_key_raises_type_error():
    with pytest.raises(TypeError, match="n_vehicle"):
        parallel_env(n_vehicle=3)
    with pytest.raises(TypeError, match="bogus"):
        env(bogus=True)


def test_bad_actions_raise_value_error_naming_the_agent():
    e = parallel_env()
    e.reset(seed=0)
    good = {a: np.zeros(3) for a in e.agents}
    with pytest.raises(ValueError, match="auv_2.*shape"):
        e.step({**good, "auv_2": np.zeros(2)})
    with pytest.raises(ValueError, match="auv_3.*finite"):
        e.step({**good, "auv_3": np.array([0.0, np.nan, 0.0])})
    with pytest.raises(ValueError, match="auv_1.*finite"):
        e.step({**good, "auv_1": np.array([np.inf, 0.0, 0.0])})
    with pytest.raises(ValueError, match="auv_2"):
        e.step({"auv_1": good["auv_1"], "auv_3": good["auv_3"]})
    with pytest.raises(ValueError, match="auv_9"):
        e.step({**good, "auv_9": np.zeros(3)})
    with pytest.raises(ValueError, match="auv_1"):
        e.step({**good, "auv_1": "left"})
    # nothing was applied by the failed calls
    assert e.core.steps[0] == 0
    e.step(good)
    assert e.core.steps[0] == 1


def test_out_of_range_actions_are_clipped():
    a, b = parallel_env(), parallel_env()
    a.reset(seed=0)
    b.reset(seed=0)
    a.step({ag: np.array([5.0, 3.0, -7.0]) for ag in a.agents})
    b.step({ag: np.array([1.0, 1.0, -1.0]) for ag in b.agents})
    np.testing.assert_array_equal(a.core.x, b.core.x)
    np.testing.assert_array_equal(a.core.message, b.core.message)
    np.testing.assert_allclose(a.core.rudder, PAPER_AUV.rudder_limit)


# ------------------------------------------------------------------ seeding
def test_seeded_rollouts_are_identical_with_random_initial_depths():
    e1, e2 = parallel_env(preset="chain5"), parallel_env(preset="chain5")
    o1, i1 = e1.reset(seed=123)
    o2, i2 = e2.reset(seed=123)
    _assert_same(o1, o2)
    assert i1 == i2
    depths = e1.core.x[0, :, Z].copy()  # the state buffer advances in place
    assert np.all((depths >= 5.0) & (depths < 15.0)) and np.unique(depths).size == 5
    r1, r2 = np.random.default_rng(0), np.random.default_rng(0)
    for _ in range(30):
        out1 = e1.step(_random_actions(e1, r1))
        out2 = e2.step(_random_actions(e2, r2))
        _assert_same(out1[0], out2[0])
        assert out1[1:] == out2[1:]
    # re-seeding repeats the draw; no seed continues the stream
    e1.reset(seed=123)
    np.testing.assert_array_equal(e1.core.x[0, :, Z], depths)
    e1.reset()
    assert not np.array_equal(e1.core.x[0, :, Z], depths)


def test_pickle_round_trip_continues_identically():
    e = parallel_env(preset="chain5", render_mode="rgb_array")
    e.reset(seed=5)
    rng = np.random.default_rng(1)
    for _ in range(5):
        e.step(_random_actions(e, rng))
    e.render()  # the renderer does not travel
    clone = pickle.loads(pickle.dumps(e))
    for _ in range(10):
        acts = _random_actions(e, rng)
        out1, out2 = e.step(acts), clone.step(acts)
        _assert_same(out1[0], out2[0])
        assert out1[1:] == out2[1:]
    assert clone.render().shape == e.render().shape
    # the generator travels too: the next random reset draws the same depths
    e.reset()
    clone.reset()
    np.testing.assert_array_equal(e.core.x, clone.core.x)


# ------------------------------------------------------ observation isolation
def test_observation_isolation_on_a_chain():
    """On chain(3), auv_1 hears only v0 and auv_2 only vehicle 1: changing vehicle 3
    (its state, its rudder, its messages) changes nothing they observe."""
    kw = {"graph": "chain", "desired_depth": [[0.0, 10.0], [100.0, 30.0]]}
    e1 = parallel_env(initial_depths=[10.0, 12.0, 8.0], **kw)
    e2 = parallel_env(initial_depths=[10.0, 12.0, 30.0], **kw)
    o1, _ = e1.reset(seed=0)
    o2, _ = e2.reset(seed=0)
    rng = np.random.default_rng(2)
    for _ in range(20):
        for a in ("auv_1", "auv_2"):
            np.testing.assert_array_equal(o1[a], o2[a])
        acts = _random_actions(e1, rng)
        o1, *_ = e1.step(acts)
        o2, *_ = e2.step({**acts, "auv_3": rng.uniform(-1, 1, size=3)})
    assert not np.array_equal(o1["auv_3"], o2["auv_3"])
    lay = e1.layout
    # only auv_1 is connected to v0: the others see neither z_d nor its rate
    assert o1["auv_1"][lay.LEADER_CONNECTED] == 1.0
    assert o1["auv_1"][lay.DESIRED_DEPTH] == pytest.approx(10.0 + 0.2 * 1.0)
    assert o1["auv_1"][lay.DESIRED_DEPTH_RATE] == pytest.approx(0.2)
    for a in ("auv_2", "auv_3"):
        assert o1[a][lay.LEADER_CONNECTED] == 0.0 and o1[a][lay.LEADER_WEIGHT] == 0.0
        assert o1[a][lay.DESIRED_DEPTH] == 0.0 and o1[a][lay.DESIRED_DEPTH_RATE] == 0.0
    # auv_3's single slot holds vehicle 2, with vehicle 2's last message
    s = lay.slot_view(o1["auv_3"])
    assert s.shape == (1, 9) and s[0, lay.SLOT_VALID] == 1.0
    assert s[0, lay.SLOT_DEPTH] == np.float32(e1.core.x[0, 1, Z])  # float32 spaces
    np.testing.assert_array_equal(s[0, lay.SLOT_MESSAGE:],
                                  e1.core.message[0, 1].astype(np.float32))


# ---------------------------------------------------------- core equivalence
class _SMCAdapter:
    """Drives the env with a core controller, fed only the decoded observations."""

    def __init__(self, controller, e):
        self.c, self.e = controller, e
        self.limit = e.core.rudder_limit
        controller.reset((1, e.core.n_vehicles))

    def __call__(self, obs):
        agents = self.e.possible_agents
        o = np.stack([obs[a] for a in agents])[None]
        lay = self.e.layout
        terms = self.c.compute(lay.own_measurements(o), lay.inbox(o), self.e.config.control_dt)
        rudder = np.clip(terms.rudder, -self.limit, self.limit) / self.limit
        msg = self.c.message()
        return {a: np.concatenate([rudder[0, i:i + 1], msg[0, i]]) for i, a in enumerate(agents)}


@pytest.mark.parametrize("controller_cls", [SlidingModeController, AdaptiveSlidingModeController])
def test_env_driven_by_core_controller_equals_simulate(controller_cls):
    n_steps = 300
    e = parallel_env(preset="paper", dtype="float64")  # the controller sees the exact state
    obs, _ = e.reset(seed=0)
    x0 = e.core.x[0].copy()
    traj = simulate(
        controller_cls(PAPER_AUV.pitch_model()), figure1(), coefficients(PAPER_AUV), x0,
        DepthSchedule.constant(20.0), dt=0.05, substeps=2, n_steps=n_steps,
    )
    policy = _SMCAdapter(controller_cls(PAPER_AUV.pitch_model()), e)
    for k in range(n_steps):
        np.testing.assert_allclose(e.core.x[0], traj.x[k], rtol=0, atol=1e-9)
        obs, _, term, trunc, infos = e.step(policy(obs))
        assert not any(term.values()) and not any(trunc.values())
        np.testing.assert_allclose(e.core.rudder[0], traj.rudder[k], rtol=0, atol=1e-9)
        np.testing.assert_allclose([infos[a]["z_tilde"] for a in e.agents],
                                   traj.depth_error[k + 1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(e.core.x[0], traj.x[n_steps], rtol=0, atol=1e-9)
    # it really flew: the fleet moved towards 20 m and pitched
    assert np.abs(traj.x[:, :, THETA]).max() > 0.01


# ----------------------------------------------------------- reward, endings
def test_reward_terms_and_team_mixing():
    e = parallel_env(team_reward=0.0)
    m = parallel_env(team_reward=0.5)
    e.reset(seed=0)
    m.reset(seed=0)
    acts = {a: np.array([0.5, 0.0, 0.0]) for a in e.agents}
    _, r, _, _, info = e.step(acts)
    _, rm, _, _, _ = m.step(acts)
    w = e.config.reward_weights
    for a in e.agents:
        terms = {k: info[a][f"reward_{k}"] for k in ("depth", "pitch", "effort", "termination")}
        assert "reward_team_depth" not in info[a]  # the extra terms are off by default
        assert sum(terms.values()) == pytest.approx(r[a])
        assert terms["effort"] == pytest.approx(-w.effort * 0.25)
        assert -(w.depth + w.pitch + w.effort) <= r[a] <= 0.0
    # with the extra terms on, the infos report them and the six terms sum to the reward
    x = parallel_env(reward_weights={"team_depth": 0.5, "rudder_rate": 0.25})
    x.reset(seed=0)
    _, rx, _, _, ix = x.step(acts)
    for a in x.agents:
        six = [ix[a][f"reward_{k}"] for k in ("depth", "pitch", "effort", "termination",
                                               "team_depth", "rudder_rate")]
        assert ix[a]["reward_team_depth"] < 0.0 and ix[a]["reward_rudder_rate"] < 0.0
        assert sum(six) == pytest.approx(rx[a])
    z1 = info["auv_1"]["z_tilde"]
    y = (z1 / e.config.depth_error_scale) ** 2
    assert info["auv_1"]["reward_depth"] == pytest.approx(-w.depth * y / (1 + y))
    mean = np.mean(list(r.values()))
    for a in e.agents:
        assert rm[a] == pytest.approx(0.5 * r[a] + 0.5 * mean)


@pytest.mark.parametrize(
    ("poke", "reason"),
    [
        (lambda x: x.__setitem__((0, 1, Z), -0.5), "surface"),
        (lambda x: x.__setitem__((0, 2, Z), 150.0), "max_depth"),
        (lambda x: x.__setitem__((0, 0, THETA), 1.2), "max_pitch"),
        (lambda x: x.__setitem__((0, 0, 1), np.nan), "non_finite"),
    ],
)
def test_termination_reasons(poke, reason):
    e = parallel_env()
    e.reset(seed=0)
    poke(e.core.x)
    obs, rew, term, trunc, infos = e.step({a: np.zeros(3) for a in e.agents})
    assert all(term.values()) and not any(trunc.values())
    assert e.agents == []
    w = e.config.reward_weights
    for a in e.possible_agents:
        assert TERMINATION_CODES[infos[a]["termination_code"]] == reason
        assert infos[a]["reward_termination"] == -w.termination
        assert np.isfinite(rew[a])
        assert e.observation_space(a).contains(obs[a])  # even after a NaN state
    with pytest.raises(RuntimeError, match="reset"):
        e.step({a: np.zeros(3) for a in e.possible_agents})


def test_truncation_at_episode_length():
    e = parallel_env(episode_steps=4)
    e.reset(seed=0)
    for k in range(4):
        _, _, term, trunc, infos = e.step({a: np.zeros(3) for a in e.agents})
        assert not any(term.values())
        assert all(trunc.values()) == (k == 3)
    assert infos["auv_1"]["t"] == pytest.approx(0.2)
    assert infos["auv_1"]["termination_code"] == 0
    assert e.agents == []
    e.reset()
    assert e.agents == e.possible_agents


def test_aec_env_matches_parallel_env():
    aec, par = env(preset="chain5"), parallel_env(preset="chain5")
    aec.reset(seed=9)
    obs, _ = par.reset(seed=9)
    rng = np.random.default_rng(0)
    for _ in range(5):
        acts = _random_actions(par, rng)
        for agent in aec.agent_iter(len(aec.agents)):
            np.testing.assert_array_equal(aec.observe(agent), obs[agent])
            aec.step(acts[agent])
        obs, *_ = par.step(acts)
    np.testing.assert_array_equal(aec.unwrapped.core.x, par.core.x)


def test_class_accepts_an_envconfig_and_human_mode_is_headless_safe():
    from auv_coord_env.envs.config import EnvConfig

    cfg = EnvConfig.from_kwargs(preset="chain5")
    e = AUVCoordParallelEnv(config=cfg, episode_steps=3)
    assert e.config.n_steps == 3 and e.config.n_vehicles == 5
    h = parallel_env(render_mode="human", episode_steps=2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "cannot show" warning on a headless backend
        h.reset(seed=0)
        assert h.render() is None
    h.close()


def test_missing_envs_extra_gives_an_install_hint(monkeypatch):
    import sys

    import auv_coord_env
    import auv_coord_env.envs

    monkeypatch.delitem(sys.modules, "auv_coord_env.envs.pettingzoo_env", raising=False)
    monkeypatch.delattr(auv_coord_env.envs, "pettingzoo_env", raising=False)
    monkeypatch.setitem(sys.modules, "pettingzoo", None)  # import of it raises ImportError
    with pytest.raises(ImportError, match=r"need the 'envs' extra .*pip install"):
        auv_coord_env.parallel_env(preset="paper")
