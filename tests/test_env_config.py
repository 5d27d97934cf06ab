"""EnvConfig (presets, validation, unknown keys) and ObservationLayout."""

from __future__ import annotations

import json
import math
import pickle

import numpy as np
import pytest

from auv_coord_env.comms import SlotTable
from auv_coord_env.dynamics import PAPER_AUV, REMUS100
from auv_coord_env.envs.config import PRESETS, EnvConfig, RewardWeights
from auv_coord_env.envs.core import FleetCore, ObservationLayout
from auv_coord_env.faults.topology import Topology
from auv_coord_env.graph import chain, figure1, star
from auv_coord_env.sim import DepthSchedule


def test_defaults_are_the_paper_scenario():
    cfg = EnvConfig.from_kwargs()
    assert cfg == EnvConfig() == EnvConfig.from_kwargs(preset="paper")
    assert cfg.n_vehicles == 3
    assert cfg.comm_graph == figure1()
    assert cfg.initial_depths == (10.0, 12.0, 8.0) and cfg.initial_depth_range is None
    assert cfg.desired_depth == DepthSchedule.constant(20.0)
    assert cfg.vehicles == (PAPER_AUV,) * 3
    assert (cfg.control_dt, cfg.substeps) == (0.05, 2)
    assert cfg.n_steps == 6000 and math.isclose(cfg.duration, 300.0)
    assert cfg.message_dim == 2


def test_presets_build_and_override():
    for name in PRESETS:
        cfg = EnvConfig.from_kwargs(preset=name)
        assert cfg.preset == name and cfg.n_vehicles == PRESETS[name]["n_vehicles"]
    c5 = EnvConfig.from_kwargs(preset="chain5")
    assert c5.comm_graph == chain(5) and c5.initial_depth_range == (5.0, 15.0)
    assert c5.initial_depths is None
    single = EnvConfig.from_kwargs(preset="single")
    assert single.n_vehicles == 1 and single.message_dim == 0
    # a user key overrides the preset; the alternative key of the preset is cleared
    cfg = EnvConfig.from_kwargs(preset="paper", initial_depth_range=[5, 15])
    assert cfg.initial_depths is None and cfg.initial_depth_range == (5.0, 15.0)
    cfg = EnvConfig.from_kwargs(preset="chain5", initial_depths=[1, 2, 3, 4, 5])
    assert cfg.initial_depth_range is None and cfg.initial_depths == (1, 2, 3, 4, 5)
    cfg = EnvConfig.from_kwargs(episode_steps=10)
    assert cfg.episode_duration is None and cfg.n_steps == 10
    cfg = EnvConfig.from_kwargs(episode_duration=1.0, control_dt=0.1)
    assert cfg.n_steps == 10


