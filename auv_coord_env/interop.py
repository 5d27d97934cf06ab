"""Adapters for other libraries (``docs/interop.md``): TorchRL and BenchMARL.

* :func:`torchrl_env`: the PettingZoo env in TorchRL's ``PettingZooWrapper`` (one group
  ``"auv"`` of N agents, the global state as ``"state"``).
* :func:`supersuit_vec_env`: SuperSuit's parameter-sharing vector env for
  Stable-Baselines3, with the two things SuperSuit's own SB3 wrapper lacks: ``seed``
  (``PPO(..., seed=0)`` calls it) and truncation (``info["TimeLimit.truncated"]``, so
  that SB3 bootstraps a truncated episode instead of treating it as terminal).
* :func:`benchmarl_task`: a BenchMARL task for the env (continuous actions, a global
  state for centralised critics such as MAPPO's); the classes are in
  :mod:`auv_coord_env.benchmarl_task`, which imports benchmarl (BenchMARL pickles them).

They rely on the v1 defaults (float32 spaces, flat numeric infos): TorchRL turns every
info into a tensor and BenchMARL's networks are float32.  torchrl / benchmarl are
imported inside the functions (``pip install torch==2.13.0`` first, then
``pip install -e '.[interop]'``; BenchMARL as ``docs/interop.md`` says).
"""

from __future__ import annotations

from typing import Any

__all__ = ["benchmarl_task", "supersuit_vec_env", "torchrl_env"]


def torchrl_env(*, device: str = "cpu", seed: int | None = None, **config: Any) -> Any:
    """``torchrl.envs.PettingZooWrapper`` of ``parallel_env(**config)``.

    Parameters
    ----------
    device : str
        Device of the tensors.
    seed : int or None
        Seed of the first reset.
    **config
        Keys of :class:`~auv_coord_env.envs.config.EnvConfig`.
    """
    from torchrl.envs import PettingZooWrapper

    from .envs.pettingzoo_env import parallel_env

    return PettingZooWrapper(parallel_env(**config), return_state=True, use_mask=False,
                             categorical_actions=True, device=device, seed=seed)


def supersuit_vec_env(num_worlds: int = 1, **config: Any) -> Any:
    """``parallel_env(**config)`` through SuperSuit (``pettingzoo_env_to_vec_env_v1`` and
    ``concat_vec_envs_v1``: ``num_worlds`` copies, one sub-env per agent) as an SB3
    ``VecEnv`` that takes a seed and reports truncation.

    (The project's own :class:`~auv_coord_env.rl.vec_env.SharedPolicyVecEnv` does the
    same on the batched core, faster; this is the route for SuperSuit users.)
    """
    import numpy as np
    import supersuit as ss
    from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper

    from .envs.pettingzoo_env import parallel_env

    class _SeededSB3VecEnv(SB3VecEnvWrapper):
        """SuperSuit's SB3 wrapper plus ``seed`` and ``TimeLimit.truncated``."""

        _pending_seed: int | None = None

        def seed(self, seed: int | None = None) -> list[int | None]:
            # SB3 calls seed() and then reset(): the seed goes to that reset (world i
            # gets seed + i, as SuperSuit's ConcatVecEnv.reset does)
            self._pending_seed = seed
            return [None if seed is None else seed + i for i in range(self.num_envs)]

        def reset(self, seed: int | None = None, options: dict | None = None) -> Any:
            seed = self._pending_seed if seed is None else seed
            self._pending_seed = None
            observations, self.reset_infos = self.venv.reset(seed=seed, options=options)
            return observations

        def step_wait(self) -> Any:
            obs, rewards, terms, truncs, infos = self.venv.step_wait()
            for i, info in enumerate(infos):
                info["TimeLimit.truncated"] = bool(truncs[i] and not terms[i])
            return obs, rewards, np.logical_or(terms, truncs), infos

    vec = ss.pettingzoo_env_to_vec_env_v1(parallel_env(**config))
    concat = ss.concat_vec_envs_v1(vec, int(num_worlds), num_cpus=0, base_class="gymnasium")
    return _SeededSB3VecEnv(concat)


def benchmarl_task(**config: Any) -> Any:
    """A BenchMARL task for ``parallel_env(**config)``: ``AUVCoordTask.AUV_COORD`` of
    :mod:`auv_coord_env.benchmarl_task` with ``config`` (for
    ``benchmarl.experiment.Experiment(task=benchmarl_task(preset="paper"), ...)``)."""
    from .benchmarl_task import AUVCoordTask

    member: Any = AUVCoordTask.AUV_COORD  # an Enum member (declared as None, BenchMARL's way)
    return member.get_task(config=dict(config))
