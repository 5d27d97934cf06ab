"""Faults in the environments: delay, loss, switching, disconnection, noise, mismatch, seeding."""

from __future__ import annotations

import numpy as np
import pytest

from auv_coord_env.dynamics import PAPER_AUV
from auv_coord_env.dynamics.plant import Z
from auv_coord_env.envs.config import EnvConfig
from auv_coord_env.envs.core import FleetCore
from auv_coord_env.envs.pettingzoo_env import parallel_env as _parallel_env
from auv_coord_env.envs.task import TERMINATION_REASONS
from auv_coord_env.faults.disturbances import Disturbances
from auv_coord_env.faults.mismatch import ModelMismatch
from auv_coord_env.faults.network import LinkFaults
from auv_coord_env.faults.topology import Topology
from baselines import make_policy


def parallel_env(**kw):
    """The env with float64 spaces: these tests compare observations with the float64
    state exactly (the float32 default is tested in test_env_versions.py)."""
    return _parallel_env(**{"dtype": "float64", **kw})

pytestmark = pytest.mark.filterwarnings("ignore:.*(infinity|recommend|should).*:UserWarning")

ALL_OFF = {"link_faults": {}, "topology": {}, "disturbances": {}, "model_mismatch": {}}
DT = 0.05


def _run(env, seed, n):
    """(obs, rewards, infos) per step of an episode under the scripted SMC (closed loop)."""
    policy = make_policy("smc", env)
    obs, infos = env.reset(seed=seed)
    out = [(obs, None, infos)]
    for _ in range(n):
        obs, rew, term, trunc, infos = env.step(policy.act(obs))
        out.append((obs, rew, infos))
        if any(term.values()) or any(trunc.values()):
            break
    return out


def _stack(obs, env):
    return np.stack([obs[a] for a in env.possible_agents])


# ------------------------------------------------------------- all faults off
def test_all_off_equals_the_fault_free_env_exactly():
    assert EnvConfig.from_kwargs(**ALL_OFF) == EnvConfig()
    assert EnvConfig.from_kwargs(link_faults=None, disturbances=Disturbances(),
                                 model_mismatch=ModelMismatch(), topology=Topology()) == EnvConfig()
    # max_age / isolation / handshake change nothing without delay, loss or switching
    quiet = {"link_faults": {"max_age": 10.0, "isolation": "zero", "staggered_phases": True}}
    for kw in (ALL_OFF, quiet):
        cfg = EnvConfig.from_kwargs(**kw)
        assert not cfg.faults_enabled
        core = FleetCore(cfg)
        assert core.network is None and core.disturbances is None and core.true_vehicles is None
    ref, off = parallel_env(), parallel_env(**ALL_OFF)
    # a topology "switching" to the same graph forces the general Network path
    same = parallel_env(topology=[[1.0, "figure1"]])
    assert same.core.network is not None
    a, b, c = _run(ref, 3, 500), _run(off, 3, 500), _run(same, 3, 500)
    assert len(a) == len(b) == len(c) == 501
    for (o1, r1, i1), (o2, r2, i2), (o3, r3, i3) in zip(a, b, c):
        for ag in ref.possible_agents:
            np.testing.assert_array_equal(o1[ag], o2[ag])
            np.testing.assert_array_equal(o1[ag], o3[ag])
        assert r1 == r2 == r3 and i1 == i2
        assert "disconnected" not in i1["auv_1"]
        assert all(not i3[ag]["disconnected"] and not i3[ag]["isolated"] for ag in i3)
    np.testing.assert_array_equal(ref.core.x, off.core.x)
    np.testing.assert_array_equal(ref.core.x, same.core.x)


