"""Parameter sharing for stable-baselines3: B worlds x N agents as B * N SB3 sub-envs.

:class:`SharedPolicyVecEnv` runs the multi-agent env (``auv_coord_v0``) on one
:class:`~auv_coord_env.envs.core.FleetCore` with B worlds and presents every
*agent* as one sub-env of an SB3 :class:`~stable_baselines3.common.vec_env.VecEnv`,
so one policy is trained on the experience of all agents of all worlds.  Sub-env
``k = b * N + i`` is agent ``auv_{i+1}`` of world b; its observation is exactly the
PettingZoo observation of that agent (the same
:class:`~auv_coord_env.envs.core.ObservationLayout` vector, float64) and its
action is that agent's action, so a model trained here runs on
``parallel_env(...)`` unchanged.

Why not SuperSuit (``pettingzoo_env_to_vec_env_v1`` + ``concat_vec_envs_v1``): it
steps the worlds and builds the per-agent dicts in Python loops, its SB3 wrapper
drops the ``TimeLimit.truncated`` flag (SB3 then treats every 300 s time limit as a
real termination and does not bootstrap the value), and it is one more dependency
(with a compiled one of its own).  This adapter is ~100 lines over the batched core.

Autoreset is SB3's: when world b ends (all its agents together), the step returns
for each of its N sub-envs ``done = True``, ``infos[k]["terminal_observation"]``
(the final observation), ``infos[k]["TimeLimit.truncated"]`` (truncated and not
terminated) and ``infos[k]["termination_reason"]``; the returned observation is
the first one of the new episode (world b reset from the env's one generator).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn

from ..envs.actions import is_real_array
from ..envs.config import EnvConfig
from ..envs.core import FleetCore
from ..envs.task import TERMINATION_REASONS
from ..validation import check_seed

__all__ = ["SharedPolicyVecEnv"]


class SharedPolicyVecEnv(VecEnv):
    """B worlds of the multi-agent env as ``num_envs = B * N`` SB3 sub-envs.

    Parameters
    ----------
    n_worlds
        B >= 1 independent worlds, stepped together (no Python loop over worlds).
    config, **kwargs
        An :class:`~auv_coord_env.envs.config.EnvConfig` or its keys (as
        ``parallel_env(**kwargs)``; default preset ``"paper"``).

    Shapes: observations (B * N, obs_dim) float64, actions (B * N, 1 + M),
    rewards (B * N,) float32 (after the env's team mixing), dones (B * N,) bool.
    Seeding: ``seed(s)`` then ``reset()`` re-seeds the one generator with ``s``, so
    with B = 1 the initial state is that of ``parallel_env(...).reset(seed=s)``.
    """

    def __init__(self, n_worlds: int = 1, *, config: EnvConfig | None = None,
                 **kwargs: Any) -> None:
        if config is None:
            cfg = EnvConfig.from_kwargs(**kwargs)
        elif isinstance(config, EnvConfig):
            cfg = config.replace(**kwargs) if kwargs else config
        else:
            raise TypeError(f"config: expected an EnvConfig, got {type(config).__name__}")
        if cfg.render_mode is not None:
            raise ValueError(
                f"render_mode: SharedPolicyVecEnv is for training and does not render; "
                f"got {cfg.render_mode!r} (render with parallel_env instead)"
            )
        self.config = cfg
        self.core = FleetCore(cfg, n_worlds=n_worlds)
        self.layout = self.core.layout
        self.n_worlds, self.n_agents = self.core.n_worlds, self.core.n_vehicles
        self.render_mode = None
        self.np_random: np.random.Generator | None = None
        low, high = self.layout.bounds()
        # the spaces of one PettingZoo agent
        obs_space = gymnasium.spaces.Box(low, high, dtype=np.float64)
        act_space = gymnasium.spaces.Box(-1.0, 1.0, shape=(self.core.action_dim,),
                                         dtype=np.float64)
        self.num_envs = self.n_worlds * self.n_agents  # get_attr needs it in super().__init__
        super().__init__(self.num_envs, obs_space, act_space)
        self._actions: np.ndarray | None = None
        self._act_shape = (self.n_worlds, self.n_agents, self.core.action_dim)

    # ---------------------------------------------------------------- VecEnv
    def reset(self) -> np.ndarray:
        seed = self._seeds[0]
        if seed is not None or self.np_random is None:
            self.np_random = np.random.default_rng(check_seed(seed))
        snap = self.core.reset(self.np_random)
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return snap.obs.reshape(self.num_envs, -1)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        raw, self._actions = self._actions, None
        a = np.asarray(raw) if not isinstance(raw, (str, bytes)) else np.asarray([raw])
        if not is_real_array(a):  # the shells' rule (envs/actions.py): no str, complex
            raise ValueError(f"actions: expected real numbers (int or float), got dtype "
                             f"{a.dtype}")
        a = a.astype(np.float64, copy=False)
        if a.size != self.num_envs * self.core.action_dim:
            raise ValueError(
                f"actions: expected shape (num_envs, 1+M) = ({self.num_envs}, "
                f"{self.core.action_dim}), got {a.shape}"
            )
        a = a.reshape(self._act_shape)
        finite = np.isfinite(a).all(axis=-1).reshape(-1)
        if not finite.all():
            raise ValueError(
                f"actions: must be finite; non-finite in sub-env(s) "
                f"{np.flatnonzero(~finite).tolist()}"
            )
        res = self.core.step(a)
        n = self.n_agents
        obs = res.obs.reshape(self.num_envs, -1)
        rewards = res.reward.reshape(-1).astype(np.float32)
        done_world = res.terminated | res.truncated
        dones = np.repeat(done_world, n)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if done_world.any():
            time_limit = res.truncated & ~res.terminated
            for b in np.flatnonzero(done_world):  # only the worlds that just ended
                reason = TERMINATION_REASONS[int(res.reason[b])]
                for k in range(b * n, (b + 1) * n):
                    infos[k]["terminal_observation"] = obs[k].copy()
                    infos[k]["TimeLimit.truncated"] = bool(time_limit[b])
                    infos[k]["termination_reason"] = reason
            snap = self.core.reset(self.np_random, done_world)
            obs = obs.copy()
            obs[dones] = snap.obs.reshape(self.num_envs, -1)[dones]
        return obs, rewards, dones, infos

    def close(self) -> None:
        pass

    # all sub-envs share this one object: attributes and methods are its own
    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        value = getattr(self, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        if indices is not None and len(list(self._get_indices(indices))) != self.num_envs:
            raise ValueError("set_attr: the sub-envs share one world state; set all of them")
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
                   **method_kwargs: Any) -> list[Any]:
        result = getattr(self, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gymnasium.Wrapper],
                       indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None for _ in range(self.num_envs)]

    # ------------------------------------------------------------- helpers
    def sub_env(self, world: int, agent: int) -> int:
        """Index of agent ``agent`` (0-based, ``auv_{agent+1}``) of world ``world``."""
        if not (0 <= world < self.n_worlds and 0 <= agent < self.n_agents):
            raise IndexError(f"sub_env: world in [0, {self.n_worlds}), agent in "
                             f"[0, {self.n_agents}); got ({world}, {agent})")
        return world * self.n_agents + agent
