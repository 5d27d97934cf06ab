"""Gymnasium registration of the environments.

:func:`register_envs` registers every id of :data:`ENV_IDS` with entry-point strings
(nothing of the envs is imported until ``gymnasium.make``) and needs nothing of the
package but this module.  ``import auv_coord_env`` calls it at once when gymnasium is
already imported, and otherwise right after gymnasium's own import finishes (a one-shot
import hook), so that ``import auv_coord_env.dynamics`` stays light (no gymnasium) and
``gymnasium.make("auv_coord_env/...")`` works in either import order.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import importlib.util
import sys
from types import ModuleType

__all__ = ["ENV_IDS", "MAX_EPISODE_STEPS", "V0_KWARGS", "register_envs",
           "register_on_gymnasium_import"]

#: ``max_episode_steps`` (the TimeLimit) of the v0 ids: the presets' 300 s / 0.05 s (a
#: test checks this against the presets' configs).  The v1 ids register no TimeLimit: the
#: envs truncate themselves at their ``episode_steps`` / ``episode_duration``, so that
#: ``gymnasium.make(id, episode_duration=400)`` is not cut at 6000 steps.
MAX_EPISODE_STEPS = 6000

_DEPTH = ("auv_coord_env.envs.gym_envs:DepthControlEnv", None)
_FLEET = ("auv_coord_env.envs.gym_envs:FleetDepthControlEnv",
          "auv_coord_env.envs.vector_env:FleetVectorEnv")
#: What the v0 ids keep: float64 spaces and the nested infos (``reward_terms``,
#: ``termination_reason``), so that models trained on them still load and fly.
V0_KWARGS: dict[str, object] = {"dtype": "float64", "rich_infos": True}

#: id -> (entry point, vector entry point or None, default kwargs, max_episode_steps).
#: v1: float32 spaces and flat numeric infos (the EnvConfig defaults), no TimeLimit
#: (docs/environments.md, "Versions").
_SPECS: dict[str, tuple[str, str | None, dict[str, object], int | None]] = {
    "auv_coord_env/DepthControl-v1": (*_DEPTH, {}, None),
    "auv_coord_env/FleetDepthControl-v1": (*_FLEET, {}, None),
    "auv_coord_env/DepthControl-v0": (*_DEPTH, V0_KWARGS, MAX_EPISODE_STEPS),
    "auv_coord_env/FleetDepthControl-v0": (*_FLEET, V0_KWARGS, MAX_EPISODE_STEPS),
}

#: The registered Gymnasium ids.
ENV_IDS: tuple[str, ...] = tuple(_SPECS)


def register_envs() -> None:
    """Register every id in :data:`ENV_IDS` (idempotent; a no-op without gymnasium).

    The envs truncate at their own ``episode_steps``; with a TimeLimit (the v0 ids, or
    ``max_episode_steps=`` given to ``make``) the shorter of the two ends an episode, and
    the envs warn when the TimeLimit is the shorter (``make("...-v0",
    episode_duration=400)``: 8000 steps, cut at 6000).
    """
    try:
        import gymnasium
    except ImportError:
        return
    for env_id, (entry, vector_entry, kwargs, max_steps) in _SPECS.items():
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(id=env_id, entry_point=entry, vector_entry_point=vector_entry,
                           max_episode_steps=max_steps, kwargs=dict(kwargs))


class _AfterGymnasium(importlib.abc.MetaPathFinder):
    """One-shot import hook: calls :func:`register_envs` once gymnasium is imported."""

    def find_spec(self, name: str, path: object = None, target: object = None
                  ) -> importlib.machinery.ModuleSpec | None:
        if name != "gymnasium":
            return None
        if self in sys.meta_path:
            sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)  # the real finders, without this one
        loader = None if spec is None else spec.loader
        if loader is None or not hasattr(loader, "exec_module"):
            return spec
        run = loader.exec_module

        def exec_module(module: ModuleType) -> None:
            run(module)
            register_envs()

        loader.exec_module = exec_module  # type: ignore[method-assign]
        return spec


def register_on_gymnasium_import() -> None:
    """Register now if gymnasium is imported, else as soon as it is (see the module
    docstring); what ``import auv_coord_env`` does."""
    if "gymnasium" in sys.modules:
        register_envs()
    elif not any(isinstance(f, _AfterGymnasium) for f in sys.meta_path):
        sys.meta_path.insert(0, _AfterGymnasium())