# -------------------------------------------------------------------- delay
@pytest.mark.parametrize("k", [1, 4])
def test_delay_shifts_received_data_by_k_steps_and_age_is_k_dt(k):
    e = parallel_env(link_faults={"delay_steps": k}, episode_steps=60)
    lay = e.layout
    obs, _ = e.reset(seed=0)
    src = e.core.slots.source  # figure1: auv_3 hears vehicle 1 (slot 0) and vehicle 2 (slot 1)
    assert src[2].tolist() == [0, 1]
    z_hist = [e.core.x[0, :, Z].copy()]
    rng = np.random.default_rng(1)
    for n in range(1, 60):
        obs, *_ = e.step({a: np.r_[rng.uniform(-0.5, 0.5), 0.0, 0.0] for a in e.agents})
        z_hist.append(e.core.x[0, :, Z].copy())
        s = lay.slot_view(obs["auv_3"])
        sent = max(n - k, 0)  # before n = k: the step-0 handshake packet is held
        for slot, j in enumerate(src[2]):
            assert s[slot, lay.SLOT_VALID] == 1.0
            assert s[slot, lay.SLOT_DEPTH] == z_hist[sent][j]
            assert s[slot, lay.SLOT_AGE] == pytest.approx((n - sent) * DT, abs=1e-12)
        if n >= k:
            assert s[0, lay.SLOT_AGE] == pytest.approx(k * DT, abs=1e-12)
        assert obs["auv_3"][lay.DEPTH] == z_hist[n][2]  # own sensors are not delayed
        # the ideal leader link: z_d now
        assert obs["auv_1"][lay.DESIRED_DEPTH] == 20.0


# --------------------------------------------------------------------- loss
@pytest.mark.parametrize(
    ("faults", "expected"),
    [
        ({"loss_probability": 0.3}, 0.3),
        ({"gilbert_elliott": {"p_good_to_bad": 0.1, "p_bad_to_good": 0.3}}, 0.25),
    ],
)
def test_packet_loss_rate_converges_to_the_configured_value(faults, expected):
    cfg = EnvConfig.from_kwargs(link_faults=faults, episode_steps=2000)
    core = FleetCore(cfg, n_worlds=4)
    lay = core.layout
    snap = core.reset(np.random.default_rng(5))
    valid = lay.slot_view(snap.obs)[..., lay.SLOT_VALID] > 0.5  # the 3 follower links
    assert valid.sum() == 4 * 3
    lost = []
    for _ in range(1500):
        snap = core.step(np.zeros((4, 3, 3)))
        s = lay.slot_view(snap.obs)
        # no delay: a packet that arrives is this step's (age 0); held older data = loss
        lost.append(s[..., lay.SLOT_AGE][valid] > 0.0)
        assert (s[..., lay.SLOT_VALID] > 0.5)[valid].all()  # hold: the slot stays usable
    rate = np.mean(lost)
    assert abs(rate - expected) < 0.03, rate


# --------------------------------------------------------- switching, infos
@pytest.mark.parametrize(("t_switch", "k_switch"), [(1.0, 20), (1.01, 21)])
def test_switching_takes_effect_at_the_first_step_with_t_ge_t_switch(t_switch, k_switch):
    e = parallel_env(topology={"schedule": [[t_switch, {"remove": [[3, 2]]}]]},
                     episode_steps=30)
    lay = e.layout
    obs, _ = e.reset(seed=0)
    for k in range(1, 30):
        obs, _, _, _, infos = e.step({a: np.zeros(3) for a in e.agents})
        s = lay.slot_view(obs["auv_3"])
        if k < k_switch:  # auv_3 hears vehicles 1 and 2
            np.testing.assert_array_equal(s[:, lay.SLOT_WEIGHT], [0.5, 0.5])
        else:  # only vehicle 1; the slot of vehicle 2 is empty
            np.testing.assert_array_equal(s[:, lay.SLOT_WEIGHT], [1.0, 0.0])
            assert s[1, lay.SLOT_VALID] == 0.0 and s[1, lay.SLOT_DEPTH] == 0.0
        assert not any(infos[a]["disconnected"] for a in e.agents)


