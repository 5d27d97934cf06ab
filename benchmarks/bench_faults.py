"""Fault-path step time: ``FleetCore.step`` on scenarios with faults, and its plant part.

A config with any fault (link faults, disturbances, model mismatch) takes the numpy
path of :class:`~auv_coord_env.envs.core.FleetCore`; its plant step
(``FleetCore._disturbed_plant_step``: actuator delay, external force, water current,
``substeps`` x RK4) runs either through the numpy reference
(:func:`auv_coord_env.dynamics.integrate.step`) or the compiled kernel
(:func:`auv_coord_env.dynamics.kernel.fast_step`).  This script times, per scenario
and batch size B, the whole step and the plant step alone, in microseconds per
control step (median of ``--repeats`` repeats of ``--steps`` steps), for the cores
built with ``backend="numpy"`` and ``backend="auto"`` (which differ only in the plant
step on a faulty config; before the kernel took the current both ran numpy).
Times are CPU seconds of this process (``time.process_time``: on a shared box less
disturbed by other jobs than wall time).  Actions are seeded uniform draws in
[-0.3, 0.3]; writes no files.

    .venv/bin/python benchmarks/bench_faults.py
    .venv/bin/python benchmarks/bench_faults.py --scenarios chain5_faults --batch 1 16
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from auv_coord_env.envs.config import EnvConfig
from auv_coord_env.envs.core import FleetCore


def _median_us(fn, steps: int, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.process_time()
        fn(steps)
        times.append((time.process_time() - start) / steps)
    return 1e6 * statistics.median(times)


def bench(scenario: str, batch: int, backend: str, steps: int, repeats: int
          ) -> tuple[float, float]:
    """(us per FleetCore.step, us per plant step) for one scenario, B and backend."""
    cfg = EnvConfig.from_kwargs(scenario=scenario)
    core = FleetCore(cfg, n_worlds=batch, backend=backend)
    rng = np.random.default_rng(0)
    core.reset(rng)
    act_rng = np.random.default_rng(1)
    shape = (batch, core.n_vehicles, core.action_dim)
    actions = act_rng.uniform(-0.3, 0.3, (64,) + shape)

    def run(n):
        for k in range(n):
            core.step(actions[k % 64])

    run(5)  # first-call costs (the kernel's compile or cache load)
    total = _median_us(run, steps, repeats)
    command = actions[0][..., 0] * core.rudder_limit

    def plant(n):
        for _ in range(n):
            core._disturbed_plant_step(command)

    return total, _median_us(plant, steps, repeats)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenarios", nargs="+",
                        default=["chain5_faults", "random_tree10_faults"])
    parser.add_argument("--batch", type=int, nargs="+", default=[1, 16])
    parser.add_argument("--backends", nargs="+", default=["numpy", "auto"])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    print(f"median of {args.repeats} x {args.steps} steps; us per control step")
    print("| scenario | B | backend | step (us) | plant step (us) | plant share |")
    print("|---|---|---|---|---|---|")
    for name in args.scenarios:
        for b in args.batch:
            for backend in args.backends:
                total, plant = bench(name, b, backend, args.steps, args.repeats)
                print(f"| {name} | {b} | {backend} | {total:,.0f} | {plant:,.0f} | "
                      f"{plant / total:.0%} |", flush=True)


if __name__ == "__main__":
    main()
