"""Array sampling for :class:`~.env.FleetEnvRunner`: RLlib episodes built from the core's arrays.

RLlib's ``MultiAgentEnvRunner`` handles every agent of every world at every step in
Python: the env-to-module connectors gather each agent's last observation from its
episode, the module-to-env connectors split the batched actions into one dict per world,
and ``MultiAgentEpisode.add_env_step`` files each agent's step.  With B worlds of N
agents in one :class:`~auv_coord_env.envs.FleetCore` that bookkeeping, not the env or the
network, is the runner's cost (``benchmarks/RESULTS.md``, "RLlib sampling").

:class:`ArraySampler` does the same work on arrays.  Per env step: one forward pass per
module over the rows (world-major, agents in id order) of the worlds that act, the
actions drawn from the module's action distribution exactly as RLlib's ``GetActions``
does (``from_logits``, ``sample``, ``logp``; ``to_deterministic`` when not exploring),
RLlib's action unsquashing or clipping when the config asks for it, and one compiled
step of all B worlds (next-step autoreset, as :class:`~.env.FleetVectorMultiAgentEnv`).
The steps are kept as (B, N, ...) arrays.  At the end of ``sample()`` each world's data
becomes RLlib episode chunks through RLlib's own public constructor
``MultiAgentEpisode(observations=..., actions=..., rewards=..., extra_model_outputs=...,
len_lookback_buffer=..., env_t_started=..., agent_t_started=..., agent_episode_ids=...)``,
with what ``MultiAgentEnvRunner`` would have put there: the same episode ids across
chunks, a lookback of one step (``episode_lookback_horizon`` = 1, RLlib's default) in a
continuing chunk, the modules of a world's new episode from the step that reset it, every
column the module returned plus the sampled actions' log-likelihoods and the weights'
sequence number as ``extra_model_outputs``, done chunks first (in the order they ended),
then the ongoing ones (world order), and the chunks filed for RLlib's episode metrics.
So the learner's connectors (GAE, the value targets) get the episodes they would get
from RLlib's runner (tests/test_rllib_sampler.py compares the two field by field).

What is not reproduced, so :meth:`FleetEnvRunner._sample` falls back to RLlib's loop
(:func:`array_sampling_blocker`): ``num_episodes`` sampling, random actions, user
connectors in either pipeline (pieces that are not RLlib's defaults, or the defaults
switched off), stateful modules, per-episode callbacks (``on_episode_created/start/step/
end``, as callables or methods of a callbacks class: they need the episode object at
every step), an ``episode_lookback_horizon`` other than 1, and GPU env runners (the
batches are built on the CPU).  A failed env step is handled as RLlib's
``_try_env_step`` handles it (``num_env_step_failures`` logged; with
``restart_failed_sub_environments`` the env is recreated and the sample taken again
from fresh episodes, else ``RuntimeError``), but the failed sample's steps are dropped
whole, where RLlib's loop keeps the episodes that had ended before the failure.  Not
logged on the array path: the per-step timers of the connectors and of the module's
forward pass and the connectors' episode-length counters; the env step and reset timers
are.  The order of the rows
in a module's batch is world-major, agents in id order; RLlib's loop orders a world's
agents by a set's iteration order, so the two paths draw the same actions only in
distribution, not bit for bit.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import numpy as np
import torch
from ray.rllib.callbacks.callbacks import RLlibCallback
from ray.rllib.core.columns import Columns
from ray.rllib.env.multi_agent_episode import MultiAgentEpisode
from ray.rllib.utils.metrics import WEIGHTS_SEQ_NO
from ray.rllib.utils.spaces.space_utils import clip_action, unsquash_action

__all__ = ["ArraySampler", "array_sampling_blocker"]

#: RLlib's default env-to-module and module-to-env pieces (ray 2.x); any other piece in
#: a runner's pipelines means a user connector, which the array path would skip.
_DEFAULT_ENV_TO_MODULE = frozenset({
    "AddObservationsFromEpisodesToBatch", "AddTimeDimToBatchAndZeroPad",
    "AddStatesFromEpisodesToBatch", "AgentToModuleMapping", "BatchIndividualItems",
    "NumpyToTensor"})
_DEFAULT_MODULE_TO_ENV = frozenset({
    "GetActions", "TensorToNumpy", "UnBatchToIndividualItems", "ModuleToAgentUnmapping",
    "RemoveSingleTsTimeRankFromBatch", "NormalizeAndClipActions",
    "ListifyDataForVectorEnv"})
_EPISODE_CALLBACKS = ("on_episode_created", "on_episode_start", "on_episode_step",
                      "on_episode_end")


def array_sampling_blocker(runner: Any, *, num_timesteps: int | None,
                           random_actions: bool) -> str | None:
    """Why ``runner`` cannot sample on arrays this call (a short reason), or None."""
    if num_timesteps is None:
        return "num_episodes sampling"
    if random_actions:
        return "random actions"
    if runner.module is None:
        return "no module"
    cfg = runner.config
    if cfg.episode_lookback_horizon != 1:  # the chunks carry a one-step lookback
        return f"episode_lookback_horizon {cfg.episode_lookback_horizon} (not 1)"
    if (cfg.num_gpus_per_env_runner or 0) > 0:  # the batches are built on the CPU
        return "num_gpus_per_env_runner > 0"
    if not (cfg.add_default_connectors_to_env_to_module_pipeline
            and cfg.add_default_connectors_to_module_to_env_pipeline):
        return "RLlib's default connector pieces switched off"
    env_to_module, module_to_env = runner.connector_pipelines
    for name, pipe, allowed in (("env-to-module", env_to_module, _DEFAULT_ENV_TO_MODULE),
                                ("module-to-env", module_to_env, _DEFAULT_MODULE_TO_ENV)):
        extra = sorted({type(c).__name__ for c in pipe.connectors} - allowed)
        if extra:
            return f"user {name} connectors {extra}"
    for mid in runner.module.keys():
        if runner.module[mid].is_stateful():
            return f"stateful module {mid!r}"
    for which in _EPISODE_CALLBACKS:
        if getattr(runner.config, f"callbacks_{which}", None):
            return f"callbacks_{which}"
        for cb in runner.callback_objects:
            if getattr(type(cb), which) is not getattr(RLlibCallback, which):
                return f"{type(cb).__name__}.{which}"
    return None


class _World:
    """One world's ongoing RLlib episode between chunks: ids, modules, steps so far, and
    the last step (observation before it, action, reward, extra outputs) for the next
    chunk's lookback; ``waiting``: it ended, the next env step resets it."""

    __slots__ = ("agent_episode_ids", "env_t", "id_", "lookback", "modules", "waiting")

    def __init__(self, id_: str, modules: dict[str, Any]) -> None:
        self.id_ = id_
        self.modules = modules
        self.agent_episode_ids: dict[str, str] | None = None
        self.env_t = 0
        self.lookback: tuple[Any, ...] | None = None
        self.waiting = False


