"""Benchmark: every policy on the same seeded episodes of every scenario (``docs/benchmark.md``).

``run_benchmark(policies, scenarios, episodes=K, seed=S, out=DIR)`` (also
``auv-coord benchmark``) flies each policy on K episodes of each scenario and
writes ``DIR/results.csv`` (one row per policy, scenario and episode),
``DIR/summary.md`` / ``DIR/summary.json`` (per policy and scenario: the mean and
95 % Student-t interval of every metric, the rate and 95 % Wilson score interval of
the 0/1 columns :data:`PROPORTION_COLUMNS`), ``DIR/depth_<scenario>.png`` (depth
trajectories of the first episode(s), one panel per policy),
``DIR/depth_overlay_<scenario>.png`` (episode 0 of every policy overlaid: fleet-mean
depth and worst-vehicle depth error) and ``DIR/bar_<metric>.png`` (one bar chart per
metric, with the intervals).

Policies (:func:`scripted_policies`, or a learned one):

=============  ====================================================================
``smc``        the paper's SMC, eqs. (15)-(37), paper gains, ``sgn`` switching
``asmc``       the paper's adaptive SMC, eqs. (64)-(65), paper gains, ``sgn``
``smc-bl``     SMC with the boundary layer ``phi = k dt`` (``docs/reproduction.md``)
``asmc-bl``    adaptive SMC with the boundary layer ``phi = k dt``
``pid``        the tuned cascaded PID (``docs/baselines.md``)
``ppo:PATH``   a trained run directory or model zip
               (:class:`~auv_coord_env.rl.policy.LearnedPolicy`)
``sac:PATH``   the same for SAC
``rllib:DIR``  an RLlib run or checkpoint directory
               (:class:`~auv_coord_env.rl.rllib.policy.RLlibPolicy`)
=============  ====================================================================

Scenarios (:func:`resolve_scenario`): a shipped scenario name (``configs/scenarios/``:
``paper``, ``paper_uncertain``, ``paper_faults``, ``chain5``, ``chain5_faults``,
``random_tree10_faults``, ``cycles20_faults``, ...; the one registry of named setups)
or a path to a scenario file.  The benchmark varies the initial condition by seed:
every episode draws each vehicle's initial depth uniformly from ``initial_depth_range``
(default :data:`PAPER_DEPTH_RANGE`, [5, 15] m; ``None`` / ``--initial-depth-range
scenario`` keeps each scenario's own, e.g. the paper's 10 / 12 / 8 m).

Seeding (common random numbers): episode e of scenario s has the seed
:func:`episode_seed` ``(S, s, e)``; its initial depths are drawn from
``default_rng(seed)`` exactly as ``parallel_env(<scenario>).reset(seed=seed)``
draws them, and every policy sees the same ones.  In the batched run (default)
the K episodes fly as the K worlds of one :class:`~auv_coord_env.envs.core.FleetCore`
with one generator per world, ``default_rng(seed)`` of its episode
(:class:`~auv_coord_env.streams.WorldStreams`); ``batch=False`` runs one world per
episode with everything drawn from ``default_rng(seed)``, i.e. exactly the env
episode.  Both modes give the same episodes, faults included (the fault draws do
not depend on the actions: every policy meets the same realisations).

Nothing here imports gymnasium or pettingzoo; torch and stable-baselines3 are
imported only for a learned policy.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import re
import shutil
import zlib
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from .. import metrics
from .._baselines import load as load_baselines
from ..distributed import LocalPool, run_tasks  # imports ray only when given an address
from ..dynamics.vehicle import Vehicle, get_vehicle
from ..envs.config import OBSERVATION_KEYS, EnvConfig, load_scenario
from ..envs.core import FleetCore
from ..files import atomic_savefig, atomic_write, atomic_write_text, list_scenarios
from ..streams import WorldStreams
from .rollout import Episode, PerWorld, rollout

__all__ = [
    "CSV_COLUMNS",
    "LEARNED_PREFIXES",
    "METRICS",
    "PROPORTION_COLUMNS",
    "SCRIPTED",
    "BenchmarkResult",
    "BenchmarkScenario",
    "Episode",
    "Metric",
    "episode_metrics",
    "episode_seed",
    "fly_policies",
    "fly_together",
    "format_summary",
    "group_policies",
    "policy_names",
    "read_results",
    "resolve_policy",
    "resolve_scenario",
    "run_benchmark",
    "run_episodes",
    "scripted_policies",
    "summarize",
    "write_results",
]

#: Prefixes of learned policies, ``<prefix>:PATH``.
LEARNED_PREFIXES: tuple[str, ...] = ("ppo", "sac", "rllib")

#: The benchmark's initial-depth range [m]: every episode draws each vehicle's initial
#: depth uniformly from it, from the episode's seed (``initial_depth_range=None``: each
#: scenario's own initial condition).  The paper's 10 / 12 / 8 m lie inside it.
PAPER_DEPTH_RANGE: tuple[float, float] = (5.0, 15.0)

#: Default settling / success band [m].
SETTLE_BAND = 0.2


# ------------------------------------------------------------------ metrics
@dataclass(frozen=True)
class Metric:
    """One column of ``results.csv`` that the summary aggregates.

    ``proportion``: a 0/1 outcome per episode, summarised as a rate with the Wilson
    score interval (:func:`~auv_coord_env.metrics.proportion_ci`) instead of the
    Student-t interval of the mean (:func:`~auv_coord_env.metrics.mean_ci`).
    """

    column: str
    label: str  # short header
    unit: str
    description: str
    fmt: str = "{:.3g}"
    proportion: bool = False


#: The summarised metrics, in the order of the tables (``docs/benchmark.md`` defines them).
METRICS: tuple[Metric, ...] = (
    Metric("success", "success", "-", "1 if the episode ran to the end (no termination) and "
           "every vehicle is within the band of z_d at the last sample", "{:.2f}", proportion=True),
    Metric("settled", "settled", "-", "1 if depth_settling_time_s exists (no termination, every "
           "vehicle stays within the band from some time on)", "{:.2f}", proportion=True),
    Metric("terminated", "terminated", "-", "1 if the episode ended early (safety violation: "
           "surface, max_depth, max_pitch or non_finite)", "{:.2f}", proportion=True),
    Metric("depth_iae_m_s", "IAE", "m s", "sum over vehicles of the integral of |z_i - z_d| "
           "(trapezoidal) over the flown part", "{:.1f}"),
    Metric("depth_settling_time_s", "settle", "s", "first time after which every |z_i - z_d| "
           "<= band to the end (settled episodes only)", "{:.1f}"),
    Metric("overshoot_m", "overshoot", "m", "largest excursion beyond z_d in the direction of "
           "travel, over vehicles", "{:.3f}"),
    Metric("final_depth_error_m", "final err", "m", "max over vehicles of |z_i - z_d| at the "
           "last sample", "{:.3g}"),
    Metric("pitch_sync_rms_deg", "pitch sync", "deg", "RMS over time and vehicles of theta_i "
           "minus the fleet-mean pitch", "{:.3g}"),
    Metric("rudder_effort_rad2_s", "effort", "rad^2 s", "sum over vehicles of the integral "
           "of delta_i^2 (actual rudder)", "{:.3g}"),
    Metric("rudder_total_variation_deg", "rudder TV", "deg", "sum over vehicles and steps of "
           "|delta_i[k+1] - delta_i[k]| (chattering)", "{:.4g}"),
    Metric("rudder_sign_changes", "sign chg", "-", "rudder sign flips summed over vehicles "
           "(samples with |delta| <= 1e-3 delta_max ignored)", "{:.4g}"),
    Metric("max_abs_rudder_deg", "max|rudder|", "deg", "largest actual rudder angle",
           "{:.2f}"),
    Metric("final_pitch_deg", "final pitch", "deg", "max over vehicles of |theta_i| at the "
           "last sample", "{:.3g}"),
)

#: The 0/1 columns (one outcome per episode): summarised with the Wilson interval.
PROPORTION_COLUMNS: tuple[str, ...] = tuple(m.column for m in METRICS if m.proportion)

#: Columns of ``results.csv``, in order.
CSV_COLUMNS: tuple[str, ...] = (
    "policy", "scenario", "episode", "seed", "initial_depths_m", "steps", "duration_s",
    "termination_reason", *(m.column for m in METRICS),
)

_INT_COLUMNS = ("episode", "seed", "steps", "success", "settled", "terminated",
                "rudder_sign_changes")
_STR_COLUMNS = ("policy", "scenario", "initial_depths_m", "termination_reason")


# ---------------------------------------------------------------- scenarios
@dataclass(frozen=True)
class BenchmarkScenario:
    """A benchmark scenario: an env configuration plus what the autopilots assume.

    Attributes
    ----------
    name
        Unique label (CSV ``scenario`` column, file names).
    config
        The validated env configuration.
    model
        The scripted autopilots' nominal model; None: the config's vehicle
        (``from_env``'s default: an autopilot that knows its plant, or the
        nominal vehicle under ``model_mismatch``).
    seed_key
        Key of the episode seeds (default ``name``); scenarios that share it
        share their episodes' initial depths (the robustness sweep uses the
        base scenario's name for every fault level).
    description
        One line for the summary.
    """

    name: str
    config: EnvConfig
    model: Vehicle | None = None
    seed_key: str | None = None
    description: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise ValueError(f"name: expected a non-empty string, got {self.name!r}")
        if not isinstance(self.config, EnvConfig):
            raise TypeError(f"config: expected an EnvConfig, got {type(self.config).__name__}")
        if self.model is not None and not isinstance(self.model, Vehicle):
            raise TypeError(f"model: expected a Vehicle or None, got {type(self.model).__name__}")

    @property
    def key(self) -> str:
        return self.name if self.seed_key is None else self.seed_key

    def with_duration(self, duration: float | None) -> BenchmarkScenario:
        """A copy whose episodes last ``duration`` seconds (None: unchanged)."""
        if duration is None:
            return self
        return dataclasses.replace(self, config=self.config.replace(episode_duration=duration))


def _allowed_scenarios() -> str:
    return (f"shipped scenarios {list_scenarios()}, or a path to a .yaml/.json scenario "
            f"file")


def resolve_scenario(spec: str | PathLike | BenchmarkScenario,
                     initial_depth_range: tuple[float, float] | None = PAPER_DEPTH_RANGE
                     ) -> BenchmarkScenario:
    """A :class:`BenchmarkScenario` from a scenario name or file (or itself).

    A name is a shipped scenario (``configs/scenarios/``, the one registry of named
    setups); a path a scenario file.  The file's ``autopilot_model`` becomes the
    scripted autopilots' nominal model.  ``initial_depth_range`` [m]: every episode
    draws the initial depths from it (default :data:`PAPER_DEPTH_RANGE`); None keeps the
    scenario's own initial condition.  A :class:`BenchmarkScenario` is returned as is.

    Raises
    ------
    ValueError
        An unknown name (the message names it and lists what is allowed), or
        an invalid scenario file (its own message).
    """
    if isinstance(spec, BenchmarkScenario):
        return spec
    if not isinstance(spec, (str, PathLike)):
        raise TypeError(f"scenarios: expected a name or a path, got {spec!r}")
    text = str(spec).strip()
    try:
        sc = load_scenario(text)
    except FileNotFoundError:
        raise ValueError(f"scenarios: unknown scenario {text!r}; allowed: "
                         f"{_allowed_scenarios()}") from None
    cfg = sc.config
    if initial_depth_range is not None:
        cfg = cfg.replace(initial_depth_range=list(initial_depth_range))
    model = None if sc.autopilot_model is None else get_vehicle(sc.autopilot_model)
    return BenchmarkScenario(sc.name, cfg, model=model,
                             description=sc.description or str(sc.path))


# ----------------------------------------------------------------- policies
class BoundPolicy:
    """A policy bound to one scenario's core: ``reset()``, ``__call__(obs) -> actions``.

    ``obs`` (B, N, obs_dim) of the core -> actions (B, N, 1 + M).
    """

    def __init__(self, fn: Callable[[np.ndarray], np.ndarray], reset: Callable[[], None]
                 ) -> None:
        self._fn, self._reset = fn, reset

    def reset(self) -> None:
        self._reset()

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self._fn(obs)


class NotApplicable(ValueError):
    """A policy cannot act in a scenario (its observation or message needs differ)."""


@dataclass(frozen=True)
class PolicySpec:
    """A resolved policy name: :func:`resolve_policy`.

    ``name`` is the spec as given (the CSV ``policy`` column); ``kind`` one of
    :func:`scripted_policies` or :data:`LEARNED_PREFIXES`; ``path`` the model
    of a learned policy.
    """

    name: str
    kind: str
    path: Path | None = None
    _learned: Any = field(default=None, compare=False, repr=False)

    @property
    def learned(self) -> bool:
        return self.kind in LEARNED_PREFIXES

    def config_for(self, config: EnvConfig) -> EnvConfig:
        """The scenario's config as this policy flies it.

        A learned policy trained on a Gymnasium id (no message channel) gets
        ``message_dim = 0``: messages carry no physics, so the episode is the same.  A
        policy whose run config sets the observation keys ``n_slots``, ``message_dim`` or
        ``observation_memory`` (the fleet policy of :mod:`auv_coord_env.rl.dagger`) gets
        them too (a graph that needs more slots: :class:`NotApplicable`).
        """
        if self.learned and self._learned is not None and self._learned.config is not None:
            tc = self._learned.config
            # the observation keys the policy was trained with (a fixed n_slots, the
            # memory); they change what the agents observe, not the physics
            keys = {k: tc.env_kwargs[k] for k in OBSERVATION_KEYS
                    if k in tc.env_kwargs and getattr(config, k) != tc.env_kwargs[k]}
            if not tc.multi_agent and config.message_dim != 0:
                keys["message_dim"] = 0
            if keys:
                try:
                    return config.replace(**keys)
                except ValueError as exc:  # e.g. the graph needs more slots than n_slots
                    raise NotApplicable(f"{self.name}: {exc}") from None
        return config

    def bind(self, core: FleetCore, scenario: BenchmarkScenario) -> BoundPolicy:
        """The policy acting on ``core``'s observations (raises :class:`NotApplicable`)."""
        if self.learned:
            return _bind_learned(self, core, scenario)
        return _bind_scripted(self, core, scenario)


