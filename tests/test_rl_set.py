"""The permutation-invariant slot-set features extractor (``auv_coord_env.rl.set_encoder``)."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO  # noqa: E402

from auv_coord_env.envs.config import EnvConfig  # noqa: E402
from auv_coord_env.envs.core import FleetCore  # noqa: E402
from auv_coord_env.rl.set_encoder import SlotSetExtractor  # noqa: E402
from auv_coord_env.rl.vec_env import SharedPolicyVecEnv  # noqa: E402

K = 3
# a 7-vehicle graph with cycles where several vehicles hear 2-3 followers
CYCLIC = {"preset": "random_tree", "seed": 4, "extra_edges": 6}


def _obs(**kw):
    cfg = EnvConfig.from_kwargs(n_slots=K, message_dim=0, observation_memory="integral",
                                initial_depth_range=[5.0, 35.0], **kw)
    core = FleetCore(cfg, n_worlds=2, backend="numpy")
    core.reset(np.random.default_rng(0))
    for _ in range(5):
        res = core.step(np.random.default_rng(1).uniform(-1, 1, (2, core.n_vehicles, 1)))
    return core.layout, res.obs.reshape(-1, core.layout.obs_dim)


def _extractor(layout, seed=0):
    import gymnasium as gym
    torch.manual_seed(seed)
    space = gym.spaces.Box(-np.inf, np.inf, (layout.obs_dim,), dtype=np.float64)
    return SlotSetExtractor(space, **SlotSetExtractor.kwargs_for(layout)
                            ["features_extractor_kwargs"]).double()


def test_features_are_invariant_to_the_order_of_the_slots():
    layout, obs = _obs(n_vehicles=7, graph=CYCLIC)
    n_valid = layout.slot_view(obs)[..., layout.SLOT_VALID].sum(axis=-1)
    assert n_valid.max() >= 2  # the test permutes real neighbours, not only padding
    ext = _extractor(layout)
    base = ext(torch.as_tensor(obs)).detach().numpy()
    rng = np.random.default_rng(0)
    for _ in range(5):
        perm = rng.permutation(K)
        shuffled = obs.copy()
        slots = layout.slot_view(shuffled)  # a view
        slots[...] = slots[:, perm]
        assert not np.array_equal(shuffled, obs)
        out = ext(torch.as_tensor(shuffled)).detach().numpy()
        np.testing.assert_allclose(out, base, atol=1e-12)


def test_padding_slots_contribute_nothing_and_the_code_depends_on_the_neighbours():
    layout, obs = _obs(n_vehicles=7, graph=CYCLIC)
    ext = _extractor(layout)
    base = ext(torch.as_tensor(obs)).detach().numpy()
    junk = obs.copy()
    s = layout.slot_view(junk)
    pad = s[..., layout.SLOT_VALID] == 0.0
    assert pad.any()
    s[pad, 1:] = 123.0  # garbage behind the mask
    np.testing.assert_allclose(ext(torch.as_tensor(junk)).detach().numpy(), base, atol=1e-12)
    moved = obs.copy()
    s = layout.slot_view(moved)
    s[~pad, layout.SLOT_DEPTH] += 1.0  # a real neighbour's depth matters
    assert not np.allclose(ext(torch.as_tensor(moved)).detach().numpy(), base)


def test_wrong_observation_size_is_rejected():
    import gymnasium as gym
    with pytest.raises(ValueError, match="observation_space: expected shape"):
        SlotSetExtractor(gym.spaces.Box(-1, 1, (12,)), n_slots=K, message_dim=0)


def test_a_policy_built_on_one_graph_runs_unchanged_on_another_n(tmp_path):
    common = {"n_slots": K, "message_dim": 0, "observation_memory": "integral",
              "initial_depth_range": [5.0, 35.0], "episode_steps": 40}
    train_env = SharedPolicyVecEnv(2, preset="paper", **common)  # N = 3, in-degree 1
    model = PPO("MlpPolicy", train_env, n_steps=16, batch_size=48, n_epochs=1, seed=0,
                policy_kwargs=SlotSetExtractor.kwargs_for(train_env.layout), device="cpu")
    model.learn(total_timesteps=96)
    model.save(tmp_path / "m.zip")
    other = SharedPolicyVecEnv(1, n_vehicles=7, graph=CYCLIC, **common)  # N = 7, cycles
    assert other.observation_space == train_env.observation_space
    loaded = PPO.load(tmp_path / "m.zip", device="cpu")
    obs = other.reset()
    for _ in range(45):  # through an episode end
        a1, _ = model.predict(obs, deterministic=True)
        a2, _ = loaded.predict(obs, deterministic=True)
        np.testing.assert_array_equal(a1, a2)
        assert a1.shape == (7, 1) and np.isfinite(a1).all()
        obs, _, _, _ = other.step(a1)