def test_unknown_keys_raise_type_error_naming_them():
    with pytest.raises(TypeError, match=r"unknown config key\(s\) \['n_vehicle'\]; allowed: "):
        EnvConfig.from_kwargs(n_vehicle=3)
    with pytest.raises(TypeError, match="zzz"):
        EnvConfig.from_kwargs(preset="paper", zzz=1, n_vehicles=3)
    with pytest.raises(TypeError, match="dpth"):
        EnvConfig.from_kwargs(reward_weights={"dpth": 1.0})
    with pytest.raises(TypeError, match="bogus"):
        EnvConfig().replace(bogus=1)


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        ({"preset": "nope"}, r"preset: unknown preset 'nope'"),
        ({"n_vehicles": 0}, r"n_vehicles: must be an integer >= 1, got 0"),
        ({"control_dt": -0.1}, r"control_dt: must be a finite number > 0 s, got -0.1"),
        ({"control_dt": float("nan")}, r"control_dt: .*nan"),
        ({"substeps": 0}, r"substeps: must be an integer >= 1, got 0"),
        ({"team_reward": 1.5}, r"team_reward: must be a finite number in \[0, 1\], got 1.5"),
        ({"max_pitch": 4.0}, r"max_pitch: .*\(0, 3.14159\] rad, got 4.0"),
        ({"max_depth": -1.0}, r"max_depth: must be a finite number > 0 m"),
        ({"message_dim": -1}, r"message_dim: must be an integer >= 0, got -1"),
        ({"render_mode": "ansi"}, r"render_mode: must be None or one of"),
        ({"reward_weights": {"depth": -1.0}}, r"reward_weights\['depth'\]: .*>= 0, got -1.0"),
        ({"initial_depths": [1.0, 2.0]}, r"initial_depths: expected 3 depths"),
        ({"initial_depths": [1.0, 2.0, 500.0]}, r"initial_depths\[2\]: .*\[0, 100\] m, got 500"),
        ({"initial_depths": None}, r"give exactly one"),
        ({"initial_depth_range": [15, 5]}, r"initial_depth_range: must be \[low, high\]"),
        ({"initial_depths": [1, 2, 3], "initial_depth_range": [1, 2]}, r"give exactly one"),
        ({"episode_steps": 10, "episode_duration": 3.0}, r"episode_steps / episode_duration"),
        ({"episode_steps": 0}, r"episode_steps: must be an integer >= 1, got 0"),
        ({"n_vehicles": 5}, r"graph: 'figure1' is not valid for n_vehicles=5"),
        ({"graph": "random_tree"}, r"graph_seed"),
        ({"graph": "nonsense"}, r"graph: .*unknown graph preset"),
        ({"graph": np.zeros((3, 3))}, r"graph: invalid adjacency"),
        ({"vehicle": "submarine"}, r"vehicle: unknown preset 'submarine'"),
        ({"vehicle": ["paper", "paper"]}, r"vehicle: a list needs one entry per vehicle \(3\)"),
        ({"desired_depth": [[0, 10], [0, 20]]}, r"desired_depth: .*strictly increasing"),
        ({"desired_depth": -5.0}, r"desired_depth: every depth must be in \[0, max_depth=100\]"),
        ({"desired_depth": [[0, 10], [50, 150]]}, r"desired_depth: .*got \[10.0, 150.0\]"),
        ({"along_track_spacing": -1.0}, r"along_track_spacing: .*>= 0 m"),
    ],
)
def test_invalid_values_name_the_key(kwargs, pattern):
    with pytest.raises((ValueError, TypeError), match=pattern):
        EnvConfig.from_kwargs(**kwargs)


def test_wrong_types_raise_type_error():
    with pytest.raises(TypeError, match="n_vehicles"):
        EnvConfig.from_kwargs(n_vehicles=2.5)
    with pytest.raises(TypeError, match="control_dt"):
        EnvConfig.from_kwargs(control_dt="fast")
    with pytest.raises(TypeError, match="reward_weights"):
        EnvConfig.from_kwargs(reward_weights=[1, 2])


def test_graph_vehicle_and_schedule_specs():
    adj = figure1().adjacency
    cfg = EnvConfig.from_kwargs(graph=adj)
    assert cfg.comm_graph == figure1()
    cfg = EnvConfig.from_kwargs(preset="chain5", graph="random_tree", graph_seed=4)
    assert cfg.comm_graph == EnvConfig.from_kwargs(
        preset="chain5", graph="random_tree", graph_seed=4).comm_graph
    cfg = EnvConfig.from_kwargs(vehicle=["paper", REMUS100, PAPER_AUV])
    assert cfg.vehicles == (PAPER_AUV, REMUS100, PAPER_AUV)
    cfg = EnvConfig.from_kwargs(desired_depth=[[0, 10], [100, 30]])
    assert cfg.desired_depth(50.0) == (20.0, 0.2)
    cfg = EnvConfig.from_kwargs(reward_weights={"effort": 0.5})
    assert cfg.reward_weights == RewardWeights(effort=0.5)