def test_disconnection_and_isolation_are_reported_and_the_vehicle_holds():
    # at 1 s vehicle 2 loses its only link (from vehicle 1); at 2 s it is back
    e = parallel_env(topology=[[1.0, {"remove": [[2, 1]]}], [2.0, "figure1"]], episode_steps=60)
    lay = e.layout
    obs, infos = e.reset(seed=0)
    assert infos["auv_2"] == {**infos["auv_2"], "disconnected": False, "isolated": False}
    rng = np.random.default_rng(0)
    before = None
    for k in range(1, 60):
        obs, _, _, _, infos = e.step({a: np.r_[rng.uniform(-0.3, 0.3), 0.1, 0.0]
                                      for a in e.agents})
        s = lay.slot_view(obs["auv_2"])
        out = 20 <= k < 40
        assert infos["auv_2"]["disconnected"] == out and infos["auv_2"]["isolated"] == out
        assert not infos["auv_1"]["disconnected"] and not infos["auv_3"]["disconnected"]
        assert not infos["auv_3"]["isolated"]  # vehicle 3 still hears vehicle 1
        if k == 19:
            before = s[0].copy()
        if out:  # "hold": the last inbox, frozen, with its depth rate zeroed; ages grow
            assert s[0, lay.SLOT_VALID] == 1.0 and s[0, lay.SLOT_WEIGHT] == 1.0
            assert s[0, lay.SLOT_DEPTH] == before[lay.SLOT_DEPTH]
            assert s[0, lay.SLOT_DEPTH_RATE] == 0.0
            assert s[0, lay.SLOT_AGE] == pytest.approx((k - 19) * DT)
        elif k > 40:  # back: fresh data
            assert s[0, lay.SLOT_AGE] == 0.0
            assert s[0, lay.SLOT_DEPTH] == e.core.x[0, 0, Z]


def test_fleet_gym_env_reports_disconnection_as_the_parallel_env():
    import gymnasium

    topo = [[1.0, {"remove": [[2, 1]]}], [2.0, "figure1"]]
    e = gymnasium.make("auv_coord_env/FleetDepthControl-v0", topology=topo, episode_steps=60)
    _, info = e.reset(seed=0)
    assert info["disconnected"].tolist() == [False] * 3 and info["isolated"].dtype == bool
    for k in range(1, 45):
        _, _, _, _, info = e.step(np.zeros(e.action_space.shape))
        out = 20 <= k < 40
        assert info["disconnected"].tolist() == [False, out, False], k
        assert info["isolated"].tolist() == [False, out, False], k
    plain = gymnasium.make("auv_coord_env/FleetDepthControl-v0")
    assert "disconnected" not in plain.reset(seed=0)[1]  # no faults: no network status
    # the batched vector env: the same status per world, (B, N), with its "_key" mask
    v = gymnasium.make_vec("auv_coord_env/FleetDepthControl-v0", num_envs=2,
                           vectorization_mode="vector_entry_point", topology=topo,
                           episode_steps=60)
    _, info = v.reset(seed=0)
    for k in range(1, 25):
        _, _, _, _, info = v.step(np.zeros(v.action_space.shape))
        assert info["disconnected"].shape == (2, 3) and info["_disconnected"].all()
        assert info["isolated"][:, 1].tolist() == [20 <= k < 40] * 2, k


def test_markov_link_failures_report_disconnection():
    e = parallel_env(preset="chain5", topology={"p_fail": 0.2, "p_recover": 0.2},
                     episode_steps=200)
    seen = set()
    e.reset(seed=2)
    for _ in range(200):
        _, _, _, _, infos = e.step({a: np.zeros(3) for a in e.agents})
        seen.update(a for a in e.agents if infos[a]["disconnected"])
        assert not infos["auv_1"]["disconnected"]  # its leader link never fails by default
    assert seen == {"auv_2", "auv_3", "auv_4", "auv_5"}


