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
  :data:`LINK_AVAILABILITY`, and one deterministic schedule
  (:func:`switching_schedule`: the base graph, then a chain, a star, the base
  graph without vehicle 2's link from vehicle 1 (vehicle 2 loses its only
  neighbour: it holds its last reference), and the base graph again).

The leader link (the desired depth) stays ideal (``LinkFaults.leader_faults =
False``, ``faults/network.py``): every fault hits what the vehicles tell each
other.  Lost or late packets are held (zero-order hold, ``age`` grows); a
receiver without any usable input holds its last reference depth.

Every condition of a base scenario uses the base scenario's episode seeds
(the same initial depths at every level: common random numbers, so the curves
compare levels, not draws); the fault draws of each condition come from
:func:`~.benchmark.batch_seed` of the condition's name.  Outputs in DIR:
``robustness.csv`` (one row per policy, condition and episode; the columns of
the benchmark's ``results.csv`` plus ``base_scenario``, ``sweep``, ``level``,
``condition``), ``robustness_summary.csv``, ``robustness.md`` (tables of depth
IAE and success rate), and per base scenario the figures
``robustness_loss_<s>.png``, ``robustness_delay_<s>.png`` and
``robustness_switching_<s>.png`` (depth IAE and success rate with 95 % intervals).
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
from .benchmark import (
    CSV_COLUMNS,
    SETTLE_BAND,
    BenchmarkScenario,
    NotApplicable,
    _count,
    _figure,
    _slug,
    _split,
    episode_metrics,
    resolve_policy,
    resolve_scenario,
    run_episodes,
)

