"""Gymnasium (single-agent) environments on the shared :class:`~.core.FleetCore` (B = 1).

* ``auv_coord_env/DepthControl-v1`` -> :class:`DepthControlEnv`: one vehicle
  that hears the virtual leader (preset ``"single"``).
* ``auv_coord_env/FleetDepthControl-v1`` -> :class:`FleetDepthControlEnv`: one
  centralised controller for all N vehicles (preset ``"paper"``).

v1: float32 spaces and flat numeric infos (``dtype``, ``rich_infos``); the ``-v0`` ids
are the same classes with ``dtype="float64", rich_infos=True`` and a TimeLimit
(:mod:`auv_coord_env.registration`).

Both use the observation layout, reward and termination of the multi-agent
env (:class:`~.pettingzoo_env.AUVCoordParallelEnv`), with ``message_dim = 0``:
a single controller that sees every vehicle has no use for a message channel.
"""

from __future__ import annotations

import warnings
from typing import Any, ClassVar

import gymnasium
import numpy as np

from ..validation import check_seed
from .actions import array_action
from .config import EnvConfig
from .core import FleetCore
from .infos import agent_infos, fleet_info
from .rendering import FleetRenderer, RendersWorld0
from .results import StepResult

__all__ = ["DepthControlEnv", "FleetDepthControlEnv", "rudder_only_config"]


def _warn_time_limit(spec: Any, cfg: EnvConfig) -> None:
    """Warn when ``gymnasium.make`` of a v0 id cuts the episode at its registered
    TimeLimit (``max_episode_steps``), shorter than the config's episode."""
    from ..registration import MAX_EPISODE_STEPS, V0_KWARGS

    if spec is None or not str(spec.id).endswith("-v0") or cfg.n_steps <= MAX_EPISODE_STEPS:
        return
    if any(spec.kwargs.get(k) != v for k, v in V0_KWARGS.items()):
        return  # not built from a v0 id's registration
    warnings.warn(
        f"{spec.id}: the episode lasts {cfg.n_steps} steps ({cfg.n_steps * cfg.control_dt:g} s)"
        f" but gymnasium.make wraps the env in the id's TimeLimit of {MAX_EPISODE_STEPS} "
        f"steps, which cuts it there unless max_episode_steps= was passed to make; the v1 "
        f"ids register no TimeLimit", UserWarning, stacklevel=3)


def rudder_only_config(owner: str, preset: str, config: EnvConfig | None,
                       kwargs: dict[str, Any]) -> EnvConfig:
    """The EnvConfig of a centralised (rudder-only) env: ``message_dim`` defaults to 0
    and must be 0; ``preset`` is the default preset."""
    if config is None:
        kwargs = {"preset": preset, "message_dim": 0, **kwargs}
        cfg = EnvConfig.from_kwargs(**kwargs)
    elif isinstance(config, EnvConfig):
        cfg = config.replace(**kwargs) if kwargs else config
    else:
        raise TypeError(f"config: expected an EnvConfig, got {type(config).__name__}")
    if cfg.message_dim != 0:
        raise ValueError(
            f"message_dim: {owner} is rudder-only (one controller sees every vehicle, so "
            f"there is no message channel); must be 0, got {cfg.message_dim}"
        )
    return cfg