# ------------------------------------------------------------------- noise
def test_sensor_noise_changes_observations_not_the_true_state_or_reward():
    noise = {"sensor_noise": {"depth_std": 0.1, "pitch_std": 0.01, "pitch_rate_std": 0.001}}
    clean, noisy = parallel_env(episode_steps=300), parallel_env(disturbances=noise,
                                                                 episode_steps=300)
    lay = clean.layout
    oc, _ = clean.reset(seed=4)
    on, _ = noisy.reset(seed=4)
    err = []
    for _ in range(300):  # the same open-loop actions: the plants stay identical
        acts = {a: np.array([0.05, 0.2, -0.2]) for a in clean.agents}
        oc, rc, *_ = clean.step(acts)
        on, rn, *_ = noisy.step(acts)
        np.testing.assert_array_equal(clean.core.x, noisy.core.x)
        assert rc == rn  # the reward uses the true state
        err.append(_stack(on, noisy)[:, lay.DEPTH] - noisy.core.x[0, :, Z])
        # what a vehicle sends is its measurement: auv_3's slot 0 is vehicle 1's
        assert lay.slot_view(on["auv_3"])[0, lay.SLOT_DEPTH] == on["auv_1"][lay.DEPTH]
        assert lay.slot_view(oc["auv_3"])[0, lay.SLOT_DEPTH] == oc["auv_1"][lay.DEPTH]
    assert np.std(err) == pytest.approx(0.1, rel=0.1) and abs(np.mean(err)) < 0.01
    np.testing.assert_array_equal(_stack(on, noisy)[:, lay.SURGE], noisy.core.x[0, :, 0])


# --------------------------------------------------------------- mismatch
def test_model_mismatch_differs_per_episode_and_is_reproducible_per_seed():
    mm = {"uniform": 0.2, "x_g": 0.01}
    e1, e2 = parallel_env(model_mismatch=mm), parallel_env(model_mismatch=mm)

    def draw(env, seed=None):
        env.reset(seed=seed)
        return np.vectorize(lambda v: v.M_uw)(env.core.true_vehicles), env.core.plant.x_g.copy()

    a1, g1 = draw(e1, 7)
    a2, g2 = draw(e1)  # next episode, same generator
    b1, h1 = draw(e2, 7)
    np.testing.assert_array_equal(a1, b1)
    np.testing.assert_array_equal(g1, h1)
    assert not np.array_equal(a1, a2) and not np.array_equal(g1, g2)
    assert a1.shape == (1, 3) and np.unique(a1).size == 3  # one plant per vehicle
    assert np.all(np.abs(a1 / PAPER_AUV.M_uw - 1) <= 0.2) and np.all(np.abs(g1) <= 0.01)
    # the plant changes, the controllers keep the nominal model
    assert e1.core.plant.M_uw.shape == (1, 3)
    assert make_policy("smc", e1).model == PAPER_AUV.pitch_model()
    # initial surge: each drawn plant's own cruise speed
    e1.reset()
    speeds = np.vectorize(lambda v: v.cruise_speed)(e1.core.true_vehicles[0])
    np.testing.assert_allclose(e1.core.x[0, :, 0], speeds)


def test_masked_reset_with_mismatch_updates_only_the_reset_worlds_plants():
    """A masked (auto)reset recomputes the plant coefficients of the reset worlds only;
    the result equals the full rebuild from ``true_vehicles``, element for element."""
    import dataclasses

    from auv_coord_env.dynamics.plant import coefficients

    cfg = EnvConfig.from_kwargs(preset="paper", model_mismatch={"uniform": 0.2, "x_g": 0.01})
    core = FleetCore(cfg, n_worlds=5)
    rng = np.random.default_rng(4)
    core.reset(rng)
    before = core.plant
    mask = np.array([False, True, False, False, True])
    core.reset(rng, mask)
    after = core.plant
    assert after is not before  # a new object (the plant kernel's pack cache is keyed by it)
    full = coefficients(core.true_vehicles)
    for f in dataclasses.fields(after):
        got, want, old = getattr(after, f.name), getattr(full, f.name), getattr(before, f.name)
        np.testing.assert_array_equal(got, want, err_msg=f.name)
        if f.name != "shape":
            np.testing.assert_array_equal(got[~mask], old[~mask], err_msg=f.name)
    assert not np.array_equal(after.M_uw[mask], before.M_uw[mask])  # redrawn


