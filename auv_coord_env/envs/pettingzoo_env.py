"""PettingZoo environment: one agent per vehicle, decentralised observations.

``parallel_env(**config)`` gives the :class:`AUVCoordParallelEnv`;
``env(**config)`` the AEC version (PettingZoo's ``parallel_to_aec`` wrapper, checking
each action as it is buffered, under the ``OrderEnforcingWrapper``).
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium
import numpy as np
from pettingzoo import AECEnv, ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec_wrapper
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from ..validation import check_seed
from .actions import agent_action, agent_actions
from .config import EnvConfig
from .core import FleetCore
from .infos import agent_infos
from .rendering import FleetRenderer, RendersWorld0
from .results import NonFiniteActions

__all__ = ["AUVCoordParallelEnv", "env", "parallel_env"]


def _build_config(config: EnvConfig | None, kwargs: dict[str, Any]) -> EnvConfig:
    if config is None:
        return EnvConfig.from_kwargs(**kwargs)
    if not isinstance(config, EnvConfig):
        raise TypeError(f"config: expected an EnvConfig, got {type(config).__name__}")
    return config.replace(**kwargs) if kwargs else config


class AUVCoordParallelEnv(RendersWorld0, ParallelEnv):
    """Coordinated depth control of an AUV fleet (Wang & Zhang 2018), one agent per vehicle.

    ## Description

    N vehicles fly in the vertical plane (surge, heave, pitch; a 3-DOF Fossen
    plant) and must reach the depth of a virtual leader v0 *as a formation*: each
    vehicle i hears only its in-neighbours j of the extended communication graph
    (row i of A*) and, if a*_i0 > 0, the desired depth z_d.  The paper's
    coordinated depth error ``z_tilde_i = z_i - sum_j a_ij z_j`` (z_0 = z_d)
    and the coordinated pitch error ``e_i = theta_i - sum_j a_ij theta_j``
    (theta_0 = 0) are what the agents minimise.  Each agent also broadcasts M
    message floats to its out-neighbours (the paper's controller needs each
    neighbour's pitch reference, which only that neighbour knows).  Agents are
    ``"auv_1" .. "auv_N"``; all terminate together.

    ## Action Space

    ``Box(-1, 1, (1 + M,), float32)`` per agent (``dtype="float64"``: float64; the
    physics computes in float64 either way).  ``a[0] * rudder_limit`` is the
    stern-plane command [rad] (+/-15 deg for the paper vehicle), held over the
    step; the actuator saturates it (and rate-limits it where the vehicle has a
    finite ``rudder_rate_limit``).  ``a[1:]`` is the message that the
    out-neighbours find in their next observation.  Out-of-range values are
    **clipped** to [-1, 1] (so an unclipped Gaussian policy may be used);
    a wrong shape, a missing agent or a non-finite value raises ``ValueError``
    naming the agent.

    ## Observation Space

    ``Box(low, high, (9 + K (7 + M),), float32)`` per agent (or ``dtype``), K = the graph's
    largest number of follower in-neighbours.  Layout
    (:class:`~auv_coord_env.envs.task.ObservationLayout`):

    ===========  ===========================================  =======  ==========
    index        quantity                                     unit     bounds
    ===========  ===========================================  =======  ==========
    0            own depth z (positive down)                  m        (-inf, inf)
    1            own pitch theta (nose up positive)           rad      (-inf, inf)
    2            own pitch rate q                             rad/s    (-inf, inf)
    3            own heave velocity w                         m/s      (-inf, inf)
    4            own surge velocity u                         m/s      (-inf, inf)
    5            hears the leader (a*_i0 > 0)                 flag     [0, 1]
    6            leader weight a_i0                           --       [0, 1]
    7            desired depth z_d (0 if not connected)       m        (-inf, inf)
    8            desired depth rate (0 if not connected)      m/s      (-inf, inf)
    9+kS+0       slot k valid                                 flag     [0, 1]
    9+kS+1       slot k weight a_ij                           --       [0, 1]
    9+kS+2       slot k age of the data (0: ideal links)      s        [0, inf)
    9+kS+3       neighbour depth z_j                          m        (-inf, inf)
    9+kS+4       neighbour depth rate                         m/s      (-inf, inf)
    9+kS+5       neighbour pitch theta_j                      rad      (-inf, inf)
    9+kS+6       neighbour pitch rate q_j                     rad/s    (-inf, inf)
    9+kS+7+m     neighbour's message float m (0 at reset)     --       [-1, 1]
    ===========  ===========================================  =======  ==========

    with S = 7 + M.  A vehicle that is not connected to v0 never sees z_d.

    ## Rewards

    Per agent and step, with ``c(y) = y / (1 + y)`` (quadratic near 0, < 1):
    ``r_i = -w_depth c((z_tilde_i / depth_error_scale)^2)
    - w_pitch c((e_i / pitch_error_scale)^2) - w_effort (delta_i / delta_max)^2
    - w_termination [episode terminated this step]``, evaluated on the true
    state after the step (delta: the actual rudder).  So a step costs at most
    ``w_depth + w_pitch + w_effort`` (1.3 by default).  With ``team_reward = l``
    the agent receives ``(1 - l) r_i + l mean_j r_j``.  The signed, weighted
    terms (before mixing) are ``infos[agent]["reward_depth"]``, ``["reward_pitch"]``,
    ``["reward_effort"]``, ``["reward_termination"]`` (and ``["reward_team_depth"]``,
    ``["reward_rudder_rate"]`` when their weights are non-zero; ``rich_infos=True``: the dict
    ``infos[agent]["reward_terms"]``).

    ## Starting State

    Level flight (w = q = theta = 0) at the cruise speed (or ``initial_speed``),
    vehicle i at along-track x = -(i - 1) ``along_track_spacing``, rudders 0,
    messages 0, at the depths ``initial_depths`` or drawn uniformly from
    ``initial_depth_range`` per vehicle at each reset (the env's seeded
    generator).

    ## Episode End

    Terminated (all agents) when any vehicle breaches the surface (z < 0),
    exceeds ``max_depth`` or ``max_pitch``, or its state becomes non-finite
    (``infos[agent]["termination_code"]``, a code of
    :data:`~auv_coord_env.envs.infos.TERMINATION_CODES`; ``rich_infos=True``:
    ``infos[agent]["termination_reason"]``, ``"surface"``, ``"max_depth"``,
    ``"max_pitch"``, ``"non_finite"``).  Truncated after ``episode_steps``
    control steps (default 300 s / 0.05 s = 6000).

    ## Arguments

    Keyword arguments are the keys of :class:`~auv_coord_env.envs.config.EnvConfig`
    (``preset`` first, e.g. ``"paper"``, ``"chain5"``); unknown keys raise
    ``TypeError``.  Alternatively pass ``config=EnvConfig(...)``.

    ``state()`` returns the global state for centralised critics: all plant
    states (N x 6: u, w, q, x, z, theta), rudders (N), messages (N x M), z_d,
    dz_d/dt and t.

    ## Version History

    * v0: initial version.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "name": "auv_coord_v1",
        "render_modes": ["rgb_array", "human"],
        "render_fps": 20,  # real time at the default control_dt = 0.05 s
        "is_parallelizable": True,
    }

    def __init__(self, config: EnvConfig | None = None, **kwargs: Any) -> None:
        self.config = _build_config(config, kwargs)
        self.render_mode = self.config.render_mode
        self.core = FleetCore(self.config, n_worlds=1)
        self.layout = self.core.layout
        n = self.core.n_vehicles
        self.possible_agents = [f"auv_{i + 1}" for i in range(n)]
        self.agents: list[str] = []
        low, high = self.layout.bounds()  # float64
        act_dim = self.core.action_dim
        self._act_shape = (act_dim,)
        # the spaces' dtype (float32 by default); the core computes in float64
        self._dtype = dtype = np.dtype(self.config.dtype)
        self._rich = self.config.rich_infos
        self._extra_terms = self.config.reward_weights.has_extra_terms
        # one space object per agent (seeded independently), returned as is every call
        self.observation_spaces = {
            a: gymnasium.spaces.Box(low.astype(dtype), high.astype(dtype), dtype=dtype)
            for a in self.possible_agents
        }
        self.action_spaces = {
            a: gymnasium.spaces.Box(-1.0, 1.0, shape=(act_dim,), dtype=dtype)
            for a in self.possible_agents
        }
        s_low = np.full(self.core.state_dim, -np.inf)
        s_low[-1] = 0.0  # time
        self.state_space = gymnasium.spaces.Box(s_low.astype(dtype), np.inf, dtype=dtype)
        self._full_act_shape = (n, act_dim)
        self._world_act_shape = (1, n, act_dim)
        self.np_random: np.random.Generator | None = None
        self._renderer: FleetRenderer | None = None

    # --------------------------------------------------------------- spaces
    def observation_space(self, agent: str) -> gymnasium.spaces.Box:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> gymnasium.spaces.Box:
        return self.action_spaces[agent]

    # ------------------------------------------------------------------ api
    def reset(
        self, seed: int | None = None, options: dict | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        """Start an episode.  ``seed`` re-seeds the env's generator; ``options`` is unused in v0."""
        if seed is not None or self.np_random is None:
            self.np_random = np.random.default_rng(check_seed(seed))
        snap = self.core.reset(self.np_random)
        self.agents = self.possible_agents[:]
        names = self.possible_agents
        obs = snap.obs[0].astype(self._dtype, copy=False)
        infos = dict(zip(names, agent_infos(snap, rich=self._rich, extra_terms=self._extra_terms)))
        if self.render_mode == "human":
            self.render()
        return {a: obs[i] for i, a in enumerate(names)}, infos

    def step(self, actions: dict[str, Any]):
        """Advance all vehicles by one control step; see the class docstring."""
        if not self.agents:
            raise RuntimeError("step() called after the episode ended (or before reset()): "
                               "call reset()")
        names = self.possible_agents
        buf = agent_actions(actions, names, self._act_shape[0])[None]  # (1, N, 1 + M)
        try:  # the core checks finiteness (free on its compiled path) before any change
            res = self.core.step(buf, check_finite=True)
        except NonFiniteActions as exc:
            bad = names[int(np.flatnonzero(~exc.finite[0])[0])]
            raise ValueError(
                f"action of agent {bad!r}: must be finite, got {actions[bad]!r}") from None
        term, trunc = res.terminated.item(0), res.truncated.item(0)  # Python bools
        observations = dict(zip(names, res.obs[0].astype(self._dtype, copy=False)))  # rows
        rewards = dict(zip(names, res.reward.tolist()[0]))
        terminations = dict.fromkeys(names, term)
        truncations = dict.fromkeys(names, trunc)
        infos = dict(zip(names, agent_infos(res, rich=self._rich, extra_terms=self._extra_terms)))
        if term or trunc:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, infos

    def state(self) -> np.ndarray:
        """Global state, shape ``state_space.shape``: x (N*6), rudder (N), message (N*M), z_d,
        dz_d/dt, t."""
        return self.core.global_state()[0].astype(self._dtype, copy=False)


def parallel_env(**config: Any) -> AUVCoordParallelEnv:
    """The parallel env; ``config``: the keys of :class:`~.config.EnvConfig`."""
    return AUVCoordParallelEnv(**config)


class _CheckedAEC(parallel_to_aec_wrapper):
    """PettingZoo's ``parallel_to_aec_wrapper`` that checks each action as it is buffered.

    The plain wrapper stores every agent's action and hands them all to the parallel
    env with the last agent's; a bad one was only found then and stayed in the buffer,
    so every later ``step`` raised until ``reset``.  Here a bad action raises at once,
    naming its agent, and is never buffered: the same agent may then act again.
    """

    def step(self, action: Any) -> None:
        agent = self.agent_selection
        if not (self.terminations[agent] or self.truncations[agent]):
            action = agent_action(agent, action, self.env.action_space(agent).shape,
                                  check_finite=True)
        try:
            super().step(action)
        except Exception:
            self._actions.pop(agent, None)  # nothing of a failed step is kept
            raise


def env(**config: Any) -> AECEnv:
    """The AEC env: the parallel env under a checking ``parallel_to_aec`` wrapper and the
    ``OrderEnforcingWrapper`` (what ``pettingzoo.utils.parallel_to_aec`` builds)."""
    return OrderEnforcingWrapper(_CheckedAEC(AUVCoordParallelEnv(**config)))
