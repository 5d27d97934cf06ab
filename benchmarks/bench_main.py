"""The main job's two parts, old path beside new, in one process (issue 15).

* Reproduction: the paper's five controller runs one at a time on the numpy reference
  plant (the earlier ``sim.closed_loop`` path) against ``run_paper`` (the scripted
  policies through the env, all runs the worlds of one batched FleetCore on the compiled
  plant), each world's policy its own controller (``grouped=False``, ``PerWorld``) and
  all five as one batched controller with per-world gains (``GroupedSMCPolicy``;
  tests/test_reproduce.py checks the two to 1e-12), its step in numpy or compiled (the
  default, ``control/compiled.py``; tests/test_control.py checks the two).
* Figures: ``plot_figures`` (figures 4-9 of the reproduction, 6 PNGs) of one set of
  ``run_paper`` runs, every sample drawn (``decimate=False``) against min-max decimated
  to the pixel columns (the default).
* Benchmark: one policy's K seeded episodes of a fault scenario one world at a time
  (``batch=False``) against one batch of K worlds (the default), which fly the same
  episodes (tests/test_benchmark.py checks every metric to 1e-9); and every scripted
  policy's K episodes, one core per policy against all of them as the worlds of one
  core (``fly_together``, the benchmark's default; the same episodes, also checked).

CPU time of this process (``time.process_time``) and wall time, interleaved repeats;
the machine is shared, so compare the ratios.  Usage::

    python benchmarks/bench_main.py [--duration 60] [--episodes 10] [--repeats 3]
                                    [--only reproduction|figures]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np


def _timed(fn):
    w, c = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - w, time.process_time() - c


def reproduction_old(setup) -> None:
    from auv_coord_env.dynamics.plant import coefficients
    from auv_coord_env.sim.closed_loop import simulate
    from auv_coord_env.sim.schedule import DepthSchedule

    plant = coefficients(setup.plant)
    sched = DepthSchedule.constant(setup.desired_depth)
    for ctrl in setup.controllers().values():
        simulate(ctrl, setup.graph, plant, setup.initial_state(), sched, dt=setup.dt,
                 substeps=setup.substeps, n_steps=setup.n_steps)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0, help="episode length [s]")
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--scenario", default="paper_faults")
    ap.add_argument("--policy", default="asmc-bl")
    ap.add_argument("--only", choices=("all", "reproduction", "figures", "group"),
                    default="all",
                    help="'reproduction': the reproduction and figure cases only; "
                         "'figures': the two figure cases only; 'group': the two "
                         "policies-together cases only")
    args = ap.parse_args(argv)

    from auv_coord_env.dynamics import kernel
    from auv_coord_env.experiments import benchmark as bm
    from auv_coord_env.experiments.reproduce import PaperSetup, plot_figures, run_paper

    kernel.warmup()
    setup = dataclasses.replace(PaperSetup(), duration=args.duration)
    sc = bm.resolve_scenario(args.scenario).with_duration(args.duration)
    scripted = list(bm.scripted_policies())
    runs = run_paper(setup)  # the figures' input
    figdir = Path(tempfile.mkdtemp(prefix="bench_main_figures_"))
    cases = {
        "reproduction, 5 runs one at a time (numpy plant, closed loop)":
            lambda: reproduction_old(setup),
        "reproduction, run_paper per-world controllers (PerWorld, 5 worlds)":
            lambda: run_paper(setup, grouped=False),
        "reproduction, run_paper grouped controllers (one batched controller, 5 worlds)":
            lambda: run_paper(setup, backend="numpy"),
        "reproduction, run_paper grouped controllers, compiled step (control/compiled.py)":
            lambda: run_paper(setup),
        "figures, plot_figures every sample (decimate=False, 6 PNGs)":
            lambda: plot_figures(runs, figdir, decimate=False),
        "figures, plot_figures min-max decimated to pixel columns (6 PNGs)":
            lambda: plot_figures(runs, figdir),
        f"benchmark {args.policy} x {args.scenario}, {args.episodes} episodes one at a time":
            lambda: bm.run_episodes(args.policy, sc, args.episodes, 0, batch=False),
        f"benchmark {args.policy} x {args.scenario}, {args.episodes} episodes as one batch":
            lambda: bm.run_episodes(args.policy, sc, args.episodes, 0, batch=True),
        f"group: every scripted policy x {args.scenario}, one core per policy":
            lambda: [bm.run_episodes(p, sc, args.episodes, 0) for p in scripted],
        f"group: every scripted policy x {args.scenario}, one core for all (fly_together)":
            lambda: bm.fly_together(scripted, sc, args.episodes, 0),
    }
    if args.only != "all":
        prefixes = {"figures": ("figures",), "group": ("group",)}.get(
            args.only, ("reproduction", "figures"))
        cases = {k: v for k, v in cases.items() if k.startswith(prefixes)}
    for fn in cases.values():  # warm every path once (numba, imports)
        fn()
    times: dict[str, list[tuple[float, float]]] = {k: [] for k in cases}
    for r in range(args.repeats):
        order = list(cases) if r % 2 == 0 else list(reversed(cases))
        for k in order:
            times[k].append(_timed(cases[k]))
    print(f"# bench_main: {platform.processor() or platform.machine()}, nproc "
          f"{os.cpu_count()}, load {os.getloadavg()}, duration {args.duration} s, "
          f"{args.repeats} repeats")
    print("| case | wall [s] (median) | CPU [s] (median) |")
    print("|---|---|---|")
    med = {}
    for k, v in times.items():
        med[k] = (statistics.median(w for w, _ in v), statistics.median(c for _, c in v))
        print(f"| {k} | {med[k][0]:.2f} | {med[k][1]:.2f} |")
    pairs = [("reproduction, 5 runs", "reproduction, run_paper per", "reproduction, PerWorld"),
             ("reproduction, run_paper per", "reproduction, run_paper grouped controllers (",
              "reproduction, grouped"),
             ("reproduction, run_paper grouped controllers (",
              "reproduction, run_paper grouped controllers, compiled", "reproduction, compiled"),
             ("figures, plot_figures every", "figures, plot_figures min-max",
              "figures, decimated"),
             ("benchmark", "benchmark", "benchmark"),
             ("group: every scripted policy", "group: every scripted policy",
              "policies together")]
    for old, new, what in pairs:
        ka = next((k for k in cases if k.startswith(old)), None)
        kb = next((k for k in reversed(cases) if k.startswith(new)), None)
        if ka is None or kb is None or ka == kb:
            continue
        ratio = np.array(med[ka]) / np.array(med[kb])
        print(f"{what}: {ratio[0]:.1f}x faster than the case above it (wall), "
              f"{ratio[1]:.1f}x (CPU)")
    shutil.rmtree(figdir, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
