"""The project API that the RLlib engine uses, imported in this one place.

The env layer is being re-layered (``envs/``, ``scenario.py``, ``experiments/``); if a
module path moves, only these lines change.  Everything below is public and stable:
``EnvConfig.from_kwargs``, ``FleetCore(config, n_worlds)``, ``core.reset(rng, mask)``,
``core.step(actions)``, ``core.reset_into``, ``core.global_state()``, ``core.layout``,
``core.action_dim`` / ``core.obs_dim`` / ``core.state_dim``, ``TERMINATION_REASONS``,
``parallel_env``.
"""

from __future__ import annotations

from ... import parallel_env
from ...envs import TERMINATION_REASONS, EnvConfig, FleetCore, ObservationLayout
from ..config import MULTI_AGENT_ENV_ID, merge_env_kwargs, yaml_load

__all__ = [
    "MULTI_AGENT_ENV_ID",
    "TERMINATION_REASONS",
    "EnvConfig",
    "FleetCore",
    "ObservationLayout",
    "merge_env_kwargs",
    "parallel_env",
    "yaml_load",
]
