"""Robustness to imperfect communication: packet loss, delay, switching topologies (issue 5).

``run_robustness(policies, scenarios=("paper",), episodes=K, seed=S, out=DIR)``
(also ``auv-coord robustness``) flies every policy on K episodes of each base
scenario under a sweep of communication faults (:func:`conditions`):

* **loss**: independent (Bernoulli) loss of every follower packet with
  probability ``p`` in :data:`LOSS_LEVELS` (0 ... 50 %);
* **delay**: every follower packet arrives ``d`` seconds late, ``d`` in
  :data:`DELAY_LEVELS_S` (0 ... 2 s, i.e. ``round(d / dt)`` control steps);
* **switching**: Markov link failures of every follower link with a mean
  outage of :data:`MEAN_OUTAGE_S` seconds and a long-run availability in
  :data:`LINK_AVAILABILITY`, and two deterministic schedules during the
  transient (the fleet has not converged yet): ``schedule``
  (:func:`switching_schedule`: the base graph, then a chain, a star and the
  base graph again) and ``isolation`` (:func:`isolation_schedule`: vehicle 2
  hears nobody for a while, so it holds its last reference depth, then the base
  graph is back).

The leader link (the desired depth) stays ideal (``LinkFaults.leader_faults =
False``, ``faults/network.py``): every fault hits what the vehicles tell each
other.  Lost or late packets are held (zero-order hold, ``age`` grows); a
receiver without any usable input holds its last reference depth.

Every condition of a base scenario uses the base scenario's episode seeds
(the same initial depths at every level: common random numbers, so the curves
compare levels, not draws); each episode's fault draws come from its own
generator, ``default_rng`` of its episode seed.  Outputs in DIR:
``robustness.csv`` (one row per policy, condition and episode; the columns of
the benchmark's ``results.csv`` plus ``base_scenario``, ``sweep``, ``level``,
``condition`` in front and ``depth_iae_ratio`` at the end: the episode's IAE over
the fault-free IAE of the same policy and episode), ``robustness_summary.csv``,
``robustness.md`` (tables of depth IAE, IAE ratio, success rate and final depth
error), and per base scenario the figures ``robustness_loss_<s>.png``,
``robustness_delay_<s>.png`` and ``robustness_switching_<s>.png`` (depth IAE, IAE
ratio and success rate with 95 % intervals: Student-t for the means, Wilson score
for the 0/1 rates).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from os import PathLike
from pathlib import Path
from typing import Any

from .. import metrics
from ..distributed import run_tasks  # imports ray only when given an address
from ..files import atomic_savefig, atomic_write, atomic_write_text
from .benchmark import (
    CSV_COLUMNS,
    PAPER_DEPTH_RANGE,
    PROPORTION_COLUMNS,
    SCRIPTED,
    SETTLE_BAND,
    BenchmarkScenario,
    count_arg,
    episode_metrics,
    error_bar,
    fly_policies,
    fmt_rate,
    group_policies,
    new_figure,
    policy_names,
    read_results,
    resolve_policy,
    resolve_scenario,
    slug,
    split_names,
)

__all__ = [
    "DELAY_LEVELS_S",
    "LINK_AVAILABILITY",
    "LOSS_LEVELS",
    "MEAN_OUTAGE_S",
    "ROBUSTNESS_COLUMNS",
    "SUMMARY_COLUMNS",
    "SWEEPS",
    "Condition",
    "RobustnessResult",
    "conditions",
    "isolation_schedule",
    "read_robustness",
    "run_robustness",
    "switching_schedule",
]

#: Packet-loss probabilities of the loss sweep.
LOSS_LEVELS: tuple[float, ...] = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5)
#: Delays [s] of the delay sweep (rounded to control steps).
DELAY_LEVELS_S: tuple[float, ...] = (0.0, 0.5, 1.0, 1.5, 2.0)
#: Long-run fraction of time each follower link is up, Markov failures.
LINK_AVAILABILITY: tuple[float, ...] = (1.0, 0.9, 0.7, 0.5)
#: Mean outage of a failed link [s] (p_recover = dt / MEAN_OUTAGE_S per step).
MEAN_OUTAGE_S: float = 2.0
#: Switch times of :func:`switching_schedule`, as fractions of the episode duration
#: (chain from 6 s, star from 15 s, the base graph from 30 s of a 300 s episode: inside
#: the transient; switches after the fleet has settled change nothing measurable).
SCHEDULE_FRACTIONS: tuple[float, ...] = (0.02, 0.05, 0.1)
#: Window of :func:`isolation_schedule`, as fractions of the episode duration
#: (vehicle 2 hears nobody from 10 s to 60 s of a 300 s episode).
ISOLATION_FRACTIONS: tuple[float, float] = (1 / 30, 0.2)
#: The sweeps, in plotting order.
SWEEPS: tuple[str, ...] = ("loss", "delay", "switching")

#: Extra columns of ``robustness.csv`` (before the benchmark's).
ROBUSTNESS_COLUMNS: tuple[str, ...] = ("base_scenario", "sweep", "level", "condition")
#: Column after the benchmark's: the episode's depth IAE divided by the IAE of the same
#: policy, base scenario and episode without faults (paired: the same initial depths).
RATIO_COLUMN = "depth_iae_ratio"
#: Every column of ``robustness.csv``, in order.
ALL_COLUMNS: tuple[str, ...] = (*ROBUSTNESS_COLUMNS, *CSV_COLUMNS, RATIO_COLUMN)


@dataclass(frozen=True)
class Condition:
    """One fault level: ``sweep`` in :data:`SWEEPS` (or ``"none"``: the fault-free
    baseline, level 0 of every sweep), numeric ``level`` (loss probability, delay
    [s], link availability; the schedule has ``nan``), ``label`` (unique per base
    scenario) and the config ``keys`` that impose it."""

    sweep: str
    level: float
    label: str
    keys: Mapping[str, Any] = field(default_factory=dict)


def switching_schedule(config: Any, fractions: Sequence[float] = SCHEDULE_FRACTIONS
                       ) -> list[list[Any]]:
    """A topology schedule ``[[t, graph], ...]`` for ``config``'s graph (N >= 2).

    With ``t_k = fractions[k] * duration``: from ``t_0`` a chain, from ``t_1`` a
    star (everyone hears v0 directly), from ``t_2`` the base graph again.
    """
    if config.n_vehicles < 2:
        return []
    times = [round(f * config.duration, 6) for f in fractions]
    graphs = ["chain", "star", config.comm_graph.adjacency.tolist()]
    return [[float(t), g] for t, g in zip(times, graphs)]


def isolation_schedule(config: Any, fractions: Sequence[float] = ISOLATION_FRACTIONS,
                       vehicle: int = 2) -> list[list[Any]]:
    """A schedule that cuts every in-link of ``vehicle`` (1-based) from ``t_0`` to ``t_1``
    (``t_k = fractions[k] * duration``), then restores the base graph.

    The isolated vehicle applies the network's isolation policy (``hold``: it keeps
    its last reference depth, ``faults/network.py``); vehicles that hear only it are
    disconnected from v0 meanwhile.  Empty for N < ``vehicle``.
    """
    if config.n_vehicles < vehicle:
        return []
    base = config.comm_graph.adjacency
    cut = base.copy()
    cut[vehicle, :] = 0.0
    t0, t1 = (round(f * config.duration, 6) for f in fractions)
    return [[float(t0), cut.tolist()], [float(t1), base.tolist()]]


def conditions(config: Any, *, loss_levels: Sequence[float] = LOSS_LEVELS,
               delay_levels_s: Sequence[float] = DELAY_LEVELS_S,
               availability: Sequence[float] = LINK_AVAILABILITY,
               schedule: bool = True) -> list[Condition]:
    """The fault conditions for a base ``config`` (its own faults are replaced).

    Level 0 of each sweep (loss 0, delay 0, availability 1) is the one
    fault-free baseline condition (``sweep = "none"``), flown once.  ``schedule``:
    add the two deterministic switching conditions ``schedule``
    (:func:`switching_schedule`) and ``isolation`` (:func:`isolation_schedule`).
    """
    dt = config.control_dt
    out = [Condition("none", 0.0, "none", {"link_faults": None, "topology": None})]
    for p in loss_levels:
        if p > 0:
            out.append(Condition("loss", float(p), f"loss={p:g}",
                                 {"link_faults": {"loss_probability": float(p)},
                                  "topology": None}))
    for d in delay_levels_s:
        steps = round(d / dt)
        if steps > 0:
            out.append(Condition("delay", float(d), f"delay={d:g}s",
                                 {"link_faults": {"delay_steps": steps}, "topology": None}))
    p_rec = min(1.0, dt / MEAN_OUTAGE_S)
    for a in availability:
        if not 0 < a <= 1:
            raise ValueError(f"availability: each level must be in (0, 1], got {a!r}")
        if a < 1:
            out.append(Condition("switching", float(a), f"markov up={a:g}",
                                 {"link_faults": None,
                                  "topology": {"p_fail": p_rec * (1 - a) / a,
                                               "p_recover": p_rec}}))
    if schedule and config.n_vehicles >= 2:
        out.append(Condition("switching", math.nan, "schedule",
                             {"link_faults": None,
                              "topology": {"schedule": switching_schedule(config)}}))
        out.append(Condition("switching", math.nan, "isolation",
                             {"link_faults": None,
                              "topology": {"schedule": isolation_schedule(config)}}))
    return out


@dataclass(frozen=True)
class RobustnessUnit:
    """One unit of work of the sweep (a Ray task under ``--ray``): the episodes of one
    condition of one base scenario for one policy, or for several that fly the same
    config as the worlds of one core (:func:`~.benchmark.fly_together`)."""

    policies: tuple[Any, ...]  # benchmark.PolicySpec
    base: BenchmarkScenario
    condition: Condition
    scenario: BenchmarkScenario  # the base scenario with the condition's faults
    episodes: int
    seed: int
    batch: bool
    band: float


def fly_robustness_unit(unit: RobustnessUnit) -> list[list[dict[str, Any]] | str]:
    """Per policy of the unit: its ``robustness.csv`` rows (without the IAE ratio), or
    the reason (a string) why it cannot act in the scenario."""
    base, cond, sc = unit.base, unit.condition, unit.scenario
    limit = float(min(v.rudder_limit for v in base.config.vehicles))
    out: list[list[dict[str, Any]] | str] = []
    for spec, logs in zip(unit.policies, fly_policies(unit.policies, sc, unit.episodes,
                                                      unit.seed, unit.batch)):
        if isinstance(logs, str):
            out.append(logs)
            continue
        rows = []
        for e, log in enumerate(logs):
            row: dict[str, Any] = {
                "base_scenario": base.name, "sweep": cond.sweep, "level": cond.level,
                "condition": cond.label, "policy": spec.name, "scenario": sc.name,
                "episode": e, "seed": log.seed,
                "initial_depths_m": ";".join(f"{z:.6f}" for z in log.initial_depths),
            }
            row.update(episode_metrics(log, limit, unit.band))
            rows.append({c: row.get(c) for c in ALL_COLUMNS})
        out.append(rows)
    return out


@dataclass
class RobustnessResult:
    """``rows`` (one per policy, condition and episode), ``summary`` rows (one per
    policy, base scenario and condition), ``skipped``, ``settings``, ``files``."""

    rows: list[dict[str, Any]]
    summary: list[dict[str, Any]]
    skipped: list[tuple[str, str, str]]
    settings: dict[str, Any]
    files: list[Path] = field(default_factory=list)


def run_robustness(
    policies: str | Sequence[str] = SCRIPTED,
    scenarios: str | Sequence[str | PathLike | BenchmarkScenario] = ("paper",),
    episodes: int = 10,
    seed: int = 0,
    out: str | PathLike | None = None,
    *,
    duration: float | None = None,
    loss_levels: Sequence[float] = LOSS_LEVELS,
    delay_levels_s: Sequence[float] = DELAY_LEVELS_S,
    availability: Sequence[float] = LINK_AVAILABILITY,
    schedule: bool = True,
    initial_depth_range: tuple[float, float] | None = PAPER_DEPTH_RANGE,
    batch: bool = True,
    group: bool = True,
    band: float = SETTLE_BAND,
    progress: Callable[[str], None] | None = None,
    command: str | None = None,
    ray: str | None = None,
    workers: int = 1,
) -> RobustnessResult:
    """Fly every policy under every fault condition of every base scenario.

    Parameters are those of :func:`~.benchmark.run_benchmark` (``group``: the policies
    that fly the same config share one core per condition; ``ray``: one Ray task per
    such group and condition; the same rows either way) plus the sweep
    levels (:func:`conditions`).  Policies that cannot act in a scenario are
    skipped (listed in ``skipped`` and ``robustness.md``).
    """
    specs = [resolve_policy(p) for p in policy_names(policies)]
    if not specs:
        raise ValueError("policies: give at least one policy")
    names = [p.name for p in specs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"policies: duplicate policy name(s) {dup}")
    sc_specs = split_names(scenarios) if isinstance(scenarios, str) else list(scenarios)
    bases = [resolve_scenario(s, initial_depth_range).with_duration(duration) for s in sc_specs]
    if not bases:
        raise ValueError("scenarios: give at least one scenario")
    episodes = count_arg("episodes", episodes)
    seed = count_arg("seed", seed, low=0)

    rows: list[dict[str, Any]] = []
    skipped: list[tuple[str, str, str]] = []
    plan: dict[str, list[Condition]] = {}
    units: list[RobustnessUnit] = []
    cases: list[tuple[BenchmarkScenario, Condition, BenchmarkScenario]] = []
    for base in bases:
        conds = conditions(base.config, loss_levels=loss_levels, delay_levels_s=delay_levels_s,
                           availability=availability, schedule=schedule)
        plan[base.name] = conds
        for cond in conds:
            sc = replace(base, name=f"{base.name}|{cond.label}", seed_key=base.key,
                         config=base.config.replace(**cond.keys))
            cases.append((base, cond, sc))
            units += [RobustnessUnit(g, base, cond, sc, episodes, seed, batch, band)
                      for g in group_policies(specs, sc, group and batch)]
    outcomes: dict[tuple[str, str], list[dict[str, Any]] | str] = {}

    def collect(i: int, unit_outcomes: list[list[dict[str, Any]] | str]) -> None:
        u = units[i]
        for spec, outcome in zip(u.policies, unit_outcomes):
            outcomes[(u.scenario.name, spec.name)] = outcome
            if progress and not isinstance(outcome, str):
                ok = sum(r["success"] for r in outcome)
                progress(f"{spec.name:>12} on {u.scenario.name}: success {ok}/{episodes}")

    run_tasks(fly_robustness_unit, units, ray, workers=workers, on_result=collect)
    for base, cond, sc in cases:  # rows in (condition, policy) order, however grouped
        for spec in specs:
            outcome = outcomes[(sc.name, spec.name)]
            if isinstance(outcome, str):  # NotApplicable
                if cond.sweep == "none":  # say it once per base scenario
                    skipped.append((spec.name, base.name, outcome))
            else:
                rows.extend(outcome)
    if not rows:
        raise ValueError(f"no policy can run in these scenarios: {skipped}")
    add_iae_ratio(rows)
    settings = {
        "policies": names, "scenarios": [b.name for b in bases], "episodes": episodes,
        "seed": seed, "duration_s": {b.name: b.config.duration for b in bases},
        "batch": batch, "group": group, "band_m": band, "mean_outage_s": MEAN_OUTAGE_S,
        "conditions": {b: [c.label for c in cs] for b, cs in plan.items()},
        "schedule": {b.name: switching_schedule(b.config) for b in bases} if schedule else {},
        "isolation": {b.name: isolation_schedule(b.config) for b in bases} if schedule else {},
        "command": command,
    }
    result = RobustnessResult(rows, summarize_robustness(rows), skipped, settings)
    if out is not None:
        result.files = write_robustness(result, Path(out))
    return result


#: Metrics of the summary (columns of the rows).
SUMMARY_METRICS: tuple[str, ...] = ("depth_iae_m_s", RATIO_COLUMN, "success", "settled",
                                    "final_depth_error_m", "terminated")
#: The 0/1 metrics of the summary: rate and Wilson bounds (``_low`` / ``_high``).
_PROPORTIONS: tuple[str, ...] = tuple(m for m in SUMMARY_METRICS if m in PROPORTION_COLUMNS)
#: Columns of ``robustness_summary.csv``: ``<metric>_mean`` / ``_hw`` for every metric
#: (as before the Wilson bounds were added), then ``<metric>_low`` / ``_high`` of the 0/1
#: ones at the end, so that readers of the older columns are unaffected.
SUMMARY_COLUMNS: tuple[str, ...] = (
    "base_scenario", "sweep", "level", "condition", "policy", "n",
    *(f"{m}_{k}" for m in SUMMARY_METRICS for k in ("mean", "hw")),
    *(f"{m}_{k}" for m in _PROPORTIONS for k in ("low", "high")),
)


def add_iae_ratio(rows: Sequence[dict[str, Any]]) -> None:
    """Set :data:`RATIO_COLUMN` of every row: its depth IAE over the fault-free
    (``sweep == "none"``) row of the same base scenario, policy and episode.

    None where either is missing, the fault-free IAE is 0, or either episode terminated
    (a terminated episode's IAE covers only the part it flew: not comparable)."""
    ref = {(r["base_scenario"], r["policy"], r["episode"]): r for r in rows
           if r["sweep"] == "none"}
    for r in rows:
        b = ref.get((r["base_scenario"], r["policy"], r["episode"]))
        iae = r["depth_iae_m_s"]
        ok = (b is not None and iae is not None and b["depth_iae_m_s"]
              and not r["terminated"] and not b["terminated"])
        r[RATIO_COLUMN] = iae / b["depth_iae_m_s"] if ok and b is not None else None


def read_robustness(path: str | PathLike) -> list[dict[str, Any]]:
    """Read ``robustness.csv`` back (as :func:`~.benchmark.read_results`; ``level`` a
    float, ``nan`` for the schedule)."""
    return read_results(path, str_columns=("base_scenario", "sweep", "condition"))


def summarize_robustness(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One row per (base scenario, condition, policy): ``n`` and, for :data:`SUMMARY_METRICS`,
    ``<metric>_mean`` / ``_hw`` (95 % Student-t, :func:`~auv_coord_env.metrics.mean_ci`).

    The 0/1 metrics (``success``, ``settled``, ``terminated``) get the rate as
    ``<metric>_mean``, ``<metric>_hw`` None (the interval is not symmetric) and the 95 %
    Wilson score bounds ``<metric>_low`` / ``<metric>_high``
    (:func:`~auv_coord_env.metrics.proportion_ci`)."""
    groups: dict[tuple[str, str, str], list[Mapping[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["base_scenario"], r["condition"], r["policy"]), []).append(r)
    out = []
    for (base, cond, pol), rs in groups.items():
        s: dict[str, Any] = {"base_scenario": base, "sweep": rs[0]["sweep"],
                             "level": rs[0]["level"], "condition": cond, "policy": pol,
                             "n": len(rs)}
        for m in SUMMARY_METRICS:
            values = [r[m] for r in rs]
            empty = all(v is None for v in values)
            if m in _PROPORTIONS:
                s[f"{m}_hw"] = None
                if empty:
                    s[f"{m}_mean"] = s[f"{m}_low"] = s[f"{m}_high"] = None
                    continue
                pc = metrics.proportion_ci(values)
                s[f"{m}_mean"], s[f"{m}_low"], s[f"{m}_high"] = pc.mean, pc.low, pc.high
                continue
            if empty:
                s[f"{m}_mean"] = s[f"{m}_hw"] = None
                continue
            ci = metrics.mean_ci(values)
            s[f"{m}_mean"], s[f"{m}_hw"] = ci.mean, ci.half_width
        out.append(s)
    return out


def _write_csv(rows: Sequence[Mapping[str, Any]], columns: Sequence[str], path: Path) -> Path:
    with atomic_write(path, newline="") as fh:  # a killed run leaves no partial CSV
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(columns)
        for r in rows:
            w.writerow(["" if r.get(c) is None else (repr(r[c]) if isinstance(r[c], float)
                                                     else str(r[c])) for c in columns])
    return path


def _table(summary: Sequence[Mapping[str, Any]], base: str, sweep: str, metric: str,
           policies: Sequence[str], fmt: str) -> list[str]:
    """A markdown table: rows = levels of ``sweep`` (with the baseline), columns = policies;
    mean ± half-width, or for a 0/1 metric the rate in per cent with its Wilson bounds."""
    entries = [s for s in summary if s["base_scenario"] == base
               and (s["sweep"] == sweep or s["sweep"] == "none")]
    labels = list(dict.fromkeys(s["condition"] for s in entries))
    baseline = {"loss": "loss=0", "delay": "delay=0s", "switching": "static"}[sweep]
    lines = ["| condition | " + " | ".join(f"`{p}`" for p in policies) + " |",
             "|---|" + "---|" * len(policies)]
    for lab in labels:
        cells = []
        for p in policies:
            s = next((x for x in entries if x["condition"] == lab and x["policy"] == p), None)
            if s is None or s[f"{metric}_mean"] is None:
                cells.append("-")
                continue
            if metric in _PROPORTIONS:
                cells.append(fmt_rate(s[f"{metric}_mean"], s[f"{metric}_low"],
                                       s[f"{metric}_high"]))
                continue
            text = fmt.format(s[f"{metric}_mean"])
            hw = s[f"{metric}_hw"]
            if hw is not None and math.isfinite(hw) \
                    and hw > 0 and hw > 1e-6 * abs(s[f"{metric}_mean"]):
                text += " ± " + fmt.format(hw)
            cells.append(text)
        lines.append(f"| {baseline if lab == 'none' else lab} | " + " | ".join(cells) + " |")
    return lines


def format_robustness(result: RobustnessResult) -> str:
    """``robustness.md``: per base scenario and sweep, tables of depth IAE and success rate."""
    s = result.settings
    pols = s["policies"]
    lines = ["# Robustness to communication faults", ""]
    if s.get("command"):
        lines += ["```", s["command"], "```", ""]
    lines += [(f"Episodes per condition: {s['episodes']}, seed {s['seed']}; band {s['band_m']} "
               "m; cells: mean ± 95 % Student-t half-width over episodes (same initial depths "
               "at every level); success rate: per cent of episodes with the 95 % Wilson "
               "score interval in brackets, e.g. `100 % [72, 100]` for 10 of 10. Leader link "
               "ideal; follower links faulty."), ""]
    for base in s["scenarios"]:
        lines += [f"## {base} ({s['duration_s'][base]:g} s)", ""]
        for sweep in SWEEPS:
            for metric, title, fmt in (("depth_iae_m_s", "depth IAE [m s]", "{:.0f}"),
                                       (RATIO_COLUMN, "depth IAE / fault-free IAE (paired "
                                        "per episode)", "{:.3f}"),
                                       ("success", "success rate [%, 95 % Wilson]",
                                        "{:.2f}"),
                                       ("final_depth_error_m", "final depth error [m]",
                                        "{:.3g}")):
                lines += [f"### {sweep}: {title}", ""]
                lines += _table(result.summary, base, sweep, metric, pols, fmt)
                lines.append("")
    if result.skipped:
        lines += ["## Not applicable", ""]
        lines += [f"* `{p}` on `{sc}`: {why}" for p, sc, why in result.skipped]
        lines.append("")
    return "\n".join(lines)


def write_robustness(result: RobustnessResult, out: Path) -> list[Path]:
    """Write robustness.csv, robustness_summary.csv, robustness.md and the figures."""
    out.mkdir(parents=True, exist_ok=True)
    files = [_write_csv(result.rows, ALL_COLUMNS, out / "robustness.csv")]
    files.append(_write_csv(result.summary, SUMMARY_COLUMNS, out / "robustness_summary.csv"))
    md = out / "robustness.md"
    atomic_write_text(md, format_robustness(result))
    files.append(md)
    for base in result.settings["scenarios"]:
        for sweep in SWEEPS:
            p = plot_sweep(result, base, sweep, out)
            if p is not None:
                files.append(p)
    return files


#: Marker per policy (identical curves, e.g. ``smc`` / ``asmc``, stay visible).
_MARKERS = ("o", "s", "^", "v", "D", "P", "X", "*")


def _error(s: Mapping[str, Any], metric: str) -> tuple[float, float]:
    """(below, above) the mean of ``metric`` in summary row ``s`` (Wilson bounds of a 0/1
    metric, else ± half-width)."""
    return error_bar({"mean": s[f"{metric}_mean"], "half_width": s[f"{metric}_hw"],
                       "low": s.get(f"{metric}_low"), "high": s.get(f"{metric}_high")})


def plot_sweep(result: RobustnessResult, base: str, sweep: str, out: Path) -> Path | None:
    """``robustness_<sweep>_<base>.png``: per level, one line per policy with 95 % intervals
    as error bars: depth IAE (log scale), the paired IAE ratio to the fault-free episode
    (Student-t), and the success rate (Wilson score bounds).  Policies are offset
    slightly along x so that equal curves stay visible."""
    entries = [s for s in result.summary if s["base_scenario"] == base
               and (s["sweep"] == sweep or s["sweep"] == "none")]
    if not any(s["sweep"] == sweep for s in entries):
        return None
    labels = list(dict.fromkeys(s["condition"] for s in entries))
    if sweep == "switching":
        xs = {lab: float(k) for k, lab in enumerate(labels)}
        ticks = ["static" if lab == "none" else lab.replace("markov ", "") for lab in labels]
    else:
        xs = {s["condition"]: (100 * s["level"] if sweep == "loss" else s["level"])
              for s in entries}
        ticks = None
    span = (max(xs.values()) - min(xs.values())) or 1.0
    pols = result.settings["policies"]
    fig = new_figure(figsize=(13, 3.8))
    axes = fig.subplots(1, 3)
    panels = (("depth_iae_m_s", "depth IAE [m s] (log)"),
              (RATIO_COLUMN, "IAE / fault-free IAE (paired)"), ("success", "success rate"))
    for j, pol in enumerate(pols):
        mine = sorted((s for s in entries if s["policy"] == pol), key=lambda s: xs[s["condition"]])
        if not mine:
            continue
        off = (j - (len(pols) - 1) / 2) * 0.012 * span
        for ax, (metric, _) in zip(axes, panels):
            pts = [(xs[s["condition"]], s[f"{metric}_mean"], _error(s, metric)) for s in mine
                   if s[f"{metric}_mean"] is not None]
            if not pts:
                continue
            x, y, e = zip(*pts)
            err = [[b for b, _ in e], [a for _, a in e]]  # (below, above): Wilson is asymmetric
            ax.errorbar([xi + off for xi in x], y, yerr=err, marker=_MARKERS[j % len(_MARKERS)],
                        ms=4, lw=1, capsize=2, color=f"C{j}", label=pol,
                        ls="none" if ticks else "-", mfc="none" if j % 2 else None)
    xlabel = {"loss": "packet loss [%]", "delay": "delay [s]",
              "switching": "link availability (Markov) / schedule"}[sweep]
    for ax, (_, title) in zip(axes, panels):
        ax.set_xlabel(xlabel)
        ax.set_ylabel(title)
        ax.grid(alpha=0.3)
        if ticks:
            ax.set_xticks(range(len(ticks)))
            ax.set_xticklabels(ticks, fontsize=7)
    axes[0].set_yscale("log")
    axes[1].axhline(1.0, color="k", lw=0.6, ls=":")
    axes[2].set_ylim(-0.05, 1.05)
    axes[2].legend(fontsize=7, loc="best")  # the Wilson bars reach into the middle
    fig.suptitle(f"{base}: {sweep} ({result.settings['episodes']} episodes per point, "
                 "mean and 95 % interval; success: Wilson)", fontsize=10)
    fig.tight_layout()
    fig.set_layout_engine(None)  # else savefig lays out (draws) it again
    path = out / f"robustness_{sweep}_{slug(base)}.png"
    atomic_savefig(fig, path, dpi=90)
    return path