class _OneWorldEnv(RendersWorld0, gymnasium.Env):
    """Shared shell: FleetCore with one world, rudder-only actions."""

    # a class constant here; gymnasium.Env annotates it as an instance attribute
    metadata: ClassVar[dict[str, Any]] = {  # type: ignore[misc]
        "render_modes": ["rgb_array", "human"], "render_fps": 20,
    }
    default_preset = "paper"

    def __init__(self, config: EnvConfig | None = None, **kwargs: Any) -> None:
        cfg = rudder_only_config(type(self).__name__, self.default_preset, config, kwargs)
        self._check(cfg)
        self.config = cfg
        self.render_mode = cfg.render_mode
        self.core = FleetCore(cfg, n_worlds=1)
        self.layout = self.core.layout
        self._dtype = np.dtype(cfg.dtype)  # of the spaces; the core computes in float64
        self._rich = cfg.rich_infos
        self._extra_terms = cfg.reward_weights.has_extra_terms
        self._limit_checked = False
        self._renderer: FleetRenderer | None = None

    def _check(self, cfg: EnvConfig) -> None:
        pass

    # hooks of the subclasses
    def _obs(self, snap: StepResult) -> np.ndarray:
        raise NotImplementedError

    def _info(self, snap: StepResult) -> dict[str, Any]:
        raise NotImplementedError

    def _reward(self, res: StepResult) -> float:
        raise NotImplementedError

    # ------------------------------------------------------------------ api
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode; ``seed`` re-seeds ``np_random``; ``options`` is unused in v0."""
        super().reset(seed=check_seed(seed))
        if not self._limit_checked:
            self._limit_checked = True
            _warn_time_limit(self.spec, self.config)
        snap = self.core.reset(self.np_random)
        if self.render_mode == "human":
            self.render()
        return self._obs(snap), self._info(snap)

    def step(self, action):
        # rudder-only: one float per vehicle (the action space's shape)
        a = array_action("action", action, (self.core.n_vehicles,), check_finite=True)
        res = self.core.step(a.reshape(1, self.core.n_vehicles, 1))
        if self.render_mode == "human":
            self.render()
        return (self._obs(res), self._reward(res), bool(res.terminated[0]),
                bool(res.truncated[0]), self._info(res))


class DepthControlEnv(_OneWorldEnv):
    """Depth control of one AUV that hears the virtual leader.

    ## Description

    The single-vehicle case of :class:`~.pettingzoo_env.AUVCoordParallelEnv`
    (preset ``"single"``: n_vehicles = 1, star graph, initial depth drawn from
    [5, 35] m, desired depth 20 m, 300 s).  Reach and hold z_d with the stern plane.

    ## Action Space

    ``Box(-1, 1, (1,), float64)``: ``a[0] * rudder_limit`` is the rudder command
    [rad]; values outside [-1, 1] are clipped; wrong shape or non-finite raise
    ``ValueError``.

    ## Observation Space

    ``Box(low, high, (9,), float64)``: indices 0-8 of the multi-agent layout
    (no neighbour slots):

    =====  ===================================  =======  ===========
    index  quantity                             unit     bounds
    =====  ===================================  =======  ===========
    0      depth z (positive down)              m        (-inf, inf)
    1      pitch theta (nose up positive)       rad      (-inf, inf)
    2      pitch rate q                         rad/s    (-inf, inf)
    3      heave velocity w                     m/s      (-inf, inf)
    4      surge velocity u                     m/s      (-inf, inf)
    5      hears the leader (always 1 here)     flag     [0, 1]
    6      leader weight a_10 (1)               --       [0, 1]
    7      desired depth z_d                    m        (-inf, inf)
    8      desired depth rate                   m/s      (-inf, inf)
    =====  ===================================  =======  ===========

    ## Rewards

    As the multi-agent env: ``-w_depth c((z - z_d)^2 / s_z^2) - w_pitch c(theta^2 /
    s_theta^2) - w_effort (delta / delta_max)^2`` per step, c(y) = y / (1 + y),
    and ``-w_termination`` once on early termination.

    ## Starting State

    Level flight at cruise speed, depth from ``initial_depth_range`` (or fixed
    ``initial_depths``), drawn from ``np_random``.

    ## Episode End

    Terminated on surface breach, ``max_depth``, ``max_pitch`` or a non-finite
    state (``info["termination_reason"]``); truncated after ``episode_steps``
    (6000 by default; the registered ``max_episode_steps`` is the same).

    ## Arguments

    The keys of :class:`~auv_coord_env.envs.config.EnvConfig`; ``n_vehicles``
    must stay 1 and ``message_dim`` 0.

    ## Version History

    * v0: initial version.
    """

    default_preset = "single"

    def __init__(self, config: EnvConfig | None = None, **kwargs: Any) -> None:
        super().__init__(config, **kwargs)
        low, high = self.layout.bounds()  # float64
        dt = self._dtype
        self.observation_space = gymnasium.spaces.Box(low.astype(dt), high.astype(dt), dtype=dt)
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, shape=(1,), dtype=self._dtype)

    def _check(self, cfg: EnvConfig) -> None:
        if cfg.n_vehicles != 1:
            raise ValueError(
                f"n_vehicles: DepthControlEnv has one vehicle, got {cfg.n_vehicles} (from "
                f"the config or scenario); for a fleet use auv_coord_env/FleetDepthControl-v1 "
                f"or parallel_env(...)"
            )

    def _obs(self, snap: StepResult) -> np.ndarray:
        return snap.obs[0, 0].astype(self._dtype, copy=False)

    def _info(self, snap: StepResult) -> dict[str, Any]:
        return agent_infos(snap, rich=self._rich, extra_terms=self._extra_terms)[0]

    def _reward(self, res: StepResult) -> float:
        return float(res.reward[0, 0])


class FleetDepthControlEnv(_OneWorldEnv):
    """Centralised control of an AUV fleet: one agent commands all N rudders.

    ## Description

    The scenario of :class:`~.pettingzoo_env.AUVCoordParallelEnv` (preset
    ``"paper"`` by default) driven by a single controller.  It sees every
    vehicle's decentralised observation, so ``message_dim`` is 0.

    ## Action Space

    ``Box(-1, 1, (N,), float64)``: ``a[i] * rudder_limit`` is vehicle i+1's
    rudder command [rad]; clipped to [-1, 1]; wrong shape or non-finite raise
    ``ValueError``.

    ## Observation Space

    ``Box(low, high, (N * D,), float64)``: the concatenation of the N agents'
    observations of the multi-agent env (each of length D = 9 + 7 K, layout
    :class:`~auv_coord_env.envs.core.ObservationLayout`), vehicle 1 first;
    ``obs.reshape(N, D)`` recovers them.

    ## Rewards

    The mean over vehicles of the multi-agent env's individual rewards
    (``info["agent_rewards"]``), so the per-step scale is the same.

    ## Starting State

    As the multi-agent env (``initial_depths`` or ``initial_depth_range``).

    ## Episode End

    As the multi-agent env; ``info["termination_reason"]``.

    ## Arguments

    The keys of :class:`~auv_coord_env.envs.config.EnvConfig`; ``message_dim``
    must be 0.

    ## Version History

    * v0: initial version.
    """

    def __init__(self, config: EnvConfig | None = None, **kwargs: Any) -> None:
        super().__init__(config, **kwargs)
        n, d = self.core.n_vehicles, self.layout.obs_dim
        low, high = self.layout.bounds()  # float64
        self.observation_space = gymnasium.spaces.Box(
            np.tile(low, n).astype(self._dtype), np.tile(high, n).astype(self._dtype),
            dtype=self._dtype
        )
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, shape=(n,), dtype=self._dtype)
        self._obs_shape = (n * d,)

    def _obs(self, snap: StepResult) -> np.ndarray:
        return snap.obs[0].reshape(self._obs_shape).astype(self._dtype, copy=False)

    def _info(self, snap: StepResult) -> dict[str, Any]:
        return fleet_info(snap, 0, rich=self._rich, extra_terms=self._extra_terms)

    def _reward(self, res: StepResult) -> float:
        return float(res.individual[0].mean())
