"""The project API that the RLlib engine uses, imported in this one place.

The env layer is being re-layered (``envs/``, ``scenario.py``, ``experiments/``); if a
module path moves, only these lines change.  What the engine uses of them is the public
API: ``EnvConfig.from_kwargs``, ``config.comm_graph.leader_connected``,
``FleetCore(config, n_worlds)``, ``core.reset(rng, mask)``, ``core.step(actions)`` (its
``obs``, ``reward``, ``terminated``, ``truncated``), ``core.global_state()``,
``core.layout`` (``ObservationLayout``), ``core.action_dim`` / ``obs_dim`` /
``state_dim`` / ``n_vehicles``; the shells' action parser
``envs.actions.agent_actions``; the SB3 side's config helpers (``rl/config.py``).  And the
plant's ``STATE_NAMES`` (the order of ``global_state``'s per-vehicle block).
"""

from __future__ import annotations

from ...dynamics.plant import STATE_NAMES
from ...envs import EnvConfig, FleetCore, ObservationLayout
from ...envs.actions import agent_actions
from ...validation import check_seed
from ..config import ACTIVATIONS, MULTI_AGENT_ENV_ID, merge_env_kwargs, yaml_load

__all__ = [
    "ACTIVATIONS",
    "MULTI_AGENT_ENV_ID",
    "STATE_NAMES",
    "EnvConfig",
    "FleetCore",
    "ObservationLayout",
    "agent_actions",
    "check_seed",
    "merge_env_kwargs",
    "yaml_load",
]
