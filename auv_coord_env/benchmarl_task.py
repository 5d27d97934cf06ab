"""The auv-coord env as a BenchMARL task (``docs/interop.md``).

Importing this module imports benchmarl and torchrl (BenchMARL pickles the task, so its
classes live at module level).  Use :func:`auv_coord_env.interop.benchmarl_task` or
``AUVCoordTask.AUV_COORD.get_task(config={...})``; the config holds
:class:`~auv_coord_env.envs.config.EnvConfig` keys.  Continuous actions only; the global
state (``parallel_env(...).state()``) is the ``"state"`` key for centralised critics.
"""

from __future__ import annotations

from typing import Any

from benchmarl.environments.common import Task, TaskClass
from torchrl.data import Composite
from torchrl.envs import EnvBase

from .envs.config import EnvConfig

__all__ = ["AUVCoordTask", "AUVCoordTaskClass"]


def _only(env: EnvBase, keep: str) -> Composite:
    """The per-group observation spec with only ``keep`` (and no global state)."""
    spec = env.observation_spec.clone()
    for group in env.group_map:
        for key in list(spec[group].keys()):
            if key != keep:
                del spec[group][key]
    if "state" in spec.keys():
        del spec["state"]
    return spec


class AUVCoordTaskClass(TaskClass):
    """The auv-coord env as a BenchMARL ``TaskClass`` (continuous actions only)."""

    def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: int | None,
                    device: Any) -> Any:
        if not continuous_actions:
            raise ValueError("continuous_actions: the auv-coord env has continuous actions "
                             "only (prefer_continuous_actions=True)")
        cfg = dict(self.config)
        EnvConfig.from_kwargs(**cfg)  # a bad key fails here, named, not in a worker
        return lambda: _torchrl_env(device, seed, cfg)

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return False

    def has_render(self, env: EnvBase) -> bool:
        return False

    def max_steps(self, env: EnvBase) -> int:
        return EnvConfig.from_kwargs(**dict(self.config)).n_steps

    def group_map(self, env: EnvBase) -> dict[str, list[str]]:
        return env.group_map

    def observation_spec(self, env: EnvBase) -> Composite:
        return _only(env, "observation")

    def info_spec(self, env: EnvBase) -> Composite | None:
        return _only(env, "info")

    def state_spec(self, env: EnvBase) -> Composite | None:
        return Composite({"state": env.observation_spec["state"].clone()})

    def action_spec(self, env: EnvBase) -> Composite:
        return env.full_action_spec

    def action_mask_spec(self, env: EnvBase) -> Composite | None:
        return None

    @staticmethod
    def env_name() -> str:
        return "auv_coord"


class AUVCoordTask(Task):
    """BenchMARL's enum of tasks: one member, the env with the config given."""

    AUV_COORD = None

    @staticmethod
    def associated_class() -> type[TaskClass]:
        return AUVCoordTaskClass


def _torchrl_env(device: str, seed: int | None, cfg: dict[str, Any]) -> EnvBase:
    """``interop.torchrl_env``'s wrapper, built here: ``interop.benchmarl_task`` imports
    this module, so this module does not import ``interop`` (no import circle)."""
    from torchrl.envs import PettingZooWrapper

    from .envs.pettingzoo_env import parallel_env

    return PettingZooWrapper(parallel_env(**cfg), return_state=True, use_mask=False,
                             categorical_actions=True, device=device, seed=seed)
