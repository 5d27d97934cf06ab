"""Domain randomisation of the fleet training (``auv_coord_env.rl.randomisation``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from auv_coord_env.envs.core import FleetCore
from auv_coord_env.rl.randomisation import DomainRandomisation

YAML = Path(__file__).resolve().parents[1] / "configs" / "dr_fleet.yaml"


@pytest.fixture(scope="module")
def dr():
    return DomainRandomisation.from_yaml(YAML)


@pytest.fixture(scope="module")
def draws(dr):
    rng = np.random.default_rng(123)
    return [dr.draw(rng) for _ in range(60)]


def test_draws_stay_in_their_ranges(dr, draws):
    kinds = set()
    on = dict.fromkeys(("delay", "loss", "outages", "current", "noise", "mismatch"), 0)
    for cfg in draws:
        assert 2 <= cfg.n_vehicles <= 10
        assert cfg.n_slots == 3 and cfg.slots_needed <= 3
        assert cfg.initial_depths is None and cfg.initial_depth_range == (2.0, 38.0)
        assert cfg.observation_memory == "integral" and cfg.reward_model == "band"
        g = cfg.comm_graph
        kinds.add("chain" if cfg.graph == "chain" else ("tree" if g.is_acyclic else "cycles"))
        lf, d = cfg.link_faults, cfg.disturbances
        assert 0 <= lf.delay_steps <= 10 and 0 <= lf.delay_jitter_steps <= 4
        assert 0.0 <= lf.loss_probability <= 0.1
        assert 0.0 <= cfg.topology.p_fail <= 0.002
        if d.current.enabled:
            assert abs(d.current.north) <= 0.2 and abs(d.current.down) <= 0.01
        assert 0.0 <= d.sensor_noise.depth_std <= 0.05
        mm = cfg.model_mismatch.to_dict()
        if cfg.model_mismatch.enabled:
            assert mm["relative"] == {"M_uw": 0.2, "M_uq": 0.2, "M_uud": 0.2}
        for k, v in dr.family_of(cfg).items():
            on[k] += v
    assert kinds == {"chain", "tree", "cycles"}
    schedules = {tuple(c.desired_depth.depths) for c in draws}
    assert schedules == {(20.0,), (20.0, 20.0, 25.0), (20.0, 20.0, 15.0)}
    # each family is on in some episodes and off in others (fault_probability 0.5)
    assert all(10 <= n <= 50 for n in on.values()), on
    assert {c.n_vehicles for c in draws} >= {2, 10}


def test_one_observation_size_for_every_draw_and_the_envs_run(draws):
    dims = set()
    for cfg in draws[:8]:
        core = FleetCore(cfg, n_worlds=1)
        res = core.reset(np.random.default_rng(0))
        depths = core.x[..., 4]
        assert np.all((depths >= 2.0) & (depths <= 38.0))
        res = core.step(np.zeros((1, cfg.n_vehicles, 1)))
        dims.add(res.obs.shape[-1])
        assert np.isfinite(res.obs).all()
    assert len(dims) == 1


def test_the_seed_reproduces_the_sequence(dr, draws):
    rng = np.random.default_rng(123)
    again = [dr.draw(rng) for _ in range(len(draws))]
    assert [c.to_dict() for c in again] == [c.to_dict() for c in draws]
    other = [dr.draw(np.random.default_rng(124)) for _ in range(3)]
    assert [c.to_dict() for c in other] != [c.to_dict() for c in draws[:3]]


@pytest.mark.parametrize(("kw", "pattern"), [
    ({"n_vehicles": [5, 2]}, "n_vehicles: need"),
    ({"families": {"quake": {}}}, "families: unknown family 'quake'"),
    ({"families": {"delay": {"delay_steps": [0, 2]}}}, "families.delay: expected the keys"),
    ({"graph_kinds": ["ring"]}, "graph_kinds"),
    ({"fault_probability": 1.5}, "fault_probability"),
    ({"base": {"reward_model": "nope"}}, "reward_model"),
])
def test_bad_descriptions_are_rejected(kw, pattern):
    with pytest.raises(ValueError, match=pattern):
        DomainRandomisation(**kw)


def test_unknown_yaml_key_is_rejected(tmp_path):
    p = tmp_path / "dr.yaml"
    p.write_text("n_vehicle: [2, 3]\n")
    with pytest.raises(ValueError, match="unknown key"):
        DomainRandomisation.from_yaml(p)
