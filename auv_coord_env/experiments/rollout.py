"""The one rollout loop: a policy flies every world of a :class:`FleetCore` for one episode.

Every experiment flies through :func:`rollout` - the reproduction, ``auv-coord
simulate``, the benchmark, the robustness sweep, the RL evaluation and the PID tuning -
and measures what it recorded with :func:`auv_coord_env.metrics.episode_metrics`.

Order of operations (the environments'): at sample k the policy sees the observation of
the state x_k and returns the action a_k, whose rudder command ``a_k[0] * rudder_limit``
is held over [t_k, t_k+1); the core then steps.  Sample k records x_k, z_d(t_k), the
coordinated errors of x_k, the command a_k and the actual rudder over [t_k, t_k+1)
(at the last sample, where no rudder is applied any more, the last one).  A world that
terminates is recorded up to its terminal sample (``end``); the others fly on.
Nothing here imports gymnasium or pettingzoo.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ..dynamics.plant import THETA, Z
from ..envs.core import FleetCore
from ..envs.task import TERMINATION_REASONS
from ..streams import Streams

__all__ = ["Episode", "PerWorld", "Policy", "Rollout", "rollout"]


class Policy(Protocol):
    """What :func:`rollout` flies: observations (B, N, obs_dim) -> actions (B, N, 1 + M),
    with ``reset()`` at the start of the episode (the scripted baselines, ``LearnedPolicy``)."""

    def reset(self) -> None: ...

    def __call__(self, observations: np.ndarray, /) -> np.ndarray: ...


class PerWorld:
    """Several policies in one batch: ``policies[k]`` flies the worlds ``slices[k]``.

    ``worlds``: the number of worlds of each policy (an int: the same for all), in order.
    Each policy is called with its own worlds' observations only, so a batched controller
    keeps its own state.  (The PID tuning flies one candidate per world this way, the
    reproduction its controller variants.)
    """

    def __init__(self, policies: Sequence[Policy], worlds: int | Sequence[int] = 1) -> None:
        self.policies = list(policies)
        counts = [worlds] * len(self.policies) if isinstance(worlds, int) else list(worlds)
        if len(counts) != len(self.policies) or not all(
                isinstance(c, int) and c >= 1 for c in counts):
            raise ValueError(f"worlds: expected an int >= 1 or one per policy "
                             f"({len(self.policies)}), got {worlds!r}")
        edges = np.cumsum([0, *counts])
        self.slices = [slice(int(a), int(b)) for a, b in itertools.pairwise(edges)]
        self.n_worlds = int(edges[-1])

    def reset(self) -> None:
        for p in self.policies:
            p.reset()

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        if observations.shape[0] != self.n_worlds:
            raise ValueError(f"observations: expected {self.n_worlds} worlds, got "
                             f"{observations.shape[0]}")
        return np.concatenate([p(observations[s]) for p, s in zip(self.policies, self.slices)])


@dataclass
class Episode:
    """One world of a :class:`Rollout`, cut at its last sample; arrays (T, N) unless noted.

    ``t`` (T,) [s]; ``depth`` [m]; ``pitch`` [rad]; ``rudder`` the actual rudder over
    [t_k, t_k+1) [rad]; ``command`` the commanded rudder [rad]; ``desired_depth`` (T,)
    [m]; ``z_tilde`` and ``pitch_error`` the coordinated errors of the true states
    [m, rad]; ``x`` (T, N, 6) or None (not recorded); ``extras`` name -> (T, N);
    ``termination_reason`` None or a name; ``steps`` control steps flown; ``seed`` (None
    if not given); ``initial_depths`` (N,); ``disconnected_fraction`` /
    ``isolated_fraction`` (N,) fraction of samples, or None without communication faults.
    A world whose state turned non-finite keeps its finite prefix.
    """

    t: np.ndarray
    depth: np.ndarray
    pitch: np.ndarray
    rudder: np.ndarray
    command: np.ndarray
    desired_depth: np.ndarray
    z_tilde: np.ndarray
    pitch_error: np.ndarray
    termination_reason: str | None
    steps: int
    initial_depths: np.ndarray
    seed: int | None = None
    x: np.ndarray | None = None
    extras: dict[str, np.ndarray] = field(default_factory=dict)
    disconnected_fraction: np.ndarray | None = None
    isolated_fraction: np.ndarray | None = None


@dataclass
class Rollout:
    """What :func:`rollout` recorded: T = steps + 1 samples of B worlds.

    Arrays (T, B, N) unless noted: ``depth``, ``pitch``, ``rudder``, ``command``,
    ``z_tilde``, ``pitch_error``; ``t`` (T,); ``desired_depth`` (T, B); ``x`` (T, B, N, 6)
    or None; ``extras`` name -> (T, B, N); ``end`` (B,) the last sample of each world;
    ``reason`` (B,) termination codes; ``initial_depths`` (B, N); ``seeds`` (B,) or None;
    ``disconnected`` / ``isolated`` (T, B, N) bool or None.
    """

    t: np.ndarray
    depth: np.ndarray
    pitch: np.ndarray
    rudder: np.ndarray
    command: np.ndarray
    desired_depth: np.ndarray
    z_tilde: np.ndarray
    pitch_error: np.ndarray
    end: np.ndarray
    reason: np.ndarray
    initial_depths: np.ndarray
    seeds: Sequence[int] | None = None
    x: np.ndarray | None = None
    extras: dict[str, np.ndarray] = field(default_factory=dict)
    disconnected: np.ndarray | None = None
    isolated: np.ndarray | None = None

    @property
    def n_worlds(self) -> int:
        return int(self.end.shape[0])

    def episode(self, b: int) -> Episode:
        """World ``b`` as an :class:`Episode` (copies, cut at its last finite sample)."""
        n = int(self.end[b]) + 1
        cols = {k: getattr(self, k)[:n, b] for k in ("depth", "pitch", "rudder", "command",
                                                   "z_tilde", "pitch_error")}
        if n >= 2:  # no rudder is applied after the last sample: repeat the last one
            cols["rudder"] = cols["rudder"].copy()
            cols["rudder"][n - 1] = cols["rudder"][n - 2]
        ok = (np.isfinite(cols["depth"]).all(axis=1) & np.isfinite(cols["pitch"]).all(axis=1)
              & np.isfinite(cols["rudder"]).all(axis=1))
        m = n if ok.all() else int(np.argmin(ok))  # keep the finite prefix
        disc = iso = None
        if self.disconnected is not None and self.isolated is not None:
            disc = self.disconnected[:n, b].mean(axis=0)
            iso = self.isolated[:n, b].mean(axis=0)
        return Episode(
            t=self.t[:m].copy(), desired_depth=self.desired_depth[:m, b].copy(),
            **{k: v[:m].copy() for k, v in cols.items()},
            termination_reason=TERMINATION_REASONS[int(self.reason[b])],
            steps=int(self.end[b]), initial_depths=self.initial_depths[b].copy(),
            seed=None if self.seeds is None else int(self.seeds[b]),
            x=None if self.x is None else self.x[:m, b].copy(),
            extras={k: v[:m, b].copy() for k, v in self.extras.items()},
            disconnected_fraction=disc, isolated_fraction=iso,
        )

    def episodes(self) -> list[Episode]:
        return [self.episode(b) for b in range(self.n_worlds)]


def rollout(core: FleetCore, policy: Policy,
            rng: np.random.Generator | Sequence[np.random.Generator] | Streams | None, *,
            depths: np.ndarray | None = None, seeds: Sequence[int] | None = None,
            record_state: bool = False,
            extras: Callable[[], Mapping[str, np.ndarray]] | None = None) -> Rollout:
    """Reset every world of ``core`` and fly ``policy`` for one episode (module docstring).

    Parameters
    ----------
    core
        The batched world; its config sets the episode length.
    policy
        Observations (B, N, obs_dim) -> actions (B, N, 1 + M); reset first.
    rng
        The generator of the reset and of every fault draw (None only without faults and
        with fixed or given initial depths), or one per world (as ``FleetCore.reset``).
    depths
        Initial depths (B, N) [m] overriding the config's (e.g. drawn per episode seed).
    seeds
        The episode seed of each world, recorded for the episodes (not used to draw).
    record_state
        Also record the full plant state ``x`` (T, B, N, 6).
    extras
        Called after every policy call: name -> (B, N) values to record (e.g. a
        controller's sliding surface).
    """
    res = core.reset(rng, depths=depths)
    policy.reset()
    B, N, E = core.n_worlds, core.n_vehicles, core.episode_steps
    T = E + 1
    shape = (T, B, N)
    rec = {k: np.zeros(shape) for k in ("depth", "pitch", "rudder", "command", "z_tilde",
                                        "pitch_error")}
    zd = np.zeros((T, B))
    x_log = np.zeros(shape + (6,)) if record_state else None
    extra_log: dict[str, np.ndarray] = {}
    faulty_net = res.disconnected is not None
    disc = np.zeros(shape, dtype=bool) if faulty_net else None
    iso = np.zeros(shape, dtype=bool) if faulty_net else None
    end = np.full(B, E, dtype=np.int64)
    reason = np.zeros(B, dtype=np.int64)
    alive = np.ones(B, dtype=bool)
    z0 = core.x[..., Z].copy()
    limit = core.rudder_limit
    t = np.arange(T) * core.dt
    last = E
    with np.errstate(all="ignore"):  # a diverged world's arithmetic is not news
        for k in range(T):
            action = policy(res.obs)
            x = core.x
            rec["depth"][k] = x[..., Z]
            rec["pitch"][k] = x[..., THETA]
            rec["command"][k] = np.clip(action[..., 0], -1.0, 1.0) * limit
            rec["z_tilde"][k] = res.z_tilde
            rec["pitch_error"][k] = res.pitch_error
            zd[k] = res.desired_depth
            if x_log is not None:
                x_log[k] = x
            if extras is not None:
                for name, value in extras().items():
                    if name not in extra_log:
                        extra_log[name] = np.zeros(shape)
                    extra_log[name][k] = value
            if disc is not None and iso is not None and res.disconnected is not None:
                disc[k], iso[k] = res.disconnected, res.isolated
            if k == E or not alive.any():
                rec["rudder"][k] = core.rudder  # no rudder applied after the end
                last = k
                break
            res = core.step(action)
            rec["rudder"][k] = core.rudder
            done = alive & res.terminated
            if done.any():
                end[done] = k + 1
                reason[done] = res.reason[done]
                alive &= ~done
    if last < E:  # every world ended early: cut the unused samples
        rec = {k: v[:last + 1] for k, v in rec.items()}
        zd, t = zd[:last + 1], t[:last + 1]
        x_log = None if x_log is None else x_log[:last + 1]
        extra_log = {k: v[:last + 1] for k, v in extra_log.items()}
        disc = None if disc is None else disc[:last + 1]
        iso = None if iso is None else iso[:last + 1]
    return Rollout(t=t, desired_depth=zd, **rec, end=end, reason=reason, initial_depths=z0,
                   seeds=None if seeds is None else list(seeds), x=x_log, extras=extra_log,
                   disconnected=disc, isolated=iso)