class ArraySampler:
    """Samples ``num_timesteps`` env steps of a :class:`~.env.FleetEnvRunner` on arrays
    (module docstring).  Owns the env's state from its :meth:`reset` on."""

    def __init__(self, runner: Any) -> None:
        self.runner = runner
        env = runner.env
        self.env = env
        self.names: list[str] = list(env.names)
        self.B, self.N = env.num_envs, len(self.names)
        self.global_state = env.global_state
        single = env.single_env
        self.obs_spaces = dict(single.observation_spaces)
        self.act_spaces = dict(single.action_spaces)
        self.act_space = self.act_spaces[self.names[0]]
        self.obs: np.ndarray | None = None      # (B, N, obs_dim): the last observations
        self.state: np.ndarray | None = None    # (B, state_dim) with global_state
        self.worlds: list[_World] = []
        self.module_index = np.zeros((self.B, self.N), dtype=np.intp)
        self.module_ids: list[str] = []

    # -- episodes ---------------------------------------------------------------------
    def _new_world(self, b: int) -> _World:
        """A new episode for world b: its id and modules from an RLlib episode made as
        ``MultiAgentEnvRunner._new_episode`` makes it (the mapping fn sees an episode);
        world b's rows act with these modules from now on."""
        # (RLlib types the per-agent space dicts that its own runner passes as one Space)
        spaces: dict[str, Any] = {"observation_space": self.obs_spaces,
                                  "action_space": self.act_spaces}
        stub = MultiAgentEpisode(**spaces,
                                 agent_to_module_mapping_fn=self.runner.config.policy_mapping_fn)
        modules: dict[str, Any] = {aid: stub.module_for(aid) for aid in self.names}
        for i, aid in enumerate(self.names):
            mid = modules[aid]
            if mid not in self.module_ids:
                self.module_ids.append(mid)
            self.module_index[b, i] = self.module_ids.index(mid)
        return _World(stub.id_, modules)

    def reset(self, seed: int | None) -> None:
        """Reset all B worlds (``seed`` seeds the env's one generator) and start episodes."""
        self.obs, self.state = self.runner.array_env_reset(seed)
        self.worlds = [self._new_world(b) for b in range(self.B)]

    # -- one env step -----------------------------------------------------------------
    def _act(self, acting: np.ndarray, explore: bool, t: int
             ) -> tuple[np.ndarray, dict[str, dict[str, np.ndarray]]]:
        """Actions (B*N, act_dim) and each module's extra model outputs {module: {column:
        (B*N, ...)}} of the rows of the worlds in ``acting`` (other rows zero); a row's
        outputs are under the module that acted for it."""
        assert self.obs is not None
        B, N = self.B, self.N
        flat_obs = self.obs.reshape(B * N, -1)
        rows_of: dict[str, np.ndarray] = {}
        batch: dict[str, dict[str, Any]] = {}
        for m, mid in enumerate(self.module_ids):
            rows = np.flatnonzero((acting[:, None] & (self.module_index == m)).ravel())
            if rows.size == 0:
                continue
            rows_of[mid] = rows
            o: Any = torch.from_numpy(flat_obs[rows]).float()
            if self.global_state:
                assert self.state is not None
                o = {"obs": o, "state": torch.from_numpy(self.state[rows // N]).float()}
            batch[mid] = {Columns.OBS: o}
        module = self.runner.module
        out = (module.forward_exploration(batch, t=t) if explore
               else module.forward_inference(batch))
        actions = np.zeros((B * N, *self.act_space.shape), dtype=np.float32)
        extras: dict[str, dict[str, np.ndarray]] = {}
        for mid, rows in rows_of.items():
            res = dict(out[mid])
            if Columns.ACTIONS not in res:  # RLlib's GetActions
                if Columns.ACTION_DIST_INPUTS not in res:
                    raise ValueError(f"module {mid!r}: its forward pass returned neither "
                                     f"{Columns.ACTIONS!r} nor {Columns.ACTION_DIST_INPUTS!r}")
                sub = module[mid]
                cls = (sub.get_exploration_action_dist_cls() if explore
                       else sub.get_inference_action_dist_cls())
                dist = cls.from_logits(res[Columns.ACTION_DIST_INPUTS])
                if not explore:
                    dist = dist.to_deterministic()
                res[Columns.ACTIONS] = dist.sample()
                if Columns.ACTION_LOGP not in res:
                    res[Columns.ACTION_LOGP] = dist.logp(res[Columns.ACTIONS])
            for col, val in res.items():
                arr = val.detach().cpu().numpy() if torch.is_tensor(val) else np.asarray(val)
                if col == Columns.ACTIONS:
                    actions[rows] = arr
                    continue
                ex = extras.setdefault(mid, {})
                if col not in ex:
                    ex[col] = np.zeros((B * N, *arr.shape[1:]), dtype=arr.dtype)
                ex[col][rows] = arr
        return actions, extras

    def _for_env(self, actions: np.ndarray) -> np.ndarray:
        """RLlib's NormalizeAndClipActions on the batch (the env's action space per row)."""
        if self.runner.config.normalize_actions:
            return np.asarray(unsquash_action(actions, self.act_space), dtype=np.float64)
        if self.runner.config.clip_actions:
            return np.asarray(clip_action(actions, self.act_space), dtype=np.float64)
        return actions.astype(np.float64)

    # -- sample -----------------------------------------------------------------------
    def sample(self, num_timesteps: int, explore: bool) -> list[MultiAgentEpisode]:
        """The episode chunks of at least ``num_timesteps`` env steps (or agent steps,
        with ``count_steps_by="agent_steps"``), stepping all B worlds each time."""
        runner = self.runner
        B, N = self.B, self.N
        by_agents = runner.config.count_steps_by == "agent_steps"
        n_runners = runner.config.num_env_runners or 1
        lifetime = runner.num_env_steps_sampled_lifetime // n_runners
        obs_hist = [self.obs]
        state_hist = [self.state]
        acts: list[np.ndarray] = []
        extras_hist: list[dict[str, dict[str, np.ndarray]]] = []
        rews: list[np.ndarray] = []
        terms: list[np.ndarray] = []
        truncs: list[np.ndarray] = []
        times = [time.perf_counter()]
        started: dict[tuple[int, int], _World] = {}  # (world, step that reset it)
        waiting = np.array([w.waiting for w in self.worlds])
        counted = env_steps = 0  # steps toward num_timesteps; env steps (RLlib's t)
        while counted < num_timesteps:
            acting = ~waiting
            a, ex = self._act(acting, explore, (lifetime + env_steps) * n_runners)
            obs, rew, term, trunc = self.runner.array_env_step(
                self._for_env(a).reshape(B, N, -1))
            # the worlds reset by this step start their episodes now, so that their next
            # actions come from the modules their new episodes map to (as RLlib's loop)
            for b in np.flatnonzero(waiting):
                started[(int(b), len(acts))] = self._new_world(int(b))
            self.obs = obs
            self.state = self.env.core.global_state() if self.global_state else None
            obs_hist.append(obs)
            state_hist.append(self.state)
            acts.append(a.reshape(B, N, -1))
            extras_hist.append({m: {k: v.reshape(B, N, *v.shape[1:]) for k, v in cols.items()}
                                for m, cols in ex.items()})
            rews.append(rew)
            terms.append(term)
            truncs.append(trunc)
            times.append(time.perf_counter())
            n = int(acting.sum())
            env_steps += n
            counted += n * N if by_agents else n
            waiting = term | trunc
        return self._episodes(obs_hist, state_hist, acts, extras_hist, rews, terms, truncs,
                              times, started)

    def _obs_item(self, obs: np.ndarray, state: np.ndarray | None, b: int) -> dict[str, Any]:
        """World b's {agent: observation} (row views)."""
        if state is None:
            return dict(zip(self.names, obs[b]))
        return {n: {"obs": o, "state": state[b]} for n, o in zip(self.names, obs[b])}

    def _step_items(self, a: np.ndarray, ex: Mapping[str, Mapping[str, np.ndarray]],
                    r: np.ndarray, b: int, modules: Mapping[str, Any], seq: int
                    ) -> tuple[dict, dict, dict]:
        """World b's {agent: action}, {agent: reward}, {agent: extra outputs} of a step
        (each agent's outputs those of its module)."""
        names = self.names
        extras = {n: {**{k: v[b, i] for k, v in ex[modules[n]].items()}, WEIGHTS_SEQ_NO: seq}
                  for i, n in enumerate(names)}
        return dict(zip(names, a[b])), dict(zip(names, r[b].tolist())), extras

    def _episodes(self, obs_hist: list, state_hist: list, acts: list, extras_hist: list,
                  rews: list, terms: list, truncs: list, times: list,
                  started: Mapping[tuple[int, int], _World]
                  ) -> list[MultiAgentEpisode]:
        """Each world's steps as RLlib episode chunks (module docstring): the done ones
        in the order they ended, then the ongoing ones in world order."""
        runner = self.runner
        K, seq, names = len(acts), runner.weights_seq_no, self.names
        done = np.array(terms) | np.array(truncs)  # (K, B)
        finished: list[tuple[int, int, MultiAgentEpisode]] = []
        ongoing: list[MultiAgentEpisode] = []
        for b in range(self.B):
            w = self.worlds[b]
            k = 0
            while k < K:
                if w.waiting:  # step k reset world b: its new episode from observation k + 1
                    w = self.worlds[b] = started[(b, k)]
                    k += 1
                    continue
                rest = np.flatnonzero(done[k:, b])
                ended = rest.size > 0
                e = k + int(rest[0]) if ended else K - 1  # the chunk's last step
                obs_l: list[Any] = []
                act_l: list[Any] = []
                rew_l: list[Any] = []
                ext_l: list[Any] = []
                if w.lookback is not None:  # the previous chunk's last step
                    for lst, item in zip((obs_l, act_l, rew_l, ext_l), w.lookback):
                        lst.append(item)
                for j in range(k, e + 1):
                    obs_l.append(self._obs_item(obs_hist[j], state_hist[j], b))
                    a_i, r_i, x_i = self._step_items(acts[j], extras_hist[j], rews[j], b,
                                                     w.modules, seq)
                    act_l.append(a_i)
                    rew_l.append(r_i)
                    ext_l.append(x_i)
                obs_l.append(self._obs_item(obs_hist[e + 1], state_hist[e + 1], b))
                term: dict[str, bool] | bool = False
                trunc: dict[str, bool] | bool = False
                if ended:
                    t = bool(terms[e][b])
                    term = {**dict.fromkeys(names, t), "__all__": t}
                    trunc = {**dict.fromkeys(names, not t), "__all__": not t}
                lb = 0 if w.lookback is None else 1
                kw: dict[str, Any] = {  # (typed Any: RLlib's hints are narrower than its use)
                    "observation_space": self.obs_spaces, "action_space": self.act_spaces,
                    "terminateds": term, "truncateds": trunc,
                    "agent_episode_ids": w.agent_episode_ids, "agent_module_ids": w.modules}
                ep = MultiAgentEpisode(
                    id_=w.id_, observations=obs_l, actions=act_l, rewards=rew_l,
                    extra_model_outputs=ext_l, env_t_started=w.env_t,
                    agent_t_started=dict.fromkeys(names, w.env_t) if lb else None,
                    len_lookback_buffer=lb,
                    agent_to_module_mapping_fn=runner.config.policy_mapping_fn, **kw)
                # the chunk's wall-clock span for RLlib's episode duration metric: RLlib's
                # private fields (its runner sets them per step; the constructor has no
                # argument for them)
                ep._start_time, ep._last_step_time = times[k], times[e + 1]
                if ended:
                    finished.append((e, b, ep))
                    w.waiting = True
                else:
                    ongoing.append(ep)
                    w.agent_episode_ids = dict(ep.agent_episode_ids)  # type: ignore[arg-type]
                    w.env_t += e - k + 1
                    w.lookback = (obs_l[-2], act_l[-1], rew_l[-1], ext_l[-1])
                k = e + 1
        finished.sort(key=lambda x: (x[0], x[1]))  # in the order they ended, as RLlib's loop
        return [ep for _, _, ep in finished] + ongoing
