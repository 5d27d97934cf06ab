"""auv-coord-env: coordinated depth control of AUV fleets (Wang & Zhang 2018).

The core (``dynamics``, ``graph``, ``comms``, ``control``, ``faults``, ``sim``,
``metrics``) is plain numpy, and importing it loads neither gymnasium, pettingzoo, torch
nor numba.  ``parallel_env`` / ``env`` build the PettingZoo environments; the Gymnasium
ids ``auv_coord_env/DepthControl-v1`` and ``auv_coord_env/FleetDepthControl-v1`` (and
their ``-v0`` forms, float64 spaces and nested infos) are registered as soon as both
this package and gymnasium are imported (:mod:`.registration`).
"""

from __future__ import annotations

from typing import Any

from .registration import register_envs, register_on_gymnasium_import

__version__ = "0.1.0"
__all__ = ["__version__", "env", "parallel_env", "register_envs"]

register_on_gymnasium_import()


def _pettingzoo_envs():
    try:
        from .envs import pettingzoo_env
    except ModuleNotFoundError as exc:
        if exc.name not in ("gymnasium", "pettingzoo"):
            raise
        raise ImportError(
            f"auv_coord_env.parallel_env / env need the 'envs' extra ({exc.name} is not "
            "installed): pip install 'auv-coord-env[envs]' (or pip install -e '.[envs]')"
        ) from exc
    return pettingzoo_env


def parallel_env(**config: Any):
    """The PettingZoo ParallelEnv; keys as in ``docs/environments.md``."""
    return _pettingzoo_envs().parallel_env(**config)


def env(**config: Any):
    """The PettingZoo AEC env (``parallel_to_aec`` of :func:`parallel_env`)."""
    return _pettingzoo_envs().env(**config)