def test_config_is_hashable_picklable_and_round_trips_through_to_dict():
    for kwargs in ({}, {"preset": "chain5", "graph": "random_tree", "graph_seed": 1},
                   {"graph": chain(3).adjacency, "vehicle": ["paper", REMUS100, "paper"],
                    "desired_depth": [[0, 10], [5, 12]]}):
        cfg = EnvConfig.from_kwargs(**kwargs)
        assert hash(cfg) == hash(pickle.loads(pickle.dumps(cfg)))
        assert EnvConfig.from_kwargs(**cfg.to_dict()) == cfg


def test_replace_revalidates():
    cfg = EnvConfig().replace(episode_steps=7)
    assert cfg.n_steps == 7 and cfg.episode_duration is None
    with pytest.raises(ValueError, match="team_reward"):
        EnvConfig().replace(team_reward=-1)


# ----------------------------------------------------------------- layout
def test_layout_indices_and_dimensions():
    lay = ObservationLayout(n_slots=2, message_dim=2)
    assert lay.slot_dim == 9 and lay.obs_dim == 9 + 2 * 9 == len(lay.names)
    assert lay.OWN == slice(0, 5) and lay.LEADER == slice(5, 9)
    assert lay.slot(1) == slice(18, 27)
    assert lay.index(1, lay.SLOT_PITCH) == 23 and lay.names[23] == "slot1.pitch"
    assert lay.names[lay.DESIRED_DEPTH] == "desired_depth"
    assert lay.names[lay.index(0, lay.SLOT_MESSAGE + 1)] == "slot0.message1"
    low, high = lay.bounds()
    assert low.shape == high.shape == (lay.obs_dim,)
    assert (low[[5, 6]] == 0).all() and (high[[5, 6]] == 1).all()
    s_low, s_high = lay.slot_view(low), lay.slot_view(high)
    assert (s_low[:, :3] == 0).all() and (s_high[:, :2] == 1).all()
    assert (s_low[:, 7:] == -1).all() and (s_high[:, 7:] == 1).all()
    assert np.isinf(low[lay.DEPTH]) and np.isinf(high[lay.SLOT_AGE + 9])
    assert ObservationLayout(0, 0).obs_dim == 9
    with pytest.raises(IndexError):
        lay.slot(2)
    with pytest.raises(ValueError, match="n_slots"):
        ObservationLayout(-1, 2)


def test_layout_decodes_what_the_core_encodes():
    """layout.inbox(obs) is SlotTable.deliver on the same state."""
    cfg = EnvConfig.from_kwargs(preset="chain5", graph="complete", message_dim=3,
                                initial_depth_range=[5, 15])
    core = FleetCore(cfg, n_worlds=2)
    rng = np.random.default_rng(3)
    core.reset(rng)
    core.x += rng.normal(scale=0.05, size=core.x.shape)
    core.message = rng.uniform(-1, 1, size=core.message.shape)
    snap = core.snapshot()
    lay = core.layout
    assert lay.n_slots == SlotTable.from_graph(cfg.comm_graph).n_slots == 4
    inbox = lay.inbox(snap.obs)
    x = core.x
    own = lay.own_measurements(snap.obs)
    for name, idx in (("u", 0), ("w", 1), ("q", 2), ("z", 4), ("theta", 5)):
        np.testing.assert_array_equal(getattr(own, name), x[..., idx])
    from auv_coord_env.sim.closed_loop import depth_rate

    ref = core.slots.deliver(x[..., 4], depth_rate(x), x[..., 5], x[..., 2], core.message,
                             np.full(2, 20.0), np.zeros(2))
    for field in ("leader_weight", "leader_depth", "leader_depth_rate", "weight", "valid",
                  "age", "depth", "depth_rate", "pitch", "pitch_rate", "message"):
        np.testing.assert_array_equal(getattr(inbox, field), getattr(ref, field), err_msg=field)


# ----------------------------------------------- topology edits under replace()
EDITS = {"remove": [[3, 2]], "add": [[4, 1]]}  # 3 stops hearing 2; 4 starts hearing 1


