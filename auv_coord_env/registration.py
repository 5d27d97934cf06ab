"""Gymnasium registration of the environments (called on ``import auv_coord_env``).

A no-op when gymnasium is not installed, so the core package works without it.
Entry points are strings: nothing of the envs is imported until ``make``.
"""

from __future__ import annotations

__all__ = ["ENV_IDS", "register_envs"]

#: id -> (entry point, vector entry point or None, preset that sets the default length)
_SPECS: dict[str, tuple[str, str | None, str]] = {
    "auv_coord_env/DepthControl-v0": (
        "auv_coord_env.envs.gym_envs:DepthControlEnv", None, "single",
    ),
    "auv_coord_env/FleetDepthControl-v0": (
        "auv_coord_env.envs.gym_envs:FleetDepthControlEnv",
        "auv_coord_env.envs.vector_env:FleetVectorEnv",
        "paper",
    ),
}

#: The registered Gymnasium ids.
ENV_IDS: tuple[str, ...] = tuple(_SPECS)


def register_envs() -> None:
    """Register every id in :data:`ENV_IDS` (idempotent; no-op without gymnasium).

    ``max_episode_steps`` is the default episode length of the env's preset
    (300 s / 0.05 s = 6000 steps).  The envs also truncate at their own
    ``episode_steps``, so the shorter of the two ends an episode.
    """
    try:
        import gymnasium
    except ImportError:
        return
    from .envs.config import EnvConfig

    for env_id, (entry, vector_entry, preset) in _SPECS.items():
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=env_id,
            entry_point=entry,
            vector_entry_point=vector_entry,
            max_episode_steps=EnvConfig.from_kwargs(preset=preset).n_steps,
        )
