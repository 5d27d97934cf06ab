"""Every shipped scenario with every fault family, one at a time and all together, on both
backends (issue 14).

Setups: every shipped scenario file (``configs/scenarios``, the presets) plus a 4-vehicle
star (K = 0: nobody hears another vehicle) - the ``single`` scenario is the
single-vehicle one.  A ``*_faults`` scenario has its own faults replaced by the family
under test.  Backends: ``numpy`` and ``auto`` (the compiled path: the fused numba step
without faults, the compiled plant kernel under the fault models); both must give the
same observations and rewards, all finite, over a few steps with an autoreset.
"""

from __future__ import annotations

import numpy as np
import pytest

from auv_coord_env.envs.config import FAULT_KEYS, EnvConfig
from auv_coord_env.envs.core import FleetCore
from auv_coord_env.envs.fused import NUMBA_AVAILABLE
from auv_coord_env.files import list_scenarios

STAR4 = {"n_vehicles": 4, "graph": "star", "initial_depth_range": [5.0, 15.0]}
SETUPS = {name: {"scenario": name} for name in list_scenarios()}
SETUPS["star4"] = STAR4

#: One entry per fault family: the config keys that switch it on.
FAMILIES: dict[str, dict] = {
    "delay": {"link_faults": {"delay_steps": 1, "delay_jitter_steps": 1}},
    "loss": {"link_faults": {"loss_probability": 0.3}},
    "gilbert_elliott": {"link_faults": {"gilbert_elliott": {"p_good_to_bad": 0.3,
                                                            "p_bad_to_good": 0.3}}},
    "message_period": {"link_faults": {"message_period_steps": 2, "staggered_phases": True}},
    "max_age_isolation": {"link_faults": {"delay_steps": 2, "max_age": 0.05,
                                          "isolation": "zero"}},
    "leader_faults": {"link_faults": {"leader_faults": True, "loss_probability": 0.3,
                                      "delay_steps": 1, "initial_handshake": False}},
    "topology_schedule": {"topology": {"schedule": [[0.1, "star"]]}},
    "markov_links": {"topology": {"p_fail": 0.3, "p_recover": 0.5, "include_leader": True}},
    "current": {"disturbances": {"current": {"north": 0.3, "down": 0.05}}},
    "waves": {"disturbances": {"waves": {"heave_amplitude": 200.0, "pitch_amplitude": 100.0,
                                         "period": 6.0}}},
    "pitch_moment": {"disturbances": {"pitch_moment": {"mean": 10.0, "spread": 5.0,
                                                       "sigma": 5.0, "tau": 10.0}}},
    "sensor_noise": {"disturbances": {"sensor_noise": {"depth_std": 0.1, "pitch_std": 0.01,
                                                       "pitch_rate_std": 0.01,
                                                       "depth_bias_max": 0.1}}},
    "actuator_delay": {"disturbances": {"actuator_delay": {"steps": 2}}},
    "model_mismatch": {"model_mismatch": {"uniform": 0.1, "x_g": 0.005}},
}


def _all_together() -> dict:
    """Every family at once (the link-fault and disturbance fields merged)."""
    out: dict = {}
    for spec in FAMILIES.values():
        for key, sub in spec.items():
            if key in ("link_faults", "disturbances", "topology"):
                out.setdefault(key, {}).update(sub)
            else:
                out[key] = sub
    out["link_faults"]["isolation"] = "hold"
    return out


CASES = {**FAMILIES, "all": _all_together()}
BACKENDS = ["numpy", "auto"] if NUMBA_AVAILABLE else ["numpy"]


def _config(setup: dict, faults: dict) -> EnvConfig:
    # a *_faults scenario: only the family under test
    keys = {**dict.fromkeys(FAULT_KEYS), **faults}
    return EnvConfig.from_kwargs(**setup, **keys, episode_steps=4, episode_duration=None)


def _run(cfg: EnvConfig, backend: str) -> list[tuple[np.ndarray, np.ndarray]]:
    core = FleetCore(cfg, 2, backend=backend)
    res = core.reset(np.random.default_rng(7))
    out = [(res.obs.copy(), res.reward.copy())]
    rng = np.random.default_rng(11)
    for _ in range(6):  # past the 4-step episode: an autoreset on the way
        a = rng.uniform(-1.2, 1.2, (2, core.n_vehicles, core.action_dim))
        res = core.step(a)
        out.append((res.obs.copy(), res.reward.copy()))
        done = res.terminated | res.truncated
        if done.any():
            core.reset_into(res, np.random.default_rng(13), done)
            out.append((res.obs.copy(), res.reward.copy()))
    return out


@pytest.mark.parametrize("family", list(CASES))
@pytest.mark.parametrize("setup", list(SETUPS))
def test_every_setup_with_every_fault_family(setup, family):
    cfg = _config(SETUPS[setup], CASES[family])
    assert cfg.faults_enabled
    runs = {b: _run(cfg, b) for b in BACKENDS}
    for backend, steps in runs.items():
        for obs, rew in steps:
            assert np.isfinite(obs).all(), (backend, "obs")
            assert np.isfinite(rew).all(), (backend, "reward")
    ref = runs["numpy"]
    for backend, steps in runs.items():
        assert len(steps) == len(ref)
        for (o, r), (o0, r0) in zip(steps, ref):
            np.testing.assert_allclose(o, o0, rtol=1e-7, atol=1e-9, err_msg=backend)
            np.testing.assert_allclose(r, r0, rtol=1e-7, atol=1e-9, err_msg=backend)


@pytest.mark.parametrize("setup", list(SETUPS))
def test_every_setup_fault_free_on_both_backends(setup):
    """The baseline of the matrix: the setup with every fault off, both backends (the
    fused numba step)."""
    cfg = EnvConfig.from_kwargs(**SETUPS[setup], **dict.fromkeys(FAULT_KEYS),
                                episode_steps=4, episode_duration=None)
    assert not cfg.faults_enabled
    runs = {b: _run(cfg, b) for b in BACKENDS}
    for steps in runs.values():
        assert all(np.isfinite(o).all() and np.isfinite(r).all() for o, r in steps)
    for (o, r), (o0, r0) in zip(runs[BACKENDS[-1]], runs["numpy"]):
        np.testing.assert_allclose(o, o0, rtol=1e-7, atol=1e-9)
        np.testing.assert_allclose(r, r0, rtol=1e-7, atol=1e-9)


def test_the_matrix_covers_single_vehicle_star_and_every_scenario():
    assert {"single", "star4", "paper"} <= set(SETUPS)
    assert set(list_scenarios()) <= set(SETUPS)
    assert EnvConfig.from_kwargs(scenario="single").n_vehicles == 1
    assert EnvConfig.from_kwargs(**STAR4).slots_needed == 0