# ---------------------------------------------------------------- seeding
ALL_ON = {
    "link_faults": {"delay_steps": 2, "delay_jitter_steps": 2, "loss_probability": 0.2,
                    "gilbert_elliott": {"p_good_to_bad": 0.05, "p_bad_to_good": 0.5},
                    "message_period_steps": 2, "staggered_phases": True, "leader_faults": True},
    "topology": {"schedule": [[0.5, {"remove": [[3, 2]]}], [1.0, "figure1"]],
                 "p_fail": 0.05, "p_recover": 0.3, "include_leader": True},
    "disturbances": {"current": {"north": -0.2, "down": 0.01},
                     "waves": {"heave_amplitude": 200.0, "pitch_amplitude": 100.0},
                     "pitch_moment": {"mean": 20.0, "spread": 10.0, "sigma": 50.0, "tau": 5.0},
                     "sensor_noise": {"depth_std": 0.05, "pitch_std": 0.002,
                                      "depth_bias_max": 0.1},
                     "actuator_delay": {"steps": 2}},
    "model_mismatch": {"uniform": 0.1, "x_g": 0.005},
}


def test_same_seed_gives_the_identical_episode_with_all_faults_on():
    runs = [_run(parallel_env(initial_depth_range=[8, 12], episode_steps=120, **ALL_ON), 11, 120)
            for _ in range(2)]
    other = _run(parallel_env(initial_depth_range=[8, 12], episode_steps=120, **ALL_ON), 12, 120)
    assert len(runs[0]) == len(runs[1]) == 121
    for (o1, r1, i1), (o2, r2, i2) in zip(*runs):
        for a in o1:
            np.testing.assert_array_equal(o1[a], o2[a])
        assert r1 == r2 and i1 == i2
    assert not np.array_equal(runs[0][-1][0]["auv_3"], other[-1][0]["auv_3"])


def test_pickled_env_with_faults_continues_identically():
    import pickle

    e = parallel_env(initial_depth_range=[8, 12], **ALL_ON)
    policy = make_policy("smc", e)
    obs, _ = e.reset(seed=1)
    for _ in range(30):
        obs, *_ = e.step(policy.act(obs))
    clone = pickle.loads(pickle.dumps(e))
    assert clone.core.network._rng.generator is clone.np_random  # one stream, also after pickling
    for _ in range(30):
        acts = policy.act(obs)
        out1, out2 = e.step(acts), clone.step(acts)
        obs = out1[0]
        for a in obs:
            np.testing.assert_array_equal(out1[0][a], out2[0][a])
        assert out1[1:] == out2[1:]


def test_masked_reset_does_not_advance_the_other_worlds_network():
    cfg = EnvConfig.from_kwargs(link_faults={"delay_steps": 3}, topology=[[0.4, "chain"]])
    a, b = FleetCore(cfg, n_worlds=2), FleetCore(cfg, n_worlds=2)
    rng_a, rng_b = np.random.default_rng(0), np.random.default_rng(0)
    a.reset(rng_a)
    b.reset(rng_b)
    act = np.random.default_rng(1).uniform(-0.3, 0.3, size=(20, 2, 3, 3))
    for k in range(10):
        a.step(act[k])
        b.step(act[k])
    snap = a.reset(rng_a, np.array([True, False]))  # world 0 starts again
    np.testing.assert_array_equal(a.network.status()["step"], [1, 11])
    np.testing.assert_array_equal(snap.obs[1], b.snapshot().obs[1])
    for k in range(10, 20):
        ra, rb = a.step(act[k]), b.step(act[k])
        np.testing.assert_array_equal(ra.obs[1], rb.obs[1])  # world 1 is not disturbed
    fresh = FleetCore(cfg, n_worlds=1)
    fresh.reset(np.random.default_rng(0))
    for k in range(10, 20):
        rf = fresh.step(act[k][:1])
    np.testing.assert_array_equal(ra.obs[0], rf.obs[0])  # world 0 as a fresh episode


def test_faults_need_the_generator():
    core = FleetCore(EnvConfig.from_kwargs(link_faults={"delay_steps": 1}))
    with pytest.raises(TypeError, match="rng: the config has faults"):
        core.reset(None)