def _bind_scripted(spec: PolicySpec, core: FleetCore, scenario: BenchmarkScenario
                   ) -> BoundPolicy:
    policy = _make_scripted(spec, core, scenario)
    return BoundPolicy(policy, policy.reset)


def _make_scripted(spec: PolicySpec, core: FleetCore, scenario: BenchmarkScenario) -> Any:
    """The scripted policy object (``baselines.make_policy``) for ``core``."""
    make_policy = load_baselines().make_policy

    kw: dict[str, Any] = {}
    if scenario.model is not None:
        kw["model"] = scenario.model
    try:
        return make_policy(spec.kind, core, **kw)  # "-bl": boundary layer phi = k dt
    except ValueError as exc:
        raise NotApplicable(f"{spec.name} on {scenario.name}: {exc}") from None


def _bind_learned(spec: PolicySpec, core: FleetCore, scenario: BenchmarkScenario
                  ) -> BoundPolicy:
    pol = spec._learned
    N = core.n_vehicles
    od, ad = core.obs_dim, core.action_dim
    memory = getattr(pol, "memory", None)
    if memory is not None and not math.isclose(memory.dt, core.config.control_dt):
        # the policy's memory (rl/reference_memory.py) steps at the period it was trained at
        raise NotApplicable(f"{spec.name} on {scenario.name}: its memory steps every "
                            f"{memory.dt:g} s, the scenario's control_dt is "
                            f"{core.config.control_dt:g} s")
    if (pol.obs_dim, pol.act_dim) == (od, ad):  # one shared network per agent
        return BoundPolicy(pol, pol.reset)
    if (pol.obs_dim, pol.act_dim) == (N * od, N * ad):  # centralised (FleetDepthControl-v0)
        def central(obs: np.ndarray) -> np.ndarray:
            b = obs.shape[0]  # its own block of worlds when flown with other policies
            return pol(obs.reshape(b, N * od)).reshape(b, N, ad)

        return BoundPolicy(central, pol.reset)
    raise NotApplicable(
        f"{spec.name} on {scenario.name}: the model takes observations of {pol.obs_dim} and "
        f"gives actions of {pol.act_dim} floats; the scenario's agents observe {od} and act "
        f"with {ad} (N = {N}): it was trained on another graph or message size"
    )


