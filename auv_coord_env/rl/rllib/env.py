"""RLlib multi-agent envs over the batched core (Ray RLlib, new API stack).

Three pieces, from the smallest to the one that training uses:

* :class:`AUVCoordMultiAgentEnv` - one world as an RLlib ``MultiAgentEnv``
  (agents ``"auv_1" .. "auv_N"``, the observations and rewards of
  :func:`auv_coord_env.parallel_env` for the same seed and actions).  It works with
  RLlib's stock ``MultiAgentEnvRunner`` (``config.environment(AUVCoordMultiAgentEnv,
  env_config={...})``: a class, so remote env runners need no Gymnasium id) and passes
  ``check_multiagent_environments``.
* :class:`FleetVectorMultiAgentEnv` - B worlds in ONE :class:`~auv_coord_env.envs.FleetCore`
  as an RLlib ``VectorMultiAgentEnv``: one compiled ``core.step`` advances every world,
  and every agent of every world goes to RLlib.  World b is RLlib's sub-env b: it has
  its own ``MultiAgentEpisode`` with the agent ids of the single-world env, so a
  world that ends is reset on its own (``next_step`` autoreset, RLlib's mode: the step
  after the end ignores that world's actions, resets it and returns its first
  observation) and its episode return and length reach RLlib's metrics as with any
  vector env.  No agent id is ever renamed, and no RLlib episode spans several worlds.
* :class:`FleetEnvRunner` - RLlib's ``MultiAgentEnvRunner`` whose ``make_env`` builds the
  vector env above (``num_envs_per_env_runner`` = B worlds) instead of B copies of a
  single-world env stepped one after the other, and whose ``sample()`` works on the
  core's arrays (:mod:`.sampler`: one forward pass and one compiled step per env step,
  RLlib's episodes built at the end), falling back to RLlib's loop where that would not
  give the same episodes.

``env_config`` (RLlib's ``config.environment(env_config=...)``): the keys of
:class:`~auv_coord_env.envs.EnvConfig` (``preset`` first; unknown keys are errors) plus
``global_state`` (bool, default False): observations become
``Dict(obs=Box(obs_dim), state=Box(state_dim))`` with the world's ``core.global_state()``
beside each agent's own observation, for the centralised critic of
:class:`~.module.FleetPPOTorchModule` (the policy still acts on ``obs`` only).

Agent classes (:func:`agent_classes`): ``"leader_aware"`` for the vehicles that hear the
virtual leader v0 on the nominal graph (a*_i0 > 0, they observe z_d), ``"follower"`` for
the others; ``policies: by_class`` trains one policy per class.

Infos are empty dicts (RLlib does not need them; ``parallel_env`` has the per-agent
diagnostics).  Every random draw of a vector env comes from its one generator, seeded by
``reset(seed=...)`` (RLlib passes ``config.debugging(seed=S)`` + the env runner index).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from ray.rllib.env.env_context import EnvContext
from ray.rllib.env.multi_agent_env import MultiAgentEnv
from ray.rllib.env.multi_agent_env_runner import MultiAgentEnvRunner
from ray.rllib.env.vector.vector_multi_agent_env import VectorMultiAgentEnv

from ._api import EnvConfig, FleetCore, agent_actions, check_seed
from .sampler import ArraySampler, array_sampling_blocker

__all__ = [
    "AGENT_CLASSES",
    "ENV_CONFIG_KEYS",
    "AUVCoordMultiAgentEnv",
    "FleetEnvRunner",
    "FleetVectorMultiAgentEnv",
    "agent_classes",
    "agent_names",
    "split_env_config",
]

_log = logging.getLogger(__name__)

#: Keys of ``env_config`` beyond those of EnvConfig.
ENV_CONFIG_KEYS: tuple[str, ...] = ("global_state",)

#: The agent classes of ``policies: by_class`` (:func:`agent_classes`).
AGENT_CLASSES: tuple[str, ...] = ("leader_aware", "follower")


def split_env_config(env_config: Mapping[str, Any] | None) -> tuple[EnvConfig, bool]:
    """``(EnvConfig, global_state)`` from an RLlib ``env_config`` mapping (see module doc)."""
    kw = dict(env_config or {})
    global_state = kw.pop("global_state", False)
    if not isinstance(global_state, bool):
        raise TypeError(f"global_state: expected true or false, got {global_state!r}")
    if "render_mode" in kw and kw["render_mode"] is not None:
        raise ValueError("render_mode: the RLlib envs do not render; use parallel_env")
    return EnvConfig.from_kwargs(**kw), global_state


def agent_names(n_vehicles: int) -> list[str]:
    """``["auv_1", ..., "auv_N"]``: the agent ids of ``parallel_env``."""
    return [f"auv_{i + 1}" for i in range(n_vehicles)]


def agent_classes(config: EnvConfig) -> dict[str, str]:
    """Agent id -> class: ``"leader_aware"`` if the vehicle hears v0 on the nominal graph
    (a*_i0 > 0; it observes z_d), else ``"follower"``."""
    connected = np.asarray(config.comm_graph.leader_connected, dtype=bool)
    return {name: AGENT_CLASSES[0] if c else AGENT_CLASSES[1]
            for name, c in zip(agent_names(len(connected)), connected)}


def _spaces(core: FleetCore, names: list[str], global_state: bool
            ) -> tuple[dict[Any, gym.Space], dict[Any, gym.Space]]:
    """Per-agent observation and action spaces (one object shared by all agents)."""
    low, high = core.layout.bounds()
    obs: gym.Space = gym.spaces.Box(low, high, dtype=np.float64)
    if global_state:
        s_low = np.full(core.state_dim, -np.inf)
        s_low[-1] = 0.0  # time
        obs = gym.spaces.Dict({"obs": obs,
                               "state": gym.spaces.Box(s_low, np.inf, dtype=np.float64)})
    act = gym.spaces.Box(-1.0, 1.0, shape=(core.action_dim,), dtype=np.float64)
    return dict.fromkeys(names, obs), dict.fromkeys(names, act)


class _Worlds:
    """B worlds of one core and their RLlib dicts (shared by the two env classes)."""

    def __init__(self, config: EnvConfig, n_worlds: int, global_state: bool) -> None:
        self.config = config
        self.core = FleetCore(config, n_worlds)
        self.n_worlds = n_worlds
        self.names = agent_names(self.core.n_vehicles)
        self.global_state = global_state
        self.rng: np.random.Generator | None = None
        self.pending = np.zeros(n_worlds, dtype=bool)  # ended at the last step
        self._zeros = np.zeros((self.core.n_vehicles, self.core.action_dim))

    def seed(self, seed: int | None) -> None:
        if seed is not None or self.rng is None:
            self.rng = np.random.default_rng(check_seed(seed))

    def obs_dicts(self, obs: np.ndarray, worlds: Any) -> list[dict[str, Any]]:
        """Per world in ``worlds``: {agent: observation} (row views of ``obs``)."""
        names = self.names
        if not self.global_state:
            return [dict(zip(names, obs[b])) for b in worlds]
        state = self.core.global_state()
        return [{n: {"obs": o, "state": state[b]} for n, o in zip(names, obs[b])}
                for b in worlds]

    def actions(self, actions: list[Mapping[str, Any]]) -> np.ndarray:
        """(B, N, 1 + M) from one {agent: action} per world; worlds that wait for their
        autoreset (and send no actions) get zeros, which the reset discards."""
        names, zeros, pending = self.names, self._zeros, self.pending
        if len(actions) != self.n_worlds:
            raise ValueError(f"actions: expected one dict per world ({self.n_worlds}), got "
                             f"{len(actions)}")
        # the shells' parser (envs/actions.py): every message names the agent
        return np.stack([zeros if pending[b] else agent_actions(act, names,
                                                                  self.core.action_dim)
                         for b, act in enumerate(actions)])

    def step(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """One core step; worlds that ended at the last step are reset (next-step autoreset):
        their observation is the new first one, reward 0, not done."""
        res = self.core.step(a)
        obs, rew, term, trunc = res.obs, res.reward, res.terminated, res.truncated
        pending = self.pending
        if pending.any():
            snap = self.core.reset(self.rng, pending)
            obs = obs.copy()
            obs[pending] = snap.obs[pending]
            rew = np.where(pending[:, None], 0.0, rew)
            term, trunc = term & ~pending, trunc & ~pending
        self.pending = term | trunc
        return obs, rew, term, trunc


class AUVCoordMultiAgentEnv(MultiAgentEnv):
    """One world of the AUV fleet as an RLlib ``MultiAgentEnv`` (see the module docstring).

    Parameters
    ----------
    config
        RLlib's ``env_config``: EnvConfig keys plus ``global_state`` (an
        ``EnvContext`` is a dict).  Alternatively keyword arguments.

    The same observations (float64 Box, :class:`~auv_coord_env.envs.ObservationLayout`)
    and rewards as ``parallel_env(**config)`` after ``reset(seed=s)`` and the same
    actions; all agents end together (``"__all__"``).
    """

    metadata = {"render_modes": []}  # noqa: RUF012 (gymnasium API: a class dict)

    def __init__(self, config: Mapping[str, Any] | None = None, **kwargs: Any) -> None:
        env_config = {**dict(config or {}), **kwargs}
        cfg, global_state = split_env_config(env_config)
        self._w = _Worlds(cfg, 1, global_state)
        self.env_config = cfg
        self.core = self._w.core
        names = self._w.names
        self.possible_agents = list(names)
        self.agents = list(names)
        self.observation_spaces, self.action_spaces = _spaces(self.core, names, global_state)
        super().__init__()
        self._ended = True

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode; ``seed`` re-seeds the env's generator (as ``parallel_env``)."""
        self._w.seed(seed)
        snap = self.core.reset(self._w.rng)
        self._w.pending[:] = False
        self._ended = False
        self.agents = list(self.possible_agents)
        return self._w.obs_dicts(snap.obs, (0,))[0], {}

    def step(self, action_dict: Mapping[Any, Any]):
        if self._ended:
            raise RuntimeError("step() called after the episode ended (or before reset()): "
                               "call reset()")
        if len(action_dict) != len(self.possible_agents):
            unknown = sorted(set(action_dict) - set(self.possible_agents), key=str)
            if unknown:
                raise ValueError(f"actions: unknown agent(s) {unknown}; agents: "
                                 f"{self.possible_agents}")
        obs, rew, term, trunc = self._w.step(self._w.actions([action_dict]))
        names = self.possible_agents
        t, tr = bool(term[0]), bool(trunc[0])
        self._ended = t or tr
        return (self._w.obs_dicts(obs, (0,))[0], dict(zip(names, rew[0].tolist())),
                {**dict.fromkeys(names, t), "__all__": t},
                {**dict.fromkeys(names, tr), "__all__": tr}, {})

    def state(self) -> np.ndarray:
        """The global state of the world, ``core.global_state()[0]``."""
        return self.core.global_state()[0]