# ------------------------------------------------- scripted SMC under faults
@pytest.mark.parametrize(
    "faults",
    [
        {"link_faults": {"delay_steps": 10, "delay_jitter_steps": 5}},
        {"link_faults": {"loss_probability": 0.5}},
        {"link_faults": {"gilbert_elliott": {"p_good_to_bad": 0.05, "p_bad_to_good": 0.1}}},
        {"link_faults": {"message_period_steps": 5, "staggered_phases": True,
                         "max_age": 0.5, "leader_faults": True, "delay_steps": 2}},
        {"topology": [[2.0, {"remove": [[2, 1]]}], [5.0, "figure1"]]},
        {"topology": {"p_fail": 0.05, "p_recover": 0.1, "include_leader": True}},
        {"disturbances": {"current": {"profile_depths": [0.0, 30.0],
                                      "profile_north": [-0.1, -0.4], "down": 0.02}}},
        {"disturbances": {"waves": {"heave_amplitude": 500.0, "pitch_amplitude": 300.0}}},
        {"disturbances": {"pitch_moment": {"mean": 50.0, "sigma": 100.0, "tau": 10.0}}},
        {"disturbances": {"sensor_noise": {"depth_std": 0.1, "pitch_std": 0.005,
                                           "pitch_rate_std": 0.002, "depth_bias": 0.2}}},
        {"disturbances": {"actuator_delay": {"steps": 4}}},
        {"model_mismatch": {"relative": {"M_uw": 0.3, "M_uud": 0.3}, "buoyancy": 20.0}},
    ],
    ids=["delay", "loss", "gilbert_elliott", "rate", "schedule", "markov", "current", "waves",
         "pitch_moment", "noise", "actuator_delay", "mismatch"],
)
@pytest.mark.parametrize("controller", ["smc", "asmc"])
def test_scripted_controllers_run_under_each_fault_without_nan(faults, controller):
    cfg = EnvConfig.from_kwargs(episode_steps=200, **faults)
    assert cfg.faults_enabled
    core = FleetCore(cfg, n_worlds=2)
    policy = make_policy(controller, core)
    snap = core.reset(np.random.default_rng(0))
    for _ in range(200):
        action = policy(snap.obs)
        assert np.isfinite(action).all()
        snap = core.step(action)
        assert not snap.terminated.any(), TERMINATION_REASONS[snap.reason.max()]
        assert np.isfinite(snap.obs).all() and np.isfinite(core.x).all()