__all__ = [
    "DELAY_LEVELS_S",
    "LINK_AVAILABILITY",
    "LOSS_LEVELS",
    "MEAN_OUTAGE_S",
    "ROBUSTNESS_COLUMNS",
    "SWEEPS",
    "Condition",
    "RobustnessResult",
    "conditions",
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
#: (60, 120, 180, 240 s of a 300 s episode).
SCHEDULE_FRACTIONS: tuple[float, ...] = (0.2, 0.4, 0.6, 0.8)
#: The sweeps, in plotting order.
SWEEPS: tuple[str, ...] = ("loss", "delay", "switching")

#: Extra columns of ``robustness.csv`` (before the benchmark's).
ROBUSTNESS_COLUMNS: tuple[str, ...] = ("base_scenario", "sweep", "level", "condition")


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
    """A topology schedule ``[[t, A*], ...]`` for ``config``'s graph (N >= 2).

    With ``t_k = fractions[k] * duration``: from ``t_0`` a chain, from ``t_1`` a
    star (everyone hears v0), from ``t_2`` the base graph without vehicle 2's
    link from vehicle 1 (if it has one; in the paper's graph vehicle 2 then hears
    nobody and holds its last reference), from ``t_3`` the base graph again.
    """
    n = config.n_vehicles
    times = [round(f * config.duration, 6) for f in fractions]
    base = config.comm_graph.adjacency
    cut = base.copy()
    cut[2, 1] = 0.0
    graphs = ["chain", "star", cut.tolist(), base.tolist()]
    return [[float(t), g] for t, g in zip(times, graphs)] if n >= 2 else []


def conditions(config: Any, *, loss_levels: Sequence[float] = LOSS_LEVELS,
               delay_levels_s: Sequence[float] = DELAY_LEVELS_S,
               availability: Sequence[float] = LINK_AVAILABILITY,
               schedule: bool = True) -> list[Condition]:
    """The fault conditions for a base ``config`` (its own faults are replaced).

    Level 0 of each sweep (loss 0, delay 0, availability 1) is the one
    fault-free baseline condition (``sweep = "none"``), flown once.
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
    policies: str | Sequence[str] = ("smc", "asmc", "smc-bl", "asmc-bl", "pid"),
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
    batch: bool = True,
    band: float = SETTLE_BAND,
    progress: Callable[[str], None] | None = None,
    command: str | None = None,
) -> RobustnessResult:
    """Fly every policy under every fault condition of every base scenario.

    Parameters are those of :func:`~.benchmark.run_benchmark` plus the sweep
    levels (:func:`conditions`).  Policies that cannot act in a scenario are
    skipped (listed in ``skipped`` and ``robustness.md``).
    """
    specs = [resolve_policy(p) for p in _split(policies)]
    if not specs:
        raise ValueError("policies: give at least one policy")
    names = [p.name for p in specs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"policies: duplicate policy name(s) {dup}")
    sc_specs = _split(scenarios) if isinstance(scenarios, str) else list(scenarios)
    bases = [resolve_scenario(s).with_duration(duration) for s in sc_specs]
    if not bases:
        raise ValueError("scenarios: give at least one scenario")
    episodes = _count("episodes", episodes)
    seed = _count("seed", seed, low=0)

    rows: list[dict[str, Any]] = []
    skipped: list[tuple[str, str, str]] = []
    plan: dict[str, list[Condition]] = {}
    for base in bases:
        conds = conditions(base.config, loss_levels=loss_levels, delay_levels_s=delay_levels_s,
                           availability=availability, schedule=schedule)
        plan[base.name] = conds
        limit = float(min(v.rudder_limit for v in base.config.vehicles))
        for cond in conds:
            sc = replace(base, name=f"{base.name}|{cond.label}", seed_key=base.key,
                         config=base.config.replace(**cond.keys))
            for spec in specs:
                try:
                    logs = run_episodes(spec, sc, episodes, seed, batch=batch)
                except NotApplicable as exc:
                    if cond.sweep == "none":  # say it once per base scenario
                        skipped.append((spec.name, base.name, str(exc)))
                    continue
                for e, log in enumerate(logs):
                    row: dict[str, Any] = {
                        "base_scenario": base.name, "sweep": cond.sweep, "level": cond.level,
                        "condition": cond.label, "policy": spec.name, "scenario": sc.name,
                        "episode": e, "seed": log.seed,
                        "initial_depths_m": ";".join(f"{z:.6f}" for z in log.initial_depths),
                    }
                    row.update(episode_metrics(log, limit, band))
                    rows.append({c: row.get(c) for c in (*ROBUSTNESS_COLUMNS, *CSV_COLUMNS)})
                if progress:
                    ok = sum(r["success"] for r in rows[-episodes:])
                    progress(f"{spec.name:>12} on {sc.name}: success {ok}/{episodes}")
    if not rows:
        raise ValueError(f"no policy can run in these scenarios: {skipped}")
    settings = {
        "policies": names, "scenarios": [b.name for b in bases], "episodes": episodes,
        "seed": seed, "duration_s": {b.name: b.config.duration for b in bases},
        "batch": batch, "band_m": band, "mean_outage_s": MEAN_OUTAGE_S,
        "conditions": {b: [c.label for c in cs] for b, cs in plan.items()},
        "schedule": {b.name: switching_schedule(b.config) for b in bases} if schedule else {},
        "command": command,
    }
    result = RobustnessResult(rows, summarize_robustness(rows), skipped, settings)
    if out is not None:
        result.files = write_robustness(result, Path(out))
    return result


#: Metrics of the summary (columns of the rows).
SUMMARY_METRICS: tuple[str, ...] = ("depth_iae_m_s", "success", "settled", "final_depth_error_m",
                                    "terminated")


def summarize_robustness(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One row per (base scenario, condition, policy): ``<metric>_mean`` / ``_hw`` (95 %
    Student-t, :func:`~auv_coord_env.metrics.mean_ci`) and ``n`` for :data:`SUMMARY_METRICS`."""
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
            if all(v is None for v in values):
                s[f"{m}_mean"] = s[f"{m}_hw"] = None
                continue
            ci = metrics.mean_ci(values)
            s[f"{m}_mean"], s[f"{m}_hw"] = ci.mean, ci.half_width
        out.append(s)
    return out


def _write_csv(rows: Sequence[Mapping[str, Any]], columns: Sequence[str], path: Path) -> Path:
    with path.open("w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(columns)
        for r in rows:
            w.writerow(["" if r.get(c) is None else (repr(r[c]) if isinstance(r[c], float)
                                                     else str(r[c])) for c in columns])
    return path


def _table(summary: Sequence[Mapping[str, Any]], base: str, sweep: str, metric: str,
           policies: Sequence[str], fmt: str) -> list[str]:
    """A markdown table: rows = levels of ``sweep`` (with the baseline), columns = policies."""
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
            text = fmt.format(s[f"{metric}_mean"])
            hw = s[f"{metric}_hw"]
            if hw is not None and math.isfinite(hw) \
                    and hw > 1e-12 * max(1.0, abs(s[f"{metric}_mean"])):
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
               "at every level). Leader link ideal; follower links faulty."), ""]
    for base in s["scenarios"]:
        lines += [f"## {base} ({s['duration_s'][base]:g} s)", ""]
        for sweep in SWEEPS:
            for metric, title, fmt in (("depth_iae_m_s", "depth IAE [m s]", "{:.0f}"),
                                       ("success", "success rate", "{:.2f}"),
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
    files = [_write_csv(result.rows, (*ROBUSTNESS_COLUMNS, *CSV_COLUMNS), out / "robustness.csv")]
    cols = ["base_scenario", "sweep", "level", "condition", "policy", "n"]
    cols += [f"{m}_{k}" for m in SUMMARY_METRICS for k in ("mean", "hw")]
    files.append(_write_csv(result.summary, cols, out / "robustness_summary.csv"))
    md = out / "robustness.md"
    md.write_text(format_robustness(result))
    files.append(md)
    for base in result.settings["scenarios"]:
        for sweep in SWEEPS:
            p = plot_sweep(result, base, sweep, out)
            if p is not None:
                files.append(p)
    return files


def plot_sweep(result: RobustnessResult, base: str, sweep: str, out: Path) -> Path | None:
    """``robustness_<sweep>_<base>.png``: depth IAE (left) and success rate (right) per
    level, one line per policy, 95 % intervals as error bars."""
    entries = [s for s in result.summary if s["base_scenario"] == base
               and (s["sweep"] == sweep or s["sweep"] == "none")]
    if not any(s["sweep"] == sweep for s in entries):
        return None
    labels = list(dict.fromkeys(s["condition"] for s in entries))
    if sweep == "switching":
        xs = {lab: k for k, lab in enumerate(labels)}
        ticks = ["static" if lab == "none" else lab.replace("markov ", "") for lab in labels]
    else:
        xs = {s["condition"]: (100 * s["level"] if sweep == "loss" else s["level"])
              for s in entries}
        ticks = None
    fig = _figure(figsize=(10, 3.6))
    axes = fig.subplots(1, 2)
    for j, pol in enumerate(result.settings["policies"]):
        mine = sorted((s for s in entries if s["policy"] == pol), key=lambda s: xs[s["condition"]])
        if not mine:
            continue
        for ax, metric in zip(axes, ("depth_iae_m_s", "success")):
            pts = [(xs[s["condition"]], s[f"{metric}_mean"], s[f"{metric}_hw"]) for s in mine
                   if s[f"{metric}_mean"] is not None]
            if not pts:
                continue
            x, y, e = zip(*pts)
            err = [v if v is not None and math.isfinite(v) else 0.0 for v in e]
            off = (j - (len(result.settings["policies"]) - 1) / 2) * (0.04 if ticks else 0.0)
            ax.errorbar([xi + off for xi in x], y, yerr=err, marker="o", ms=3, lw=1, capsize=2,
                        color=f"C{j}", label=pol, ls="none" if ticks else "-")
    xlabel = {"loss": "packet loss [%]", "delay": "delay [s]",
              "switching": "link availability (Markov) / schedule"}[sweep]
    for ax, title in zip(axes, ("depth IAE [m s]", "success rate")):
        ax.set_xlabel(xlabel)
        ax.set_ylabel(title)
        ax.grid(alpha=0.3)
        if ticks:
            ax.set_xticks(range(len(ticks)))
            ax.set_xticklabels(ticks, fontsize=8)
    axes[1].set_ylim(-0.05, 1.05)
    axes[0].legend(fontsize=7, loc="best")
    fig.suptitle(f"{base}: {sweep} ({result.settings['episodes']} episodes per point, "
                 "mean and 95 % interval)", fontsize=10)
    fig.tight_layout()
    path = out / f"robustness_{sweep}_{_slug(base)}.png"
    fig.savefig(path, dpi=100)
    return path