def scripted_policies() -> tuple[str, ...]:
    """The scripted policies' names: :data:`baselines.POLICY_NAMES`, the one registry."""
    return tuple(load_baselines().POLICY_NAMES)


def _allowed_policies() -> str:
    return ", ".join([*scripted_policies(), *(f"{p}:PATH" for p in LEARNED_PREFIXES)])


def resolve_policy(spec: str) -> PolicySpec:
    """A :class:`PolicySpec` from a name: one of :func:`scripted_policies` or ``ppo:PATH`` /
    ``sac:PATH`` (loaded here; needs stable-baselines3).  ``PATH`` that does not exist and
    is a bare name is a shipped model (``ppo:ppo_paper``; :func:`~auv_coord_env.files.list_models`).

    Raises
    ------
    ValueError
        Unknown name, or a model whose algorithm is not the prefix.
    FileNotFoundError
        ``PATH`` does not exist.
    ImportError
        stable-baselines3 (the ``rl`` extra) is not installed.
    """
    if not isinstance(spec, str) or not spec.strip():
        raise ValueError(f"policies: expected a policy name, got {spec!r}; allowed: "
                         f"{_allowed_policies()}")
    name = spec.strip()
    if name in scripted_policies():
        return PolicySpec(name, name)
    prefix, sep, path = name.partition(":")
    if not sep or prefix not in LEARNED_PREFIXES or not path:
        raise ValueError(f"policies: unknown policy {name!r}; allowed: {_allowed_policies()}")
    p = Path(path)
    if not p.exists() and prefix != "rllib" and p.name == path and not p.suffix:
        # a bare name: a model shipped with the package (baselines/models/, any install)
        from ..files import list_models, shipped_model

        if path in list_models():
            p = shipped_model(path)
    if not p.exists():
        from ..files import list_models

        raise FileNotFoundError(f"policies: {name!r}: no run directory or model file {path!r} "
                                f"(nor a shipped model: {list_models()})")
    if prefix == "rllib":  # an RLlib checkpoint: read without a Ray cluster
        return PolicySpec(name, prefix, p, _load_rllib(name, p))
    try:
        from ..rl.policy import LearnedPolicy

        learned = LearnedPolicy.load(p)
    except ImportError as exc:
        raise ImportError(
            f"policies: {name!r} needs stable-baselines3 and torch (pip install torch==2.13.0, "
            f"then pip install -e '.[rl]'): {exc}"
        ) from exc
    algo = learned.config.algo if learned.config is not None else None
    if algo is None:  # a bare checkpoint zip: the loaded model's class tells
        algo = type(learned.model).__name__.lower()
    if algo != prefix:
        raise ValueError(f"policies: {name!r}: the run at {path!r} was trained with {algo!r}, "
                         f"not {prefix!r}; use {algo}:{path}")
    return PolicySpec(name, prefix, p, learned)


def _load_rllib(name: str, path: Path) -> Any:
    try:
        from ..rl.rllib.policy import RLlibPolicy
    except ImportError as exc:
        raise ImportError(
            f"policies: {name!r} needs ray[rllib] and torch (pip install torch==2.13.0, then "
            f"pip install -e '.[distributed]'): {exc}"
        ) from exc
    return RLlibPolicy.load(path)


#: In a policy list: every scripted policy (:func:`scripted_policies`).
SCRIPTED = "scripted"


def policy_names(items: str | Iterable[str]) -> list[str]:
    """A policy list (names or one comma-separated string) with :data:`SCRIPTED` expanded."""
    out: list[str] = []
    for name in split_names(items):
        out += list(scripted_policies()) if name == SCRIPTED else [name]
    return out


def split_names(items: str | Iterable[Any]) -> list[Any]:
    if isinstance(items, str):
        return [s.strip() for s in items.split(",") if s.strip()]
    return list(items)


# ------------------------------------------------------------------ seeding
def _key_hash(key: str) -> int:
    return zlib.crc32(key.encode("utf-8"))


def episode_seed(seed: int, key: str, episode: int) -> int:
    """Seed of episode ``episode`` of the scenario with seed key ``key``: f(S, s, e).

    ``SeedSequence([seed, crc32(key), episode])``'s first 32-bit word: independent
    streams per scenario and episode, stable across Python runs and machines.
    """
    return int(np.random.SeedSequence([seed, _key_hash(key), episode])
               .generate_state(1, dtype=np.uint32)[0])


# ------------------------------------------------------------------ running
def run_episodes(policy: PolicySpec | str, scenario: BenchmarkScenario | str, episodes: int,
                 seed: int = 0, *, batch: bool = True) -> list[Episode]:
    """Fly ``episodes`` seeded episodes of ``scenario`` with ``policy`` (see the module
    docstring for the seeding) through :func:`~.rollout.rollout`.

    Raises
    ------
    NotApplicable
        The policy cannot act in the scenario (a ``ValueError``).
    """
    spec = resolve_policy(policy) if isinstance(policy, str) else policy
    sc = resolve_scenario(scenario)
    episodes = count_arg("episodes", episodes)
    seed = count_arg("seed", seed, low=0)
    if batch:  # the K worlds of one core: fly_together of this policy alone
        (flown,) = fly_together([spec], sc, episodes, seed)
        if isinstance(flown, str):
            raise NotApplicable(flown)
        return flown
    seeds = [episode_seed(seed, sc.key, e) for e in range(episodes)]
    cfg = spec.config_for(sc.config)
    core = FleetCore(cfg, n_worlds=1)
    bound = spec.bind(core, sc)
    return [rollout(core, bound, np.random.default_rng(s), seeds=[s]).episode(0)
            for s in seeds]