# ------------------------------------------------------------- config keys
@pytest.mark.parametrize(
    ("kwargs", "exc", "pattern"),
    [
        ({"link_faults": {"delay": 1}}, TypeError,
         r"link_faults: unknown key\(s\) \['delay'\]; allowed: \['delay_steps'"),
        ({"link_faults": {"loss_probability": 1.5}}, ValueError,
         r"link_faults.loss_probability: must be a probability in \[0, 1\], got 1.5"),
        ({"link_faults": {"delay_steps": -1}}, ValueError, r"link_faults.delay_steps: .*got -1"),
        ({"link_faults": {"isolation": "drop"}}, ValueError, r"link_faults.isolation: .*'drop'"),
        ({"link_faults": {"gilbert_elliott": {"p_good_to_bad": 0.1}}}, TypeError,
         r"link_faults.gilbert_elliott: missing key\(s\) \['p_bad_to_good'\]"),
        ({"link_faults": {"gilbert_elliott": {"p_good_to_bad": 2, "p_bad_to_good": 0.1}}},
         ValueError, r"link_faults.gilbert_elliott.p_good_to_bad: .*got 2"),
        ({"link_faults": [1, 2]}, TypeError, r"link_faults: expected a dict"),
        ({"topology": {"p_fail": 1.2}}, ValueError, r"topology.p_fail: .*1.2"),
        ({"link_faults": {"link_delay_steps": [[0, 0], [0, 0]]}}, ValueError,
         r"link_faults.link_delay_steps: expected an \(N\+1\) x \(N\+1\) = \(4, 4\)"),
        ({"link_faults": {"link_delay_steps": [[0, 0, 0, 0], [0, 2, 0, 0], [0] * 4, [0] * 4]}},
         ValueError, r"link_delay_steps: the diagonal must be 0"),
        ({"model_mismatch": {"z_g": 0.5}}, ValueError, r"model_mismatch.z_g: must be < z_g - z_b"),
        ({"topology": {"schedule": [[2.0, "chain"], [1.0, "star"]]}}, ValueError,
         r"topology.schedule\[1\]: switch times must be strictly increasing"),
        ({"topology": {"schedule": [[-1.0, "chain"]]}}, ValueError,
         r"topology.schedule\[0\] t_switch: .*>= 0 s, got -1.0"),
        ({"topology": {"schedule": [[1.0, "hexagon"]]}}, ValueError,
         r"topology.schedule\[0\]: .*unknown graph preset 'hexagon'"),
        ({"topology": {"schedule": [[1.0, {"remove": [[3, 0]]}]]}}, ValueError,
         r"topology.schedule\[0\].remove: the base graph has no link \[3, 0\]"),
        ({"topology": {"schedule": [[1.0, {"remove": [[7, 1]]}]]}}, ValueError,
         r"topology.schedule\[0\].remove\[0\]: .*vehicle i in \[1, 3\]"),
        ({"topology": {"schedule": [[1.0, np.zeros((4, 4))]], "rate": 1}}, TypeError,
         r"topology: unknown key\(s\) \['rate'\]"),
        ({"disturbances": {"wind": {}}}, TypeError,
         r"disturbances: unknown component\(s\) \['wind'\]"),
        ({"disturbances": {"current": {"speed": 1.0}}}, TypeError,
         r"disturbances.current: unknown field\(s\) \['speed'\]"),
        ({"disturbances": {"current": {"north": 20.0}}}, ValueError,
         r"disturbances.current.north: must be finite and in \[-10, 10\], got 20.0"),
        ({"disturbances": {"actuator_delay": {"steps": 1.5}}}, ValueError,
         r"disturbances.actuator_delay.steps: .*1.5"),
        ({"model_mismatch": {"relative": {"M_xx": 0.1}}}, TypeError,
         r"model_mismatch.relative: unknown Vehicle field\(s\) \['M_xx'\]"),
        ({"model_mismatch": {"uniform": 1.5}}, ValueError,
         r"model_mismatch.relative\['X_uu'\]: bound must be finite and in \[0, 1\), got 1.5"),
        ({"model_mismatch": {"x_g": -1}}, ValueError, r"model_mismatch.x_g: .*got -1"),
        ({"model_mismatch": {"scale": 0.1}}, TypeError,
         r"model_mismatch: unknown key\(s\) \['scale'\]"),
    ],
)
def test_fault_keys_are_validated_and_errors_name_key_and_value(kwargs, exc, pattern):
    with pytest.raises(exc, match=pattern):
        EnvConfig.from_kwargs(**kwargs)


def test_fault_config_round_trips_and_the_objects_are_accepted():
    cfg = EnvConfig.from_kwargs(**ALL_ON)
    assert EnvConfig.from_kwargs(**cfg.to_dict()) == cfg
    assert hash(cfg) == hash(EnvConfig.from_kwargs(**ALL_ON))
    assert isinstance(cfg.link_faults, LinkFaults) and cfg.link_faults.delay_steps == 2
    assert cfg.topology.switches[0][0] == 0.5 and cfg.topology.p_fail == 0.05
    assert cfg.disturbances.actuator_delay.steps == 2
    assert cfg.model_mismatch.bounds["M_uw"] == 0.1
    again = EnvConfig.from_kwargs(link_faults=cfg.link_faults, topology=cfg.topology,
                                  disturbances=cfg.disturbances,
                                  model_mismatch=cfg.model_mismatch)
    assert again == cfg
    # the network's slots span every graph of the schedule
    core = FleetCore(EnvConfig.from_kwargs(preset="chain5", topology=[[1.0, "complete"]]))
    assert core.layout.n_slots == 4