class FleetVectorMultiAgentEnv(VectorMultiAgentEnv):
    """B worlds of one core as RLlib's vector multi-agent env (see the module docstring).

    Parameters
    ----------
    config
        ``env_config`` (EnvConfig keys plus ``global_state``).
    num_worlds
        B >= 1: the env runner's ``num_envs_per_env_runner``.

    ``envs`` holds, for RLlib's per-sub-env look-ups (spaces, agent ids, random actions,
    the env check), one single-world :class:`AUVCoordMultiAgentEnv` B times; it is never
    stepped by the runner.
    """

    def __init__(self, config: Mapping[str, Any] | None = None, num_worlds: int = 1) -> None:
        if isinstance(num_worlds, bool) or not isinstance(num_worlds, (int, np.integer)) \
                or num_worlds < 1:
            raise ValueError(f"num_worlds: must be an integer >= 1, got {num_worlds!r}")
        cfg, global_state = split_env_config(config)
        self.num_envs = int(num_worlds)
        self._w = _Worlds(cfg, self.num_envs, global_state)
        self.core = self._w.core
        self.env_config = cfg
        self.names = self._w.names
        self.single_env = AUVCoordMultiAgentEnv(config)
        self.envs = [self.single_env] * self.num_envs
        # (RLlib types these with AgentID = Hashable on the env, str on the vector env)
        self.single_observation_spaces = self.single_env.observation_spaces  # type: ignore
        self.single_action_spaces = self.single_env.action_spaces  # type: ignore
        self.single_observation_space = gym.spaces.Dict(self.single_observation_spaces)
        self.single_action_space = gym.spaces.Dict(self.single_action_spaces)
        self.metadata = {"autoreset_mode": "next_step"}
        names = self.names
        self._not_done = {**dict.fromkeys(names, False), "__all__": False}
        self._done = {**dict.fromkeys(names, True), "__all__": True}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Reset every world; ``seed`` (an int) seeds the one generator of all B worlds."""
        if seed is not None and not isinstance(seed, (int, np.integer)):
            raise TypeError(f"seed: expected an int or None, got {type(seed).__name__}")
        self._w.seed(seed)
        snap = self.core.reset(self._w.rng)
        self._w.pending[:] = False
        return (self._w.obs_dicts(snap.obs, range(self.num_envs)),
                [{} for _ in range(self.num_envs)])

    def step(self, actions: list[Mapping[str, Any]]):  # type: ignore[override]
        """One compiled step of all B worlds: ``actions`` is one {agent: action} per world
        (empty for a world that ended at the last step: it is reset now)."""
        if len(actions) != self.num_envs:
            raise ValueError(f"actions: expected one dict per world ({self.num_envs}), "
                             f"got {len(actions)}")
        obs, rew, term, trunc = self._w.step(self._w.actions(actions))
        names, B = self.names, self.num_envs
        rew_l = rew.tolist()
        term_l, trunc_l = term.tolist(), trunc.tolist()
        not_done, done = self._not_done, self._done
        return (self._w.obs_dicts(obs, range(B)),
                [dict(zip(names, r)) for r in rew_l],
                [done.copy() if t else not_done.copy() for t in term_l],
                [done.copy() if t else not_done.copy() for t in trunc_l],
                [{} for _ in range(B)])

    # -- the array interface of FleetEnvRunner's array sampling (sampler.py) ----------
    @property
    def global_state(self) -> bool:
        """Whether observations carry the world's global state (``Dict(obs, state)``)."""
        return self._w.global_state

    def reset_arrays(self, seed: int | None = None
                     ) -> tuple[np.ndarray, np.ndarray | None]:
        """:meth:`reset` as arrays: observations (B, N, obs_dim) and, with
        ``global_state``, the states (B, state_dim) (else None)."""
        if seed is not None and not isinstance(seed, (int, np.integer)):
            raise TypeError(f"seed: expected an int or None, got {type(seed).__name__}")
        self._w.seed(seed)
        snap = self.core.reset(self._w.rng)
        self._w.pending[:] = False
        return snap.obs, (self.core.global_state() if self.global_state else None)

    def step_arrays(self, actions: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`step` as arrays: ``actions`` (B, N, action_dim) -> observations
        (B, N, obs_dim), rewards (B, N), terminated (B,), truncated (B,).  The rows of a
        world that ended at the last step are ignored (it is reset now)."""
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (self.num_envs, len(self.names), self.core.action_dim):
            raise ValueError(f"actions: expected shape (B, N, action_dim) = ({self.num_envs}, "
                             f"{len(self.names)}, {self.core.action_dim}), got {a.shape}")
        if not np.isfinite(a[~self._w.pending]).all():
            bad = np.argwhere(~np.isfinite(a).all(axis=-1) & ~self._w.pending[:, None])[0]
            raise ValueError(f"actions: must be finite; world {bad[0]}, agent "
                             f"{self.names[bad[1]]!r} got {a[tuple(bad)].tolist()}")
        if self._w.pending.any():
            a = np.where(self._w.pending[:, None, None], 0.0, a)
        return self._w.step(a)

    def render(self):
        raise NotImplementedError("FleetVectorMultiAgentEnv does not render; use parallel_env")

    def close_extras(self, **kwargs: Any) -> None:
        self.single_env.close()


class _EnvStepFailed(Exception):
    """An env step of the array path failed (the original error is ``__cause__``)."""


class _Counts:
    """Sampled-step counters of one ``sample()`` call (:class:`FleetEnvRunner`)."""

    def __init__(self) -> None:
        self.env = 0
        self.episodes = 0
        self.agents: dict[Any, int] = {}
        self.modules: dict[Any, int] = {}

    def add(self, env_steps: int, episodes: int, agent_steps: Any) -> None:
        """Add env steps, ended episodes and ``(agent, module, steps)`` triples."""
        self.env += env_steps
        self.episodes += episodes
        for aid, mid, n in agent_steps:
            self.agents[aid] = self.agents.get(aid, 0) + n
            self.modules[mid] = self.modules.get(mid, 0) + n


class FleetEnvRunner(MultiAgentEnvRunner):
    """``MultiAgentEnvRunner`` that steps ``num_envs_per_env_runner`` worlds in one
    :class:`FleetVectorMultiAgentEnv` (``config.env_runners(env_runner_cls=FleetEnvRunner)``).

    ``config.env`` is ignored (any value, e.g. the class itself); the worlds come from
    ``config.env_config``.  Unless ``disable_env_checking``, RLlib's
    ``check_multiagent_environments`` runs on the single-world env.

    The sampled-step counters (env, episodes, per agent, per module) are added up during
    a ``sample()`` call and logged once at its end, with the same totals: RLlib's
    runner logs them per world and agent at every step (2 + 4 N ``log_value`` calls per
    world-step, ~30 % of a 64-world runner's time in a profile).

    ``sample(num_timesteps=...)`` runs on arrays (:mod:`.sampler`): one forward pass per
    module and one compiled env step per step of all B worlds, the episode chunks built
    at the end.  What the array path does not reproduce
    (:func:`~.sampler.array_sampling_blocker`: ``num_episodes``, random actions, user
    connectors, ...) takes RLlib's own loop (``last_sampling`` says which ran);
    ``array_sampling = False`` (a class or instance attribute) forces RLlib's loop.
    """

    #: Sample on arrays where that reproduces RLlib's loop (False: always RLlib's loop).
    array_sampling: bool = True

    # What the array sampler reads of RLlib's runner state (MultiAgentEnvRunner's own
    # attributes, read here in the subclass: ray 2.x names them so).
    @property
    def connector_pipelines(self) -> tuple[Any, Any]:
        """RLlib's (env-to-module, module-to-env) connector pipelines of this runner."""
        return self._env_to_module, self._module_to_env

    @property
    def callback_objects(self) -> list[Any]:
        """The runner's RLlib callback objects (``config.callbacks_class`` instances)."""
        return list(self._callbacks)

    @property
    def weights_seq_no(self) -> int:
        """The sequence number of the module weights (stored with every sampled step)."""
        return int(self._weights_seq_no)

    def _increase_sampled_metrics(self, num_steps: int, next_obs: Mapping[str, Any],
                                  episode: Any) -> int:
        self.__dict__.setdefault("_counts", _Counts()).add(
            num_steps, int(episode.is_done),
            ((aid, episode.module_for(aid), 1) for aid in next_obs))
        return num_steps

    def _sample(self, *, num_timesteps: int | None = None, num_episodes: int | None = None,
                explore: bool, random_actions: bool = False, force_reset: bool = False
                ) -> Any:
        """Array sampling (:mod:`.sampler`) where it reproduces RLlib's loop, else RLlib's
        loop; switching from one to the other resets the worlds."""
        blocker = (array_sampling_blocker(self, num_timesteps=num_timesteps,
                                          random_actions=random_actions)
                   if self.array_sampling else "array_sampling off")
        self.__dict__["last_sampling"] = "rllib" if blocker else "arrays"
        try:
            if blocker is None:
                assert num_timesteps is not None
                return self._sample_arrays(num_timesteps, explore, force_reset)
            if self.__dict__.pop("_arrays", None) is not None:
                force_reset = True  # RLlib's episodes do not know the array path's worlds
            return super()._sample(num_timesteps=num_timesteps, num_episodes=num_episodes,
                                   explore=explore, random_actions=random_actions,
                                   force_reset=force_reset)
        finally:
            self._flush_counts()

    # -- the array path's env calls, timed and failure-handled as RLlib's _try_env_* -------
    def array_env_reset(self, seed: int | None) -> tuple[np.ndarray, np.ndarray | None]:
        """``env.reset_arrays(seed)`` under RLlib's env reset timer."""
        from ray.rllib.utils.metrics import ENV_RESET_TIMER

        assert isinstance(self.env, FleetVectorMultiAgentEnv)
        with self.metrics.log_time(ENV_RESET_TIMER):
            return self.env.reset_arrays(seed)

    def array_env_step(self, actions: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``env.step_arrays(actions)`` under RLlib's env step timer and step counter; a
        failure is counted (``num_env_step_failures``) and raised as :class:`_EnvStepFailed`."""
        from ray.rllib.env.env_runner import NUM_ENV_STEP_FAILURES_LIFETIME
        from ray.rllib.utils.metrics import ENV_STEP_TIMER

        assert isinstance(self.env, FleetVectorMultiAgentEnv)
        try:
            with self.metrics.log_time(ENV_STEP_TIMER):
                res = self.env.step_arrays(actions)
        except Exception as e:
            self.metrics.log_value(NUM_ENV_STEP_FAILURES_LIFETIME, 1, reduce="lifetime_sum")
            raise _EnvStepFailed from e
        self._log_env_steps(metric=self._metrics_num_try_env_step, num_steps=1)
        return res

    def _sample_arrays(self, num_timesteps: int, explore: bool, force_reset: bool) -> Any:
        sampler = self.__dict__.get("_arrays")
        if sampler is None or force_reset or self._needs_initial_reset:
            sampler = self.__dict__["_arrays"] = ArraySampler(self)
            # RLlib seeds the env at the first reset only (and after num_episodes sampling)
            sampler.reset(self._seed if self._needs_initial_reset else None)
            self._needs_initial_reset = False
            self._ongoing_episodes_for_metrics.clear()
        try:
            episodes = sampler.sample(num_timesteps, explore)
        except _EnvStepFailed as failed:
            # as RLlib's _try_env_step: recreate the env and sample again from fresh
            # episodes, or give up with a RuntimeError; the failed sample's steps are dropped
            self.__dict__.pop("_arrays", None)
            cause = failed.__cause__
            if not self.config.restart_failed_sub_environments:
                _log.exception("FleetEnvRunner: environment step failed and "
                               "'config.restart_failed_sub_environments' is False: %s", cause)
                raise RuntimeError(f"environment step failed: {cause!r}") from cause
            _log.exception("FleetEnvRunner: environment step failed; recreating the env and "
                           "resetting its worlds: %s", cause)
            self.make_env()
            return self._sample_arrays(num_timesteps, explore, force_reset=True)
        # the counters, from the chunks (len: the steps of a chunk, its lookback excluded)
        c = self.__dict__.setdefault("_counts", _Counts())
        env_steps = c.env
        for ep in episodes:
            c.add(len(ep), int(ep.is_done), ((aid, sa.module_id, len(sa))
                                              for aid, sa in ep.agent_episodes.items()))
            if ep.is_done:
                self._done_episodes_for_metrics.append(ep)
            else:
                self._ongoing_episodes_for_metrics[ep.id_].append(ep)
            if self.episodes_to_numpy:
                ep.to_numpy()
        if c.env > env_steps:
            self._log_env_steps(metric=self._metrics_num_env_steps_sampled,
                                num_steps=c.env - env_steps)
        return episodes

    def _flush_counts(self) -> None:
        from ray.rllib.utils import metrics as m

        c = self.__dict__.pop("_counts", None)
        if c is None:
            return
        log = self.metrics.log_value
        if c.env:
            log(m.NUM_ENV_STEPS_SAMPLED, c.env, reduce="sum")
            log(m.NUM_ENV_STEPS_SAMPLED_LIFETIME, c.env, reduce="lifetime_sum",
                with_throughput=True)
        if c.episodes:
            log(m.NUM_EPISODES, c.episodes, reduce="sum")
            log(m.NUM_EPISODES_LIFETIME, c.episodes, reduce="lifetime_sum")
        for aid, n in c.agents.items():
            log((m.NUM_AGENT_STEPS_SAMPLED, str(aid)), n, reduce="sum")
            log((m.NUM_AGENT_STEPS_SAMPLED_LIFETIME, str(aid)), n, reduce="lifetime_sum")
        for mid, n in c.modules.items():
            log((m.NUM_MODULE_STEPS_SAMPLED, mid), n, reduce="sum")
            log((m.NUM_MODULE_STEPS_SAMPLED_LIFETIME, mid), n, reduce="lifetime_sum")

    def make_env(self) -> None:
        from ray.rllib.callbacks.utils import make_callback
        from ray.rllib.utils.pre_checks.env import check_multiagent_environments

        if self.env is not None:
            self.env.close()
            self.env = None
        env_ctx = self.config.env_config
        if not isinstance(env_ctx, EnvContext):
            env_ctx = EnvContext(env_ctx, worker_index=self.worker_index,
                                 num_workers=self.config.num_env_runners,
                                 remote=self.config.remote_worker_envs)
        self.env = FleetVectorMultiAgentEnv(dict(env_ctx), self.config.num_envs_per_env_runner)
        self.__dict__.pop("_arrays", None)  # the array sampler of the old env
        self.num_envs = self.env.num_envs
        if not self.config.disable_env_checking:
            check_multiagent_environments(self.env.single_env)
        self._needs_initial_reset = True
        make_callback(
            "on_environment_created",
            callbacks_objects=self._callbacks,
            callbacks_functions=self.config.callbacks_on_environment_created,
            kwargs={"env_runner": self, "metrics_logger": self.metrics,
                    "env": self.env.unwrapped, "env_context": env_ctx},
        )