def fly_together(policies: Sequence[PolicySpec | str], scenario: BenchmarkScenario | str,
                 episodes: int, seed: int = 0) -> list[list[Episode] | str]:
    """:func:`run_episodes` of several policies at once, as the worlds of **one** core.

    The policies must fly the same config (:meth:`PolicySpec.config_for`; every scripted
    policy flies the scenario's own).  Policy p's K episodes are the worlds
    ``[p K, (p + 1) K)`` of a core of ``P K`` worlds, each world with the generator
    ``default_rng(seed)`` of its episode (:class:`~auv_coord_env.streams.WorldStreams`),
    so every policy meets the same draws as when it flies alone (``run_episodes``, which
    is this function for one policy, and its one-world path ``batch=False``:
    ``tests/test_benchmark.py`` compares every metric).
    The SMC / adaptive SMC policies among them (one or more) fly as one batched
    controller (``baselines.scripted.GroupedSMCPolicy``, its step compiled where numba is
    installed: the same numbers whichever policies fly beside them; the one-world path's
    numpy controllers agree to ~1e-13).
    What it saves: the core's per-step cost (the network's fault model, the observation
    builder) is paid once for all the policies instead of once each.

    Returns
    -------
    list
        Per policy, in order: its K episodes, or the reason (a string) why it cannot act
        in the scenario (:class:`NotApplicable`).
    """
    specs = [resolve_policy(p) if isinstance(p, str) else p for p in policies]
    sc = resolve_scenario(scenario)
    episodes = count_arg("episodes", episodes)
    seed = count_arg("seed", seed, low=0)
    if not specs:
        raise ValueError("policies: give at least one policy")
    out: list[list[Episode] | str] = [""] * len(specs)
    cfgs: dict[int, EnvConfig] = {}
    for i, spec in enumerate(specs):
        try:
            cfgs[i] = spec.config_for(sc.config)
        except NotApplicable as exc:
            out[i] = str(exc)
    if len(set(cfgs.values())) > 1:
        raise ValueError("policies: fly_together needs policies that fly the same config; "
                         "these differ (e.g. a learned policy's observation keys)")
    if not cfgs:
        return out
    cfg = next(iter(cfgs.values()))
    probe = FleetCore(cfg, n_worlds=1)  # which policies can act (independent of B)
    usable = []
    for i in cfgs:
        try:
            specs[i].bind(probe, sc)
            usable.append(i)
        except NotApplicable as exc:
            out[i] = str(exc)
    if not usable:
        return out
    core = FleetCore(cfg, n_worlds=episodes * len(usable))
    # the SMC family first, as one grouped controller over its worlds; then the others
    scripted = load_baselines().scripted  # the SMC policy classes
    made = {i: _make_scripted(specs[i], core, sc) if not specs[i].learned else None
            for i in usable}
    # (one SMC policy too: every batched SMC run then takes the grouped controller's
    # compiled step, so a policy's rows do not depend on which others fly beside it)
    smc = [i for i in usable if isinstance(made[i], scripted.SMCPolicy)]
    order = smc + [i for i in usable if i not in smc]
    blocks: list[Any] = []
    sizes: list[int] = []
    if smc:
        blocks.append(scripted.GroupedSMCPolicy([made[i] for i in smc for _ in range(episodes)]))
        sizes.append(episodes * len(smc))
    for i in order[len(smc):]:
        blocks.append(made[i] if made[i] is not None else specs[i].bind(core, sc))
        sizes.append(episodes)
    seeds = [episode_seed(seed, sc.key, e) for e in range(episodes)]
    # one generator per world, seeded as the one-world run's: every draw (initial
    # depths, mismatch, disturbances, network faults) is that episode's own
    streams = WorldStreams([np.random.default_rng(s) for _ in order for s in seeds])
    eps = rollout(core, PerWorld(blocks, sizes), streams, seeds=seeds * len(order)).episodes()
    for j, i in enumerate(order):
        out[i] = eps[j * episodes:(j + 1) * episodes]
    return out


