"""Evaluate policies on the issue-11 goal scenarios; print and save a compact table.

``python benchmarks/fleet_eval.py --policies pid,asmc-bl,ppo:baselines/models/ppo_fleet
--seed 0 --episodes 10 --out table.json``: the numbers of ``docs/training.md`` (seed 0 is
the benchmark's; the shipped seed was chosen with ``--seed 1000``, validation episodes
that share no seed with the benchmark's).  The same as ``auv-coord benchmark
--episodes 10 --seed 0 --scenarios ...`` (it calls :func:`run_benchmark`), reduced to
the goal columns: mean IAE, success, termination, rudder TV.
:func:`means_on_benchmark_episodes` flies scripted policies built by the caller on the
same episodes (``pid_tv_pareto.py --goal``, ``smooth_teacher.py``).
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from auv_coord_env.envs.config import EnvConfig
from auv_coord_env.envs.core import FleetCore
from auv_coord_env.experiments.benchmark import (
    episode_metrics,
    episode_seed,
    resolve_scenario,
    run_benchmark,
)
from auv_coord_env.experiments.rollout import PerWorld, rollout
from auv_coord_env.streams import WorldStreams

GOAL_SCENARIOS = ("paper", "paper_uncertain", "paper_faults", "chain5_faults",
                  "random_tree10_faults", "cycles20_faults")


def evaluate(policies: str, scenarios: str, episodes: int, seed: int) -> dict:
    t0 = time.perf_counter()
    res = run_benchmark(policies, scenarios, episodes=episodes, seed=seed)
    table: dict = {}
    for r in res.rows:
        d = table.setdefault(r["scenario"], {}).setdefault(r["policy"], {
            "iae": [], "success": [], "terminated": [], "tv_deg": []})
        d["iae"].append(r["depth_iae_m_s"])
        d["success"].append(r["success"])
        d["terminated"].append(r["terminated"])
        d["tv_deg"].append(r["rudder_total_variation_deg"])
    out = {sc: {p: {k: float(np.mean(v)) for k, v in d.items()} for p, d in pols.items()}
           for sc, pols in table.items()}
    return {"seed": seed, "episodes": episodes, "wall_s": round(time.perf_counter() - t0, 1),
            "skipped": [list(s) for s in res.skipped] if hasattr(res, "skipped") else [],
            "table": out}


def means_on_benchmark_episodes(scenario: str, policies: Callable[[FleetCore, Any], list],
                                *, config: EnvConfig | None = None, episodes: int = 10,
                                seed: int = 0) -> list[dict[str, float]]:
    """Scripted policies built here (``policies(core, model)``: one per block of
    ``episodes`` worlds, ``model`` the scenario's nominal model or None) on the episodes
    that ``auv-coord benchmark --episodes EPISODES --seed SEED`` flies in ``scenario``
    (each world with its episode's generator, the benchmark's initial depths), on
    ``config`` (default the scenario's own; give one that changes only what the agents
    observe).  Per policy the means of IAE, TV, success and termination."""
    sc = resolve_scenario(scenario)
    cfg = sc.config if config is None else config
    seeds = [episode_seed(seed, sc.key, e) for e in range(episodes)]
    probe = policies(FleetCore(cfg, n_worlds=1), sc.model)
    core = FleetCore(cfg, n_worlds=episodes * len(probe))
    blocks = policies(core, sc.model)
    eps = rollout(core, PerWorld(blocks, episodes),
                  WorldStreams([np.random.default_rng(s) for s in seeds * len(blocks)]),
                  seeds=seeds * len(blocks)).episodes()
    limit = cfg.vehicles[0].rudder_limit
    rows = []
    for k in range(len(blocks)):
        ms = [episode_metrics(ep, limit) for ep in eps[k * episodes:(k + 1) * episodes]]
        rows.append({key: float(np.mean([m[col] for m in ms])) for key, col in (
            ("iae", "depth_iae_m_s"), ("tv", "rudder_total_variation_deg"),
            ("success", "success"), ("terminated", "terminated"))})
    return rows


def main() -> None:
    import torch

    # one thread: on a small shared machine torch's thread pool spins (measured: a
    # forward pass of the fleet policy 46 ms wall with 2 threads under load)
    torch.set_num_threads(1)
    ap = argparse.ArgumentParser()
    ap.add_argument("--policies", required=True)
    ap.add_argument("--scenarios", default=",".join(GOAL_SCENARIOS))
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    r = evaluate(a.policies, a.scenarios, a.episodes, a.seed)
    for sc, pols in r["table"].items():
        for p, m in pols.items():
            print(f"{sc:22s} {p:40s} IAE {m['iae']:9.1f}  success {m['success']:.2f}  "
                  f"term {m['terminated']:.2f}  TV {m['tv_deg']:8.1f}")
    if a.out:
        with open(a.out, "w") as fh:
            json.dump(r, fh, indent=1)


if __name__ == "__main__":
    main()