def _edited(cfg: EnvConfig) -> np.ndarray:
    """EDITS applied to cfg's own base graph, computed independently of config.py."""
    adj = cfg.comm_graph.adjacency.copy()
    assert adj[3, 2] != 0.0
    adj[3, 2] = 0.0
    adj[4, 1] = 1.0
    return adj


def _switches(cfg: EnvConfig) -> list[np.ndarray]:
    return [np.array(a) for _, a in cfg.topology.switches]


@pytest.fixture
def edited_chain5() -> EnvConfig:
    return EnvConfig.from_kwargs(preset="chain5", topology=[[10.0, EDITS], [20.0, "star"]])


def test_replace_applies_topology_edits_to_the_new_graph(edited_chain5):
    cfg = edited_chain5
    np.testing.assert_array_equal(_switches(cfg)[0], _edited(cfg))
    new = cfg.replace(graph="complete")
    assert new.comm_graph.adjacency[3, 2] == 1.0 and new.comm_graph.adjacency[3, 4] == 1.0
    got = _switches(new)
    np.testing.assert_array_equal(got[0], _edited(new))  # not the chain's edits any more
    assert not np.array_equal(got[0], _switches(cfg)[0])
    np.testing.assert_array_equal(got[1], star(5).adjacency)
    assert [t for t, _ in new.topology.switches] == [10.0, 20.0]
    # a new N: the edits apply to the 7-vehicle chain, the name is built for N = 7
    big = cfg.replace(n_vehicles=7)
    got = _switches(big)
    assert got[0].shape == (8, 8)
    np.testing.assert_array_equal(got[0], _edited(big))
    np.testing.assert_array_equal(got[1], star(7).adjacency)


def test_replace_raises_when_an_edit_no_longer_applies(edited_chain5):
    with pytest.raises(ValueError, match=r"^topology\.schedule\[0\]\.remove: the base graph has "
                                         r"no link \[3, 2\].*pass topology="):
        edited_chain5.replace(graph="star")  # in a star, 3 hears only v0
    with pytest.raises(ValueError, match=r"topology\.schedule\[0\]\.add\[0\]: .*\[1, 3\]"):
        edited_chain5.replace(n_vehicles=3)  # there is no vehicle 4
    # changing topology too is the way out
    cfg = edited_chain5.replace(graph="star", topology=[[10.0, {"remove": [[3, 0]]}]])
    expected = star(5).adjacency.copy()
    expected[3, 0] = 0.0
    np.testing.assert_array_equal(_switches(cfg)[0], expected)
    # an adjacency is absolute: kept as given, and it must still fit N
    fixed = edited_chain5.replace(topology=[[10.0, chain(5).adjacency]])
    np.testing.assert_array_equal(_switches(fixed.replace(graph="star"))[0], chain(5).adjacency)
    with pytest.raises(ValueError, match=r"topology\.schedule\[0\]: expected an \(7, 7\) "
                                         r"adjacency A\* for n_vehicles=6, got \(6, 6\)"):
        fixed.replace(n_vehicles=6)


def test_a_topology_object_stays_absolute(edited_chain5):
    cfg = EnvConfig.from_kwargs(preset="chain5", topology=edited_chain5.topology)
    assert isinstance(cfg.topology, Topology) and cfg.topology == edited_chain5.topology
    assert cfg.replace(graph="complete").topology == edited_chain5.topology
    with pytest.raises(ValueError, match=r"^topology\.schedule\[0\]: expected an \(5, 5\) "
                                         r"adjacency for n_vehicles=4, got \(6, 6\)"):
        cfg.replace(n_vehicles=4)


def test_replace_of_an_unrelated_key_keeps_the_resolved_topology(edited_chain5):
    cfg = edited_chain5
    for changes in ({"control_dt": 0.1}, {"episode_steps": 50}, {"team_reward": 0.5}):
        new = cfg.replace(**changes)
        assert new.topology == cfg.topology, changes
        np.testing.assert_array_equal(_switches(new)[0], _edited(cfg))
    # a graph drawn from a Generator is kept as drawn, not drawn again
    rng = np.random.default_rng(5)
    drawn = EnvConfig.from_kwargs(preset="chain5", topology=[
        [10.0, {"preset": "random_tree", "seed": rng, "extra_edges": 3}]])
    again = drawn.replace(control_dt=0.1).replace(graph="complete")
    np.testing.assert_array_equal(_switches(again)[0], _switches(drawn)[0])