def _depth_range(value: object) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in value)  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        raise ValueError(f"initial_depth_range: expected [low, high] in m, got {value!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo < hi):
        raise ValueError(f"initial_depth_range: must be [low, high] m with 0 <= low < high, "
                         f"got {value!r}")
    return lo, hi


def count_arg(name: str, value: object, low: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ValueError(f"{name}: expected an integer >= {low}, got {value!r}")
    return int(value)


def episode_metrics(ep: Episode, rudder_limit: float, band: float = SETTLE_BAND
                    ) -> dict[str, Any]:
    """The metric columns of one episode (the keys of :data:`METRICS` plus ``steps``,
    ``duration_s``, ``termination_reason``): :func:`auv_coord_env.metrics.episode_metrics`.

    Definitions: ``docs/benchmark.md``.  A terminated episode is measured over
    its flown part; it is never a success and never settled.
    """
    m = metrics.episode_metrics(ep.t, ep.depth, ep.desired_depth, ep.pitch, ep.rudder,
                                terminated=ep.termination_reason is not None, steps=ep.steps,
                                settle_band=band, delta_max=rudder_limit)
    m.pop("surface_convergence_time_s")
    m["termination_reason"] = ep.termination_reason
    return m


@dataclass(frozen=True)
class BenchmarkUnit:
    """One unit of work of the benchmark (a Ray task under ``--ray``): the ``episodes``
    seeded episodes of one scenario for one policy, or for several that fly the same
    config as the worlds of one core (:func:`fly_together`); ``keep`` logs per policy are
    returned for the figures."""

    policies: tuple[PolicySpec, ...]
    scenario: BenchmarkScenario
    episodes: int
    seed: int
    batch: bool
    band: float
    keep: int


#: What a unit gives per policy: its ``results.csv`` rows and first ``keep`` logs, or the
#: reason (a string) why it cannot act in the scenario.
UnitOutcome = tuple[list[dict[str, Any]], list[Episode]] | str


def fly_policies(specs: Sequence[PolicySpec], scenario: BenchmarkScenario, episodes: int,
                 seed: int, batch: bool = True) -> list[list[Episode] | str]:
    """Per policy: its episodes (:func:`fly_together`; ``batch=False``: one
    :func:`run_episodes` each), or why it cannot act in the scenario."""
    if batch:
        return fly_together(specs, scenario, episodes, seed)
    out: list[list[Episode] | str] = []
    for spec in specs:
        try:
            out.append(run_episodes(spec, scenario, episodes, seed, batch=False))
        except NotApplicable as exc:
            out.append(str(exc))
    return out


def group_policies(specs: Sequence[PolicySpec], scenario: BenchmarkScenario,
                   group: bool = True) -> list[tuple[PolicySpec, ...]]:
    """The policies in the groups that can fly together in ``scenario`` (the same
    :meth:`PolicySpec.config_for`: every scripted policy, a learned one trained on the
    scenario's observation), in order of first appearance; ``group=False``: one each."""
    groups: dict[Any, list[PolicySpec]] = {}
    for spec in specs:
        key: Any = (id(spec),)  # alone
        if group:
            try:
                key = spec.config_for(scenario.config)
            except NotApplicable:
                pass
        groups.setdefault(key, []).append(spec)
    return [tuple(g) for g in groups.values()]


def fly_benchmark_unit(unit: BenchmarkUnit) -> list[UnitOutcome]:
    """Per policy of the unit, in order: its rows and logs, or why it cannot act."""
    sc = unit.scenario
    flown = fly_policies(unit.policies, sc, unit.episodes, unit.seed, unit.batch)
    limit = float(min(v.rudder_limit for v in sc.config.vehicles))
    out: list[UnitOutcome] = []
    for spec, eps in zip(unit.policies, flown):
        if isinstance(eps, str):
            out.append(eps)
            continue
        rows = []
        for e, log in enumerate(eps):
            row = {"policy": spec.name, "scenario": sc.name, "episode": e, "seed": log.seed,
                   "initial_depths_m": ";".join(f"{z:.6f}" for z in log.initial_depths)}
            row.update(episode_metrics(log, limit, unit.band))
            rows.append({c: row.get(c) for c in CSV_COLUMNS})
        out.append((rows, eps[:unit.keep]))
    return out


def plan_units(policies: Sequence[PolicySpec], scenarios: Sequence[BenchmarkScenario],
               episodes: int, seed: int, *, batch: bool = True, group: bool = True,
               band: float = SETTLE_BAND, keep: int = 1) -> list[BenchmarkUnit]:
    """The benchmark's units: per scenario, :func:`group_policies` (with ``group`` and
    ``batch``; otherwise one unit per policy)."""
    return [BenchmarkUnit(g, sc, episodes, seed, batch, band, keep) for sc in scenarios
            for g in group_policies(policies, sc, group and batch)]


# ------------------------------------------------------------------ results
@dataclass
class BenchmarkResult:
    """What :func:`run_benchmark` measured.

    ``rows``: one dict per policy, scenario and episode (:data:`CSV_COLUMNS`);
    ``summary``: :func:`summarize` of the rows; ``skipped``: (policy, scenario,
    reason) of pairs that cannot run; ``logs``: the first ``plot_episodes``
    episodes per (scenario, policy); ``settings``; ``files``: what was written.
    """

    rows: list[dict[str, Any]]
    summary: dict[str, dict[str, dict[str, Any]]]
    skipped: list[tuple[str, str, str]]
    logs: dict[tuple[str, str], list[Episode]]
    settings: dict[str, Any]
    files: list[Path] = field(default_factory=list)


def run_benchmark(
    policies: str | Sequence[str] = SCRIPTED,
    scenarios: str | Sequence[str | PathLike | BenchmarkScenario] = ("paper",),
    episodes: int = 10,
    seed: int = 0,
    out: str | PathLike | None = None,
    *,
    duration: float | None = None,
    initial_depth_range: tuple[float, float] | None = PAPER_DEPTH_RANGE,
    batch: bool = True,
    group: bool = True,
    band: float = SETTLE_BAND,
    plot_episodes: int = 1,
    progress: Callable[[str], None] | None = None,
    command: str | None = None,
    ray: str | None = None,
    workers: int = 1,
) -> BenchmarkResult:
    """Fly every policy on the same seeded episodes of every scenario; optionally write DIR.

    Parameters
    ----------
    policies
        Names (or one comma-separated string): :func:`scripted_policies`,
        ``ppo:PATH``, ``sac:PATH``; ``"scripted"`` (the default) stands for every
        scripted policy.  All are resolved (and learned models
        loaded) before anything runs.
    scenarios
        Names, paths or :class:`BenchmarkScenario` objects (:func:`resolve_scenario`).
    episodes
        K >= 1 episodes per scenario.
    seed
        S >= 0; episode e of scenario s has seed :func:`episode_seed` ``(S, s, e)``.
    out
        Output directory (created): ``results.csv``, ``summary.md``,
        ``summary.json``, ``depth_<scenario>.png``, ``bar_<metric>.png``.
        None: nothing is written.
    duration
        Episode length override [s] for every scenario (None: each scenario's).
    initial_depth_range
        [low, high] m: every episode of every named scenario draws its initial depths
        uniformly from it, from the episode's seed (default :data:`PAPER_DEPTH_RANGE`);
        None: each scenario's own initial condition (a :class:`BenchmarkScenario`
        passed in is always flown as it is).
    batch
        Fly the K episodes as K worlds of one core (fast); False: one episode
        at a time, each exactly ``parallel_env(...).reset(seed=seed)``.
    group
        With ``batch``: the policies that fly the same config (every scripted one) fly
        together as the worlds of one core per scenario (:func:`fly_together`; the same
        episodes and rows); False: one core per policy and scenario.
    band
        Settling / success band [m] (0.2).
    plot_episodes
        Episodes per scenario drawn in the depth figures (and kept in ``logs``).
    progress
        Called with a line per finished (policy, scenario), e.g. ``print``.
    command
        The command line, recorded in ``summary.md``.
    ray
        None: fly here.  A Ray address (``"local"``, ``"auto"``, ``HOST:PORT``): one Ray
        task per unit (the group of policies of a scenario, see ``group``;
        :func:`~auv_coord_env.distributed.run_tasks`); the rows are those of the local
        run, in the same order.
    workers
        Without ``ray``: the units (one per group of policies and scenario) run in this
        many spawned processes of this machine (1: here, one after the other); the
        rows are the same, in the same order.

    Raises
    ------
    ValueError
        Unknown or duplicate policy / scenario names (naming them), or no
        policy that can run in any scenario.
    """
    pol_specs = policy_names(policies)
    sc_specs = split_names(scenarios) if isinstance(scenarios, str) else list(scenarios)
    if not pol_specs:
        raise ValueError("policies: give at least one policy")
    if not sc_specs:
        raise ValueError("scenarios: give at least one scenario")
    resolved = [resolve_policy(p) for p in pol_specs]
    names = [p.name for p in resolved]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"policies: duplicate policy name(s) {dup}")
    if initial_depth_range is not None:
        initial_depth_range = _depth_range(initial_depth_range)
    scs = [resolve_scenario(s, initial_depth_range).with_duration(duration) for s in sc_specs]
    sc_names = [s.name for s in scs]
    dup = sorted({n for n in sc_names if sc_names.count(n) > 1})
    if dup:
        raise ValueError(f"scenarios: duplicate scenario name(s) {dup}")
    episodes = count_arg("episodes", episodes)
    seed = count_arg("seed", seed, low=0)
    plot_episodes = count_arg("plot_episodes", plot_episodes, low=0)

    rows: list[dict[str, Any]] = []
    skipped: list[tuple[str, str, str]] = []
    logs: dict[tuple[str, str], list[Episode]] = {}
    units = plan_units(resolved, scs, episodes, seed, batch=batch, group=group, band=band,
                       keep=plot_episodes)
    outcomes: dict[tuple[str, str], UnitOutcome] = {}
    # worker processes: one pool for the units and then the figures, and a scenario's
    # trajectory figures are queued as soon as its last unit is in (they fill the
    # workers' idle tail while the last units fly)
    tasks = len(units) + (2 * len(scs) + _BAR_TASKS if out is not None else 0)
    pool = LocalPool(min(workers, tasks)) if ray is None and workers > 1 else None
    # the early figures go to a staging folder until the run has succeeded: a run that
    # fails leaves DIR as it was (no new figures beside an older results.csv)
    stage = Path(out) / _STAGE if out is not None else None
    left = {sc.name: sum(u.scenario.name == sc.name for u in units) for sc in scs}
    figures: dict[str, Callable[[], list[Path]]] = {}

    def collect(i: int, unit_outcomes: list[UnitOutcome]) -> None:
        sc = units[i].scenario
        for spec, outcome in zip(units[i].policies, unit_outcomes):
            outcomes[(sc.name, spec.name)] = outcome
            if not progress:
                continue
            if isinstance(outcome, str):  # NotApplicable
                progress(f"skipped {outcome}")
            else:
                ok = sum(r["success"] for r in outcome[0])
                progress(f"{spec.name:>12} on {sc.name}: {episodes} episodes, success "
                         f"{ok}/{episodes}")
        left[sc.name] -= 1
        if pool is not None and out is not None and not left[sc.name]:
            assert stage is not None
            stage.mkdir(parents=True, exist_ok=True)
            figures.update(_queue_trajectory_figures(pool, sc.name, names, band, {
                (sc.name, p): o[1] for (s, p), o in outcomes.items()
                if s == sc.name and not isinstance(o, str)}, stage))

    try:
        run_tasks(fly_benchmark_unit, units, ray, workers=workers, on_result=collect,
                  pool=pool)
        for sc in scs:  # rows in (scenario, policy) order, however the units were formed
            for spec in resolved:
                outcome = outcomes[(sc.name, spec.name)]
                if isinstance(outcome, str):
                    skipped.append((spec.name, sc.name, outcome))
                else:
                    rows.extend(outcome[0])
                    logs[(sc.name, spec.name)] = outcome[1]
        if not rows:
            raise ValueError(f"no policy can run in these scenarios: {skipped}")
        settings = {
            "policies": names, "scenarios": sc_names, "episodes": episodes, "seed": seed,
            "duration_s": {s.name: s.config.duration for s in scs}, "batch": batch,
            "group": group, "band_m": band,
            "initial_depth_range_m": None if initial_depth_range is None
            else list(initial_depth_range),
            "descriptions": {s.name: s.description for s in scs}, "command": command,
        }
        result = BenchmarkResult(rows, summarize(rows), skipped, logs, settings)
        if out is not None:
            result.files = write_outputs(result, Path(out), workers=workers, pool=pool,
                                         drawing=figures)
    except BaseException:
        if pool is not None:
            pool.close(cancel=True)
        if stage is not None:
            shutil.rmtree(stage, ignore_errors=True)
        raise
    if pool is not None:
        pool.close()
    return result


def _queue_trajectory_figures(pool: LocalPool, scenario: str, policies: Sequence[str],
                              band: float, logs: dict[tuple[str, str], list[Episode]],
                              out: Path) -> dict[str, Callable[[], list[Path]]]:
    """Queue one scenario's depth and overlay figures in ``pool``, drawn into ``out``:
    ``{"depths:<scenario>": wait, "overlays:<scenario>": wait}``.  The task carries what
    :func:`plot_depths` and :func:`plot_overlays` read (the scenario's logs, its name,
    the policies, the band), nothing else pickled."""
    one = BenchmarkResult([], {}, [], logs, {"scenarios": [scenario],
                                             "policies": list(policies), "band_m": band})
    return {f"{kind}:{scenario}": pool.submit(_draw_figures, (kind, one, out))
            for kind in ("depths", "overlays")}


def summarize(rows: Sequence[Mapping[str, Any]], confidence: float = 0.95
              ) -> dict[str, dict[str, dict[str, Any]]]:
    """``{scenario: {policy: {...}}}``, per metric column of :data:`METRICS`:

    * ``{"mean", "half_width", "n"}``: the mean and Student-t half-width of
      :func:`auv_coord_env.metrics.mean_ci`;
    * for the 0/1 columns :data:`PROPORTION_COLUMNS` instead ``{"mean", "half_width":
      None, "low", "high", "n", "k", "interval": "wilson"}``: the rate ``k / n`` and
      the Wilson score bounds of :func:`auv_coord_env.metrics.proportion_ci`
      (``half_width`` None: the interval is not symmetric, and a reader that only
      knows ``mean ± half_width`` shows no interval rather than a wrong one);

    None values dropped; an all-None column gives mean None (and low / high None) and
    n 0.  Plus ``episodes`` and ``termination_reasons`` (``{reason: count}``)."""
    groups: dict[str, dict[str, list[Mapping[str, Any]]]] = {}
    for r in rows:
        groups.setdefault(r["scenario"], {}).setdefault(r["policy"], []).append(r)
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for sc, by_policy in groups.items():
        out[sc] = {}
        for pol, rs in by_policy.items():
            entry: dict[str, Any] = {"episodes": len(rs)}
            for m in METRICS:
                entry[m.column] = _stat([r[m.column] for r in rs], m.proportion, confidence)
            reasons: dict[str, int] = {}
            for r in rs:
                if r["termination_reason"]:
                    reasons[r["termination_reason"]] = reasons.get(r["termination_reason"], 0) + 1
            entry["termination_reasons"] = reasons
            out[sc][pol] = entry
    return out


def _stat(values: Sequence[Any], proportion: bool, confidence: float) -> dict[str, Any]:
    """One metric's summary entry (see :func:`summarize`)."""
    empty = all(v is None for v in values)
    if not proportion:
        if empty:
            return {"mean": None, "half_width": None, "n": 0}
        ci = metrics.mean_ci(values, confidence)
        return {"mean": ci.mean, "half_width": ci.half_width, "n": ci.n}
    if empty:
        return {"mean": None, "half_width": None, "low": None, "high": None, "n": 0, "k": 0,
                "interval": "wilson"}
    pc = metrics.proportion_ci(values, confidence)
    return {"mean": pc.mean, "half_width": None, "low": pc.low, "high": pc.high, "n": pc.n,
            "k": pc.k, "interval": "wilson"}


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


def write_results(rows: Sequence[Mapping[str, Any]], path: str | PathLike) -> Path:
    """``results.csv``: :data:`CSV_COLUMNS`, floats at full precision (``repr``), None empty."""
    p = Path(path)
    with atomic_write(p, newline="") as fh:  # a killed run leaves no partial CSV
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(CSV_COLUMNS)
        for r in rows:
            w.writerow([_cell(r.get(c)) for c in CSV_COLUMNS])
    return p


def read_results(path: str | PathLike, str_columns: Iterable[str] = ()
                 ) -> list[dict[str, Any]]:
    """Read ``results.csv`` back (ints, floats, empty cells as None); ``str_columns``:
    further text columns (e.g. the robustness sweep's)."""
    text_cols = {*_STR_COLUMNS, *str_columns}
    out = []
    with Path(path).open(newline="") as fh:
        for raw in csv.DictReader(fh):
            row: dict[str, Any] = {}
            for k, v in raw.items():
                if v == "":
                    row[k] = None
                elif k in text_cols:
                    row[k] = v
                elif k in _INT_COLUMNS:
                    row[k] = int(v)
                else:
                    row[k] = float(v)
            out.append(row)
    return out


def fmt_rate(mean: float | None, low: float | None, high: float | None) -> str:
    """A rate with its bounds in per cent: ``100 % [72, 100]``."""
    if mean is None:
        return "-"
    if low is None or high is None:
        return f"{100 * mean:.0f} %"
    return f"{100 * mean:.0f} % [{100 * low:.0f}, {100 * high:.0f}]"


def _fmt_ci(stat: Mapping[str, Any], fmt: str) -> str:
    if "low" in stat:  # a proportion: asymmetric Wilson bounds
        return fmt_rate(stat["mean"], stat["low"], stat["high"])
    if stat["mean"] is None:
        return "-"
    text = fmt.format(stat["mean"])
    hw = stat["half_width"]
    if hw is not None and math.isfinite(hw) and hw > 0 and hw > 1e-6 * abs(stat["mean"]):
        text += " ± " + fmt.format(hw)
    return text


def format_summary(result: BenchmarkResult) -> str:
    """``summary.md``: settings, then per scenario one table (mean ± 95 % half-width;
    the 0/1 columns as a rate in per cent with the 95 % Wilson bounds)."""
    s = result.settings
    lines = ["# Benchmark summary", ""]
    if s.get("command"):
        lines += ["```", s["command"], "```", ""]
    lines += [
        (f"Episodes per scenario: {s['episodes']}, seed {s['seed']}, "
         f"{'batched' if s['batch'] else 'one world per episode'}; band {s['band_m']} m. "
         "Cells: mean ± half-width of the 95 % Student-t interval over episodes "
         "(`metrics.mean_ci`; no ± when the half-width is below 1e-6 of the mean, e.g. "
         f"all values equal). {', '.join(PROPORTION_COLUMNS)}: per cent of episodes with "
         "the 95 % Wilson score interval in brackets, e.g. `100 % [72, 100]` for 10 of 10 "
         "(`metrics.proportion_ci`). Settling time: mean over settled episodes only (n in "
         "the `settled` column). Definitions: `docs/benchmark.md`."),
        "",
    ]
    cols = list(METRICS)
    for sc, by_policy in result.summary.items():
        lines += [f"## {sc}", "", s["descriptions"].get(sc, ""),
                  f"Duration {s['duration_s'][sc]:g} s.", ""]
        head = ["policy", *(f"{m.label} [{m.unit}]" if m.unit != "-" else m.label for m in cols),
                "terminations"]
        lines.append("| " + " | ".join(head) + " |")
        lines.append("|" + "---|" * len(head))
        for pol, entry in by_policy.items():
            cells = [f"`{pol}`"]
            for m in cols:
                cell = _fmt_ci(entry[m.column], m.fmt)
                if m.column == "depth_settling_time_s" and entry[m.column]["n"]:
                    cell += f" (n={entry[m.column]['n']})"
                cells.append(cell)
            reasons = entry["termination_reasons"]
            cells.append(", ".join(f"{k}: {v}" for k, v in sorted(reasons.items())) or "none")
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    if result.skipped:
        lines += ["## Not applicable", ""]
        lines += [f"* `{p}` on `{sc}`: {why}" for p, sc, why in result.skipped]
        lines.append("")
    return "\n".join(lines)


def slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_") or "scenario"


def _draw_figures(task: tuple[str, BenchmarkResult, Path]) -> list[Path]:
    """One figure family of :func:`write_outputs` (a module-level function: a task of
    :func:`~auv_coord_env.distributed.run_tasks`); ``"bars:<i>:<n>"``: every n-th bar
    chart from the i-th."""
    kind, result, out = task
    if kind.startswith("bars:"):
        first, step = (int(x) for x in kind.split(":")[1:])
        return plot_bars(result, out, METRICS[first::step])
    draw = {"depths": plot_depths, "overlays": plot_overlays, "bars": plot_bars}[kind]
    return draw(result, out)


#: Where :func:`run_benchmark` has a scenario's figures drawn before the run has ended.
_STAGE = ".drawing"

#: The bar charts in this many tasks when there are worker processes (13 charts,
#: ~0.6 s each: in one task they are the last worker's long tail).
_BAR_TASKS = 3


def write_outputs(result: BenchmarkResult, out: Path, workers: int = 1,
                  pool: LocalPool | None = None,
                  drawing: Mapping[str, Callable[[], list[Path]]] | None = None) -> list[Path]:
    """Write results.csv, summary.md, summary.json and the figures into ``out``; the
    figures in ``workers`` processes, or in ``pool`` (the same PNGs).  ``drawing``:
    figure tasks already queued in ``pool``, ``"depths:<scenario>"`` /
    ``"overlays:<scenario>"`` -> the wait for their paths (files drawn into
    ``out/.drawing`` are moved into ``out``); the others are queued here."""
    out.mkdir(parents=True, exist_ok=True)
    files = [write_results(result.rows, out / "results.csv")]
    md = out / "summary.md"
    atomic_write_text(md, format_summary(result))
    js = out / "summary.json"
    doc = {"settings": result.settings, "summary": result.summary, "skipped": result.skipped}
    atomic_write_text(js, json.dumps(_finite_or_none(doc), indent=2, default=_json_default,
                                     allow_nan=False))
    files += [md, js]
    # the bars need only the summary: no logs pickled to their worker
    light = dataclasses.replace(result, logs={}, rows=[])
    if pool is None and workers == 1:
        for kind, res in (("depths", result), ("overlays", result), ("bars", light)):
            files += _draw_figures((kind, res, out))
        return files
    own = pool if pool is not None else LocalPool(min(workers, 3))
    try:
        queued = dict(drawing or {})
        for sc in result.settings["scenarios"]:
            if f"depths:{sc}" not in queued:
                queued.update(_queue_trajectory_figures(
                    own, sc, result.settings["policies"], result.settings["band_m"],
                    {k: v for k, v in result.logs.items() if k[0] == sc}, out))
        bars = [own.submit(_draw_figures, (f"bars:{i}:{_BAR_TASKS}", light, out))
                for i in range(_BAR_TASKS)]
        for kind in ("depths", "overlays"):
            for sc in result.settings["scenarios"]:
                for path in queued[f"{kind}:{sc}"]():
                    if path.parent != out:  # drawn early, into the staging folder
                        os.replace(path, out / path.name)
                        path = out / path.name
                    files.append(path)
        by_name = {p.name: p for wait in bars for p in wait()}
        files += [by_name[f"bar_{m.column}.png"] for m in METRICS
                  if f"bar_{m.column}.png" in by_name]
    finally:
        if own is not pool:
            own.close()
        shutil.rmtree(out / _STAGE, ignore_errors=True)
    return files


def _finite_or_none(value: Any) -> Any:
    """Strict-JSON copy: NaN / inf (the half-width of a single value) become None."""
    if isinstance(value, dict):
        return {k: _finite_or_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite_or_none(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _json_default(value: Any) -> Any:
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating,)):
        return float(value)
    raise TypeError(f"not JSON serialisable: {value!r}")


# ------------------------------------------------------------------ figures
def new_figure(**kw: Any) -> Any:
    """A pyplot-free figure (no global backend state: safe in notebooks and threads)."""
    from matplotlib.figure import Figure

    return Figure(**kw)


def plot_depths(result: BenchmarkResult, out: Path) -> list[Path]:
    """``depth_<scenario>.png``: one panel per policy, every vehicle of the kept episodes
    (episode 0 solid, later ones faint), z_d dashed."""
    paths = []
    for sc in result.settings["scenarios"]:
        pols = [p for p in result.settings["policies"] if result.logs.get((sc, p))]
        if not pols:
            continue
        ncol = min(3, len(pols))
        nrow = math.ceil(len(pols) / ncol)
        fig = new_figure(figsize=(4.6 * ncol, 3.3 * nrow))
        axes = np.atleast_1d(fig.subplots(nrow, ncol, sharex=True, sharey=True, squeeze=False)
                             ).ravel()
        for ax, pol in zip(axes, pols):
            for e, log in enumerate(result.logs[(sc, pol)]):
                for i in range(log.depth.shape[1]):
                    ax.plot(log.t, log.depth[:, i], lw=0.9 if e == 0 else 0.6,
                            alpha=1.0 if e == 0 else 0.35, color=f"C{i}",
                            label=f"AUV {i + 1}" if e == 0 else None)
                if e == 0:
                    ax.plot(log.t, log.desired_depth, "k--", lw=0.8, label="z_d")
                    if log.termination_reason:
                        ax.axvline(log.t[-1], color="r", lw=0.8)
            ax.set_title(pol, fontsize=10)
            ax.grid(alpha=0.3)
        for ax in axes[len(pols):]:
            ax.set_visible(False)
        axes[0].invert_yaxis()  # shared y: depth points down
        axes[0].legend(fontsize=7, loc="best")
        for ax in axes[-ncol:]:
            ax.set_xlabel("time [s]")
        for r in range(nrow):
            axes[r * ncol].set_ylabel("depth [m]")
        n = max(len(v) for k, v in result.logs.items() if k[0] == sc)
        fig.suptitle(f"Depths, scenario {sc} (first {n} episode{'s' if n > 1 else ''})")
        fig.tight_layout()
        fig.set_layout_engine(None)  # else savefig lays out (draws) it again
        path = out / f"depth_{slug(sc)}.png"
        atomic_savefig(fig, path, dpi=100)
        paths.append(path)
    return paths


def plot_overlays(result: BenchmarkResult, out: Path) -> list[Path]:
    """``depth_overlay_<scenario>.png``: episode 0 of every policy on common axes (the same
    initial depths): left the fleet-mean depth with z_d, right the worst vehicle's
    abs(z_i - z_d) on a log scale with the settling band; an x where an episode terminated."""
    paths = []
    for sc in result.settings["scenarios"]:
        pols = [p for p in result.settings["policies"] if result.logs.get((sc, p))]
        if not pols:
            continue
        fig = new_figure(figsize=(10, 3.6))
        ax_z, ax_e = fig.subplots(1, 2, sharex=True)
        zd = None
        for j, pol in enumerate(pols):
            log = result.logs[(sc, pol)][0]
            if log.t.shape[0] < 2:
                continue
            err = np.abs(log.depth - log.desired_depth[:, None]).max(axis=1)
            ls = ("-", "--", "-.", ":")[j % 4]  # equal curves (smc / asmc) stay visible
            ax_z.plot(log.t, log.depth.mean(axis=1), color=f"C{j}", lw=1.0, ls=ls, label=pol)
            ax_e.plot(log.t, np.maximum(err, 1e-4), color=f"C{j}", lw=1.0, ls=ls, label=pol)
            if log.termination_reason:
                ax_z.plot(log.t[-1], log.depth[-1].mean(), "x", color=f"C{j}", ms=7)
            zd = log if zd is None or log.t.shape[0] > zd.t.shape[0] else zd
        if zd is not None:
            ax_z.plot(zd.t, zd.desired_depth, "k--", lw=0.8, label="z_d")
        band = result.settings["band_m"]
        ax_e.axhline(band, color="k", ls=":", lw=0.8, label=f"band {band:g} m")
        ax_e.set_yscale("log")
        ax_z.invert_yaxis()
        ax_z.set_ylabel("fleet-mean depth [m]")
        ax_e.set_ylabel("max_i |z_i - z_d| [m]")
        for ax in (ax_z, ax_e):
            ax.set_xlabel("time [s]")
            ax.grid(alpha=0.3)
        ax_z.legend(fontsize=7, loc="best")
        fig.suptitle(f"Scenario {sc}, episode 0 (the same initial depths for every policy)",
                     fontsize=10)
        fig.tight_layout()
        fig.set_layout_engine(None)  # else savefig lays out (draws) it again
        path = out / f"depth_overlay_{slug(sc)}.png"
        atomic_savefig(fig, path, dpi=100)
        paths.append(path)
    return paths


def error_bar(stat: Mapping[str, Any]) -> tuple[float, float]:
    """(below, above) the mean: the Wilson bounds of a proportion, else ± half-width
    (0 where there is none)."""
    if stat.get("low") is not None and stat.get("high") is not None:
        # max(0, ...): matplotlib rejects a negative error from round-off
        return max(0.0, stat["mean"] - stat["low"]), max(0.0, stat["high"] - stat["mean"])
    hw = stat.get("half_width")
    hw = hw if hw is not None and math.isfinite(hw) else 0.0
    return hw, hw


def plot_bars(result: BenchmarkResult, out: Path, metrics: Sequence[Metric] = METRICS
              ) -> list[Path]:
    """``bar_<metric>.png``: per metric (of ``metrics``), groups = scenarios, bars =
    policies, 95 % CI bars (Student-t; the Wilson bounds for the 0/1 columns)."""
    paths = []
    scs = result.settings["scenarios"]
    pols = result.settings["policies"]
    width = 0.8 / max(1, len(pols))
    for m in metrics:
        fig = new_figure(figsize=(max(5.0, 1.2 + 1.1 * len(scs) * max(1, len(pols)) * 0.5), 3.6))
        ax = fig.subplots()
        values = []
        for j, pol in enumerate(pols):
            xs, ys, lo, hi = [], [], [], []
            for g, sc in enumerate(scs):
                stat = result.summary.get(sc, {}).get(pol, {}).get(m.column)
                if stat is None or stat["mean"] is None:
                    continue
                xs.append(g + (j - (len(pols) - 1) / 2) * width)
                ys.append(stat["mean"])
                below, above = error_bar(stat)
                lo.append(below)
                hi.append(above)
            values += ys
            if xs:
                ax.bar(xs, ys, width * 0.95, yerr=[lo, hi], capsize=3, color=f"C{j}",
                       label=pol)
        positive = [v for v in values if v > 0]
        if positive and min(values) >= 0 and max(positive) / min(positive) > 30:
            ax.set_yscale("log")
        ax.set_xticks(range(len(scs)))
        ax.set_xticklabels(scs)
        unit = "" if m.unit == "-" else f" [{m.unit}]"
        ax.set_ylabel(f"{m.label}{unit}")
        what = "rate and 95 % Wilson interval" if m.proportion else "mean and 95 % interval"
        ax.set_title(f"{m.column}: {what} ({result.settings['episodes']} episodes)",
                     fontsize=9)
        ax.grid(alpha=0.3, axis="y")
        if values:
            ax.legend(fontsize=7, loc="best")
        else:
            ax.text(0.5, 0.5, "no values (e.g. no episode settled)", ha="center",
                    transform=ax.transAxes)
        fig.tight_layout()
        fig.set_layout_engine(None)  # else savefig lays out (draws) it again
        path = out / f"bar_{m.column}.png"
        atomic_savefig(fig, path, dpi=100)
        paths.append(path)
    return paths
