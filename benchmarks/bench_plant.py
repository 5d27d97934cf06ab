"""Plant throughput: numpy ``integrate.step`` vs the numba kernel, side by side.

Measures agent-steps/s (vehicle control steps per second, M = B * N vehicles per
call) for the numpy reference, the serial numba kernel and the parallel (``prange``)
numba kernel, all through the public fronts (``step`` / ``fast_step(..., packed=...)``),
float64, paper vehicle, the state fed back each step.  Prints a markdown table of
medians over ``--repeats`` and the numba warm-up (compile or cache-load) time; writes
no files (numba's own on-disk cache aside).

    .venv/bin/python benchmarks/bench_plant.py              # default sizes, < 1 min
    .venv/bin/python benchmarks/bench_plant.py --batch 1 1024 --vehicles 3 --steps 50

``NUMBA_NUM_THREADS`` sets the parallel kernel's thread count.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from auv_coord_env.dynamics import PAPER_AUV, coefficients, level_flight_state, step
from auv_coord_env.dynamics import kernel as K


def _auto_steps(m: int) -> int:
    """Control steps per repeat: ~50k vehicle-steps, at least 5, at most 500."""
    return max(5, min(500, 50_000 // m))


def _time(fn, steps: int, repeats: int) -> float:
    """Median seconds per control step of ``fn`` (which runs ``steps`` steps)."""
    fn(1)  # warm caches / first-call costs
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn(steps)
        times.append((time.perf_counter() - start) / steps)
    return statistics.median(times)


def bench(batch: int, vehicles: int, steps: int, repeats: int, dt: float, substeps: int):
    """Seconds per control step for (numpy, numba serial, numba parallel)."""
    shape = (batch, vehicles)
    params = coefficients(PAPER_AUV)
    x0 = level_flight_state(shape, PAPER_AUV.cruise_speed, 10.0)
    rng = np.random.default_rng(0)
    x0[..., 5] = rng.uniform(-0.05, 0.05, shape)
    command = rng.uniform(-0.2, 0.2, shape)
    rudder0 = np.zeros(shape)

    def numpy_run(n):
        x, r = x0, rudder0
        for _ in range(n):
            x, r = step(x, r, command, params, dt, substeps)

    results = [_time(numpy_run, steps, repeats)]
    if K.NUMBA_AVAILABLE:
        packed = K.pack(params, shape)
        for parallel in (False, True):
            def numba_run(n, parallel=parallel):
                x, r = x0, rudder0
                for _ in range(n):
                    x, r = K.fast_step(x, r, command, params, dt, substeps, packed=packed,
                                       backend="numba", parallel=parallel)

            results.append(_time(numba_run, steps, repeats))
    return results


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--batch", type=int, nargs="+", default=[1, 10, 100, 1024, 10240],
                        help="worlds B (one row each); default gives M = 3 ... 30720")
    parser.add_argument("--vehicles", type=int, default=3, help="vehicles per world N")
    parser.add_argument("--steps", type=int, default=0,
                        help="control steps per repeat (0: ~50k vehicle-steps, 5..500)")
    parser.add_argument("--repeats", type=int, default=5, help="repeats; the median is shown")
    parser.add_argument("--dt", type=float, default=0.1, help="control step [s]")
    parser.add_argument("--substeps", type=int, default=2, help="RK4 sub-steps per step")
    args = parser.parse_args(argv)

    if K.NUMBA_AVAILABLE:
        import numba

        warm = K.warmup()
        print(f"numba {numba.__version__}, numpy {np.__version__}; "
              f"threads {numba.get_num_threads()}, layer {numba.threading_layer()}; "
              f"warmup (compile, or load from cache) {warm:.2f} s; "
              f"parallel threshold in fast_step: M >= {K.PARALLEL_THRESHOLD}")
    else:
        print(f"numba not installed (numpy {np.__version__}): numpy column only")
    print(f"float64, dt = {args.dt} s, substeps = {args.substeps}, "
          f"median of {args.repeats} repeats; rates in agent-steps/s\n")
    print("| M (B x N) | steps | numpy | numba serial | numba parallel "
          "| serial/numpy | parallel/numpy | parallel/serial |")
    print("|---|---|---|---|---|---|---|---|")
    for b in args.batch:
        m = b * args.vehicles
        steps = args.steps or _auto_steps(m)
        secs = bench(b, args.vehicles, steps, args.repeats, args.dt, args.substeps)
        rates = [m / s for s in secs]
        if len(rates) == 3:
            cells = [f"{r:,.0f}" for r in rates] + [
                f"{rates[1] / rates[0]:.1f}x", f"{rates[2] / rates[0]:.1f}x",
                f"{rates[2] / rates[1]:.2f}x",
            ]
        else:
            cells = [f"{rates[0]:,.0f}"] + ["-"] * 5
        print(f"| {m} ({b} x {args.vehicles}) | {steps} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