def test_topology_edits_round_trip_through_to_dict_and_pickle(edited_chain5):
    cfg = edited_chain5
    d = cfg.to_dict()
    assert d["topology"]["schedule"] == [[10.0, EDITS], [20.0, "star"]]
    json.dumps(d["topology"])  # plain
    d["topology"]["schedule"][0][1]["remove"].append([5, 4])  # a copy, not the config's
    assert cfg.to_dict()["topology"]["schedule"][0][1] == EDITS
    for again in (EnvConfig.from_kwargs(**cfg.to_dict()), pickle.loads(pickle.dumps(cfg))):
        assert again == cfg and hash(again) == hash(cfg)
        np.testing.assert_array_equal(_switches(again.replace(graph="complete"))[0],
                                      _edited(cfg.replace(graph="complete")))
    # equal configs whatever form the topology was given in
    absolute = EnvConfig.from_kwargs(preset="chain5", topology=[
        [10.0, _edited(cfg)], [20.0, star(5).adjacency.tolist()]])
    assert absolute == cfg and hash(absolute) == hash(cfg)
    assert absolute.to_dict()["topology"]["schedule"][0][1] == _edited(cfg).tolist()


def test_n_slots_fixes_the_layout_and_pads_with_zeros():
    base = FleetCore(EnvConfig.from_kwargs(preset="paper"))
    wide = FleetCore(EnvConfig.from_kwargs(preset="paper", n_slots=4))
    assert base.layout.n_slots == 2 and wide.layout == ObservationLayout(4, 2)
    a, b = base.reset(None).obs, wide.reset(None).obs
    np.testing.assert_array_equal(b[..., :a.shape[-1]], a)  # the same slots first ...
    pad = b[..., a.shape[-1]:]
    assert pad.size and not pad.any() and not np.signbit(pad).any()  # ... then +0.0 padding
    # the topology's graphs count: chain5_faults' schedule keeps in-degree 1
    assert EnvConfig.from_kwargs(scenario="chain5_faults").slots_needed == 1
    with pytest.raises(ValueError, match=r"n_slots: .* hears 3 follower vehicles.*n_slots >= 3"):
        EnvConfig.from_kwargs(scenario="cycles20", n_slots=2)
    with pytest.raises(TypeError, match="n_slots"):
        EnvConfig.from_kwargs(n_slots=2.5)


def test_scripted_policy_flies_the_same_with_padded_slots():
    from baselines import make_policy

    trajs = []
    for k in (None, 5):
        core = FleetCore(EnvConfig.from_kwargs(preset="chain5", n_slots=k, episode_steps=200))
        pol = make_policy("asmc-bl", core)
        res = core.reset(np.random.default_rng(0))
        for _ in range(200):
            res = core.step(pol(res.obs))
        trajs.append(core.x.copy())
    np.testing.assert_allclose(trajs[0], trajs[1], rtol=0, atol=1e-12)


def test_initial_pitch_is_applied_and_validated():
    core = FleetCore(EnvConfig(initial_pitch=0.05), n_worlds=2)
    core.reset(None)
    np.testing.assert_array_equal(core.x[..., 5], 0.05)  # theta
    np.testing.assert_array_equal(core.x[..., 2], 0.0)   # q
    with pytest.raises(ValueError, match=r"initial_pitch: must be inside \(-max_pitch"):
        EnvConfig(initial_pitch=0.5, max_pitch=0.4)
    with pytest.raises(ValueError, match="initial_pitch"):
        EnvConfig(initial_pitch=float("nan"))
    with pytest.raises(TypeError, match="initial_pitch"):
        EnvConfig(initial_pitch="level")
