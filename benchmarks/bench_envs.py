"""Environment throughput, side by side with the peers, and the RESULTS.md report.

One run measures, in this process and interleaved (peer, ours, peer, ours, ...;
the order alternates per repeat; medians over the repeats; each ratio is the
median of the per-repeat ratios, so a load change hits both sides of a pair):

* ``single``  PettingZoo MPE ``simple_spread_v3`` (parallel, continuous actions,
  3 agents) vs our ``parallel_env`` (paper preset, 3 vehicles): env-steps/s.
* ``large``   MPE with 30 agents vs our ``parallel_env`` with 100 vehicles on a
  random spanning tree: agent-steps/s.
* ``vector``  VMAS ``transport`` (3 agents, CPU, 1,024 and 4,096 worlds) vs our
  ``FleetVectorEnv`` (1,024 and 4,096 worlds of 3, float64): agent-steps/s.
* ``scaling`` our ``parallel_env`` at N = 10 ... 1,000 vehicles on a random tree
  and a chain: seconds per step vs N + edges, a linear fit, ``scaling.png``.
* ``memory``  bytes per vehicle-world (tracemalloc, two sizes, the difference) and
  RSS over a 1,000,000-step run of ``parallel_env`` (paper preset).
* ``ppo``     SB3 PPO (CPU, ``torch.set_num_threads(1)``) on the multi-agent fleet
  env with the repo's ``configs/ppo.yaml`` settings: the share of wall time spent
  inside the env (a timing VecEnv wrapper directly around the env).
* ``compile`` the fused kernel's compile time (fresh numba cache dir) and cache-load
  time, each in a fresh process, and the first env step there.
* ``profile`` where one step spends its time: the numpy path (the reference) and
  the fused path, by phase.

Actions are random, drawn once before timing from ``numpy.random.default_rng(seed)``
(a pool cycled through), uniform over each action space.  MPE runs with
``max_cycles`` = 10^9 and VMAS without resets (pure stepping); our envs reset when
an episode ends (the reset is part of the time).

    make bench                                   # installs the bench extra, then runs all
    .venv/bin/python benchmarks/bench_envs.py    # all sections -> benchmarks/RESULTS.md
    .venv/bin/python benchmarks/bench_envs.py --quick --sections single vector

MPE (the ``mpe2`` package) and VMAS (``vmas``, needs torch) are optional: a
section whose peer is missing reports ours alone and says so.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
POOL = 64  # pre-generated random actions, cycled through

SECTIONS = ("compile", "single", "large", "vector", "scaling", "memory", "ppo", "profile")


# ------------------------------------------------------------------ machinery
@dataclass
class Contender:
    """Something that steps: ``run(n)`` does n env steps of ``agents`` agents x ``worlds``."""

    name: str
    agents: int
    worlds: int
    run: Callable[[int], None]
    steps: int = 0  # env steps per timed chunk (calibrated)
    rates: list[float] = field(default_factory=list)  # env-steps/s per repeat (wall clock)
    # env-steps per CPU-second of this process (all its threads), per repeat: robust to
    # the time slices the other jobs take, not to their effect on caches
    cpu_rates: list[float] = field(default_factory=list)

    @property
    def agent_steps(self) -> float:
        return self.agents * self.worlds

    def median(self) -> float:
        return statistics.median(self.rates)

    def cpu_median(self) -> float:
        return statistics.median(self.cpu_rates)


def _calibrate(c: Contender, seconds: float) -> None:
    c.run(3)  # first-call costs out of the way
    n = 4
    while True:
        t0 = time.perf_counter()
        c.run(n)
        dt = time.perf_counter() - t0
        if dt > 0.1 or n > 10**7:
            break
        n *= 4
    c.steps = max(3, int(n * seconds / dt))


def interleave(contenders: list[Contender], repeats: int, seconds: float) -> None:
    """Time each contender ``repeats`` times, alternating the order each repeat."""
    for c in contenders:
        _calibrate(c, seconds)
    for r in range(repeats):
        order = contenders if r % 2 == 0 else contenders[::-1]
        for c in order:
            gc.collect()
            c0 = time.process_time()
            t0 = time.perf_counter()
            c.run(c.steps)
            c.rates.append(c.steps / (time.perf_counter() - t0))
            c.cpu_rates.append(c.steps / max(time.process_time() - c0, 1e-9))


def paired_ratio(ours: Contender, peer: Contender, per_agent: bool, cpu: bool = False
                 ) -> float:
    """Median over repeats of ours / peer (agent-steps/s if ``per_agent``, else env-steps/s;
    per CPU-second if ``cpu``)."""
    ko = ours.agent_steps if per_agent else 1.0
    kp = peer.agent_steps if per_agent else 1.0
    a, b = (ours.cpu_rates, peer.cpu_rates) if cpu else (ours.rates, peer.rates)
    return statistics.median(o * ko / (p * kp) for o, p in zip(a, b))


def load() -> str:
    return " ".join(Path("/proc/loadavg").read_text().split()[:3])


def rss_mb() -> float:
    """Resident set size of this process [MiB] (Linux /proc)."""
    pages = int(Path("/proc/self/statm").read_text().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


# ---------------------------------------------------------------- contenders
def mpe_module():
    """(module, name) of MPE's simple_spread: v3 (mpe2 < 1.2, the issue's peer), else v4."""
    try:
        from mpe2 import simple_spread_v3 as mod

        return mod, "simple_spread_v3"
    except ImportError:
        pass
    try:
        from mpe2 import simple_spread_v4 as mod

        return mod, "simple_spread_v4"
    except ImportError:
        return None, None


def mpe_contender(n_agents: int, seed: int) -> Contender | None:
    mod, name = mpe_module()
    if mod is None:
        return None
    env = mod.parallel_env(N=n_agents, continuous_actions=True, max_cycles=10**9)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    pool = [{a: rng.uniform(0.0, 1.0, env.action_space(a).shape).astype(np.float32)
             for a in env.possible_agents} for _ in range(POOL)]

    def run(n: int) -> None:
        for k in range(n):
            env.step(pool[k % POOL])
            if not env.agents:
                env.reset()

    return Contender(f"MPE {name}, {n_agents} agents", n_agents, 1, run)


def ours_parallel(seed: int, label: str, **config: Any) -> Contender:
    from auv_coord_env.envs.pettingzoo_env import parallel_env

    env = parallel_env(**config)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    shape = env.action_space(env.possible_agents[0]).shape
    pool = [{a: rng.uniform(-1.0, 1.0, shape) for a in env.possible_agents}
            for _ in range(POOL)]

    def run(n: int) -> None:
        for k in range(n):
            env.step(pool[k % POOL])
            if not env.agents:
                env.reset()

    c = Contender(label, env.core.n_vehicles, 1, run)
    c.env = env  # type: ignore[attr-defined]
    return c


def vmas_contender(n_worlds: int, seed: int, threads: int | None) -> Contender | None:
    try:
        import torch
        import vmas
    except ImportError:
        return None
    env = vmas.make_env("transport", num_envs=n_worlds, device="cpu", continuous_actions=True,
                        n_agents=3, seed=seed)
    env.reset()
    g = torch.Generator().manual_seed(seed)
    pool = [[torch.rand((n_worlds, 2), generator=g) * 2.0 - 1.0 for _ in env.agents]
            for _ in range(16)]
    default = torch.get_num_threads()

    def run(n: int) -> None:
        if threads is not None:
            torch.set_num_threads(threads)
        try:
            for k in range(n):
                env.step(pool[k % 16])
        finally:
            torch.set_num_threads(default)

    t = default if threads is None else threads
    return Contender(f"VMAS transport, {n_worlds} worlds x 3 (torch threads {t})", 3,
                     n_worlds, run)


def ours_vector(n_worlds: int, seed: int, parallel: bool | None, label: str) -> Contender:
    from auv_coord_env.envs.vector_env import FleetVectorEnv

    env = FleetVectorEnv(num_envs=n_worlds)
    if parallel is not None and env.core.fused is not None:
        env.core.fused.parallel = parallel
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    pool = rng.uniform(-1.0, 1.0, (16, n_worlds, env.core.n_vehicles))

    def run(n: int) -> None:
        for k in range(n):
            env.step(pool[k % 16])

    c = Contender(label, env.core.n_vehicles, n_worlds, run)
    c.env = env  # type: ignore[attr-defined]
    return c


# ------------------------------------------------------------------ sections
def section_compare(args, pairs: list[tuple[str, Contender, Contender | None]],
                    per_agent: bool) -> list[dict]:
    rows = []
    for label, ours, peer in pairs:
        contenders = [c for c in (peer, ours) if c is not None]
        interleave(contenders, args.repeats, args.seconds)
        row = {"label": label, "ours": ours.name, "ours_env_steps": ours.median(),
               "ours_agent_steps": ours.median() * ours.agent_steps,
               "ours_cpu_env_steps": ours.cpu_median(), "load": load(),
               "ours_rates": ours.rates}
        if peer is not None:
            row.update(peer=peer.name, peer_env_steps=peer.median(),
                       peer_agent_steps=peer.median() * peer.agent_steps,
                       peer_cpu_env_steps=peer.cpu_median(), peer_rates=peer.rates,
                       ratio=paired_ratio(ours, peer, per_agent),
                       cpu_ratio=paired_ratio(ours, peer, per_agent, cpu=True),
                       per_agent=per_agent)
        rows.append(row)
        print(json.dumps(row), flush=True)
    return rows


def section_single(args) -> list[dict]:
    ours = ours_parallel(args.seed, "ours parallel_env, paper preset (3 vehicles)",
                         preset="paper")
    return section_compare(args, [("single", ours, mpe_contender(3, args.seed))], False)


def section_large(args) -> list[dict]:
    ours = ours_parallel(args.seed, "ours parallel_env, 100 vehicles, random tree",
                         preset="chain5", n_vehicles=100, graph="random_tree", graph_seed=0)
    return section_compare(args, [("large", ours, mpe_contender(30, args.seed))], True)


def section_vector(args) -> list[dict]:
    rows = []
    for b in (1024, 4096):
        peers = [vmas_contender(b, args.seed, None)]
        if peers[0] is not None:
            peers.append(vmas_contender(b, args.seed, 1))
        serial = ours_vector(b, args.seed, False, f"ours FleetVectorEnv, {b} worlds x 3, "
                             "numba serial")
        par = ours_vector(b, args.seed, True, f"ours FleetVectorEnv, {b} worlds x 3, "
                          "numba parallel (prange over worlds)")
        contenders = [c for c in (*peers, serial, par) if c is not None]
        interleave(contenders, args.repeats, args.seconds)
        for ours in (serial, par):
            for peer in peers:
                row = {"label": f"vector{b}", "ours": ours.name,
                       "ours_agent_steps": ours.median() * ours.agent_steps,
                       "ours_cpu_agent_steps": ours.cpu_median() * ours.agent_steps,
                       "load": load()}
                if peer is not None:
                    row.update(peer=peer.name, peer_agent_steps=peer.median() * peer.agent_steps,
                               peer_cpu_agent_steps=peer.cpu_median() * peer.agent_steps,
                               ratio=paired_ratio(ours, peer, True),
                               cpu_ratio=paired_ratio(ours, peer, True, cpu=True),
                               per_agent=True)
                rows.append(row)
                print(json.dumps(row), flush=True)
        del serial, par, peers
        gc.collect()
    return rows


def section_scaling(args) -> dict:
    sizes = [10, 30, 100, 300, 1000] if not args.quick else [10, 100, 300]
    points = []
    for graph in ("random_tree", "chain", "random_tree+N/2"):
        for n in sizes:
            kw: dict[str, Any] = {"preset": "chain5", "n_vehicles": n, "graph": graph}
            if graph == "random_tree":
                kw["graph_seed"] = 0
            elif graph == "random_tree+N/2":  # a tree plus N/2 random extra edges
                kw["graph"] = {"preset": "random_tree", "seed": 0, "extra_edges": n // 2}
            t0 = time.perf_counter()
            c = ours_parallel(args.seed, f"{graph} N={n}", **kw)
            build = time.perf_counter() - t0
            interleave([c], args.repeats, args.seconds / 2)
            # the simulation alone (FleetCore.step: the compiled step, no per-agent dicts)
            core = c.env.core  # type: ignore[attr-defined]
            core.reset(np.random.default_rng(args.seed))
            acts = np.random.default_rng(args.seed).uniform(
                -0.2, 0.2, (1, n, core.action_dim))

            def core_step(core=core, acts=acts) -> None:
                res = core.step(acts)
                if res.terminated[0] or res.truncated[0]:
                    core.reset(np.random.default_rng(args.seed))

            core_cpu = _time_calls(core_step, args.seconds / 2)
            edges = int(c.env.core.graph.edges.src.size)  # type: ignore[attr-defined]
            p = {"graph": graph, "n": n, "edges": edges, "sec_per_step": 1.0 / c.median(),
                 "cpu_sec_per_step": 1.0 / c.cpu_median(),
                 "core_sec_per_step": core_cpu,
                 "slots": int(c.env.layout.n_slots),  # type: ignore[attr-defined]
                 "agent_steps": c.median() * n, "build_s": build,
                 "obs_dim": c.env.layout.obs_dim}  # type: ignore[attr-defined]
            points.append(p)
            print(json.dumps(p), flush=True)
    x = np.array([p["n"] + p["edges"] for p in points], dtype=float)
    fits = {}
    for key in ("cpu_sec_per_step", "sec_per_step", "core_sec_per_step"):
        y = np.array([p[key] for p in points])
        slope, intercept = np.polyfit(x, y, 1)
        pred = slope * x + intercept
        r2 = 1.0 - float(np.sum((y - pred) ** 2) / np.sum((y - y.mean()) ** 2))
        # a power law t ~ (N+E)^k over the larger sizes: k ~ 1 means linear
        big = x >= 100
        k = (float(np.polyfit(np.log(x[big]), np.log(y[big]), 1)[0]) if big.sum() >= 2
             else float("nan"))
        fits[key] = {"slope_s_per_unit": float(slope), "intercept_s": float(intercept),
                     "r2": r2, "loglog_exponent_ge100": k}
    # the headline fit: CPU time per step (the cost; wall time adds the other jobs' slices)
    fit = {**fits["cpu_sec_per_step"], "measure": "CPU time per step",
           "wall": fits["sec_per_step"], "core": fits["core_sec_per_step"]}
    _plot_scaling(points, fit, Path(args.out) / "scaling.png")
    return {"points": points, "fit": fit}


def _plot_scaling(points: list[dict], fit: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    for graph, marker in (("random_tree", "o"), ("chain", "s"), ("random_tree+N/2", "^")):
        ps = [p for p in points if p["graph"] == graph]
        x = [p["n"] + p["edges"] for p in ps]
        line, = ax.plot(x, [1e6 * p["cpu_sec_per_step"] for p in ps], marker, label=graph)
        ax.plot(x, [1e6 * p["core_sec_per_step"] for p in ps], marker, mfc="none",
                color=line.get_color(), label=f"{graph}: FleetCore.step only")
        ax2.plot([p["n"] for p in ps], [1e6 * p["cpu_sec_per_step"] / p["n"] for p in ps],
                 marker + "-", color=line.get_color(), label=graph)
        ax2.plot([p["n"] for p in ps], [1e6 * p["core_sec_per_step"] / p["n"] for p in ps],
                 marker + "--", mfc="none", color=line.get_color(),
                 label=f"{graph}: FleetCore.step only")
    xs = np.linspace(0, max(p["n"] + p["edges"] for p in points), 50)
    ax.plot(xs, 1e6 * (fit["slope_s_per_unit"] * xs + fit["intercept_s"]), "k--",
            label=f"fit {1e9 * fit['slope_s_per_unit']:.0f} ns x (N+E) + "
                  f"{1e6 * fit['intercept_s']:.0f} us, R2 {fit['r2']:.3f}")
    ax.set_xlabel("vehicles + edges (N + E)")
    ax.set_ylabel("CPU time per parallel_env step [us]")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    ax2.set_xscale("log")
    ax2.set_xlabel("vehicles N")
    ax2.set_ylabel("CPU time per step per vehicle [us]")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=7)
    fig.suptitle("parallel_env step cost vs fleet size (obs, rewards, infos; faults off)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def section_memory(args) -> dict:
    from auv_coord_env.envs.pettingzoo_env import parallel_env
    from auv_coord_env.envs.vector_env import FleetVectorEnv

    out: dict[str, Any] = {}

    def traced(make: Callable[[], Any]) -> int:
        gc.collect()
        tracemalloc.start()
        obj = make()
        cur = tracemalloc.get_traced_memory()[0]
        tracemalloc.stop()
        del obj
        return cur

    def vec(b: int):
        env = FleetVectorEnv(num_envs=b)
        env.reset(seed=0)
        step = env.step(np.zeros((b, env.core.n_vehicles)))
        return env, step

    small, large = (256, 1024) if args.quick else (1024, 4096)
    m1, m2 = traced(lambda: vec(small)), traced(lambda: vec(large))
    out["vector"] = {"worlds": [small, large], "bytes": [m1, m2],
                     "bytes_per_vehicle_world": (m2 - m1) / ((large - small) * 3)}

    def par(n: int):
        env = parallel_env(preset="chain5", n_vehicles=n, graph="random_tree", graph_seed=0)
        env.reset(seed=0)
        acts = {a: np.zeros(env.action_space(a).shape) for a in env.possible_agents}
        return env, env.step(acts)

    p1, p2 = traced(lambda: par(100)), traced(lambda: par(300))
    out["parallel_env"] = {"vehicles": [100, 300], "bytes": [p1, p2],
                           "bytes_per_vehicle": (p2 - p1) / 200}
    print(json.dumps(out), flush=True)

    # growth: a long run, RSS sampled every 10 %
    n_steps = 100_000 if args.quick else 1_000_000
    env = parallel_env(preset="paper")
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    pool = [{a: rng.uniform(-1, 1, env.action_space(a).shape) for a in env.possible_agents}
            for _ in range(POOL)]
    samples = []
    resets = 0
    t0 = time.perf_counter()
    for k in range(n_steps):
        if k % (n_steps // 10) == 0:
            samples.append((k, rss_mb()))
        env.step(pool[k % POOL])
        if not env.agents:
            env.reset()
            resets += 1
    samples.append((n_steps, rss_mb()))
    out["long_run"] = {"env_steps": n_steps, "agent_steps": 3 * n_steps, "resets": resets,
                       "seconds": time.perf_counter() - t0, "rss_mb": samples,
                       "growth_mb_after_10pct": samples[-1][1] - samples[1][1]}
    print(json.dumps(out["long_run"]), flush=True)
    return out


class _Timed:
    """Accumulates the seconds spent in the wrapped VecEnv's reset/step_wait."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self.steps = 0
        self.first_reset: float | None = None


def section_ppo(args) -> dict:
    try:
        import torch
        from stable_baselines3 import PPO
        from stable_baselines3.common.vec_env import VecEnvWrapper, VecMonitor, VecNormalize
    except ImportError:
        return {"skipped": "stable-baselines3/torch not installed"}
    from auv_coord_env.rl.config import resolve_config
    from auv_coord_env.rl.vec_env import SharedPolicyVecEnv

    torch.set_num_threads(1)
    cfg = resolve_config("ppo", "auv_coord_v0")
    timer = _Timed()

    class TimedVecEnv(VecEnvWrapper):
        def reset(self):
            t0 = time.perf_counter()
            obs = self.venv.reset()
            dt = time.perf_counter() - t0
            timer.seconds += dt
            if timer.first_reset is None:
                timer.first_reset = dt
            return obs

        def step_wait(self):
            t0 = time.perf_counter()
            out = self.venv.step_wait()
            timer.seconds += time.perf_counter() - t0
            timer.steps += 1
            return out

        def step_async(self, actions):
            t0 = time.perf_counter()
            self.venv.step_async(actions)
            timer.seconds += time.perf_counter() - t0

    raw = SharedPolicyVecEnv(cfg.n_envs, **cfg.env_kwargs)
    raw.seed(args.seed)
    venv = VecMonitor(TimedVecEnv(raw))
    if cfg.normalize:  # as training does (rl.training): VecNormalize over the monitor
        venv = VecNormalize(venv, **cfg.normalize)
    kwargs = cfg.algo_kwargs()
    rollout = int(kwargs.get("n_steps", 2048)) * raw.num_envs
    n_rollouts = 2 if args.quick else 8
    model = PPO(cfg.policy, venv, seed=args.seed, device="cpu", verbose=0, **kwargs)
    t0 = time.perf_counter()
    model.learn(total_timesteps=n_rollouts * rollout)
    wall = time.perf_counter() - t0
    out = {"env": "auv_coord_v0 (SharedPolicyVecEnv, configs/ppo.yaml)",
           "worlds": raw.n_worlds, "agents": raw.n_agents, "timesteps": n_rollouts * rollout,
           "wall_s": wall, "env_s": timer.seconds, "env_share": timer.seconds / wall,
           "env_steps": timer.steps, "torch_threads": torch.get_num_threads(),
           "first_reset_s": timer.first_reset or 0.0,
           "steady_share": (timer.seconds - (timer.first_reset or 0.0))
           / (wall - (timer.first_reset or 0.0)),
           "us_per_env_step": (timer.seconds - (timer.first_reset or 0.0)) / max(timer.steps, 1),
           "backend": getattr(raw.core, "backend_used", "?")}
    print(json.dumps(out), flush=True)
    return out


_COMPILE_SNIPPET = r"""
import json, time
t0 = time.perf_counter()
from auv_coord_env.envs import fused
from auv_coord_env.envs.pettingzoo_env import parallel_env
t_import = time.perf_counter() - t0
env = parallel_env(preset="paper")
acts = {a: env.action_space(a).sample() * 0 for a in env.possible_agents}
t1 = time.perf_counter()
env.reset(seed=0)
reset = time.perf_counter() - t1
t1 = time.perf_counter()
env.step(acts)
first = time.perf_counter() - t1
t2 = time.perf_counter()
env.step(acts)
second = time.perf_counter() - t2
print(json.dumps({"import_s": t_import, "first_reset_s": reset, "first_step_s": first,
                  "second_step_s": second, "backend": env.core.backend_used}))
"""


def section_compile(args) -> dict:
    """Compile (empty numba cache) and cache-load times, each in a fresh process."""
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        for label in ("cold cache (compile)", "warm cache (load)"):
            res = subprocess.run([sys.executable, "-c", _COMPILE_SNIPPET], env=env, cwd=ROOT,
                                 capture_output=True, text=True, check=True)
            out[label] = json.loads(res.stdout.strip().splitlines()[-1])
    print(json.dumps(out), flush=True)
    return out


def _time_calls(fn: Callable[[], Any], seconds: float = 0.3) -> float:
    """Median seconds per call of ``fn`` over 5 chunks."""
    fn()
    n = 1
    while True:
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        if time.perf_counter() - t0 > 0.02:
            break
        n *= 2
    n = max(1, int(n * seconds / 5 / (time.perf_counter() - t0 + 1e-9) * 1))
    chunks = []
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        chunks.append((time.perf_counter() - t0) / n)
    return statistics.median(chunks)


def section_profile(args) -> dict:
    """Per-phase cost of one parallel_env step: numpy reference path vs fused path."""
    import cProfile
    import io
    import pstats

    from auv_coord_env.envs.pettingzoo_env import parallel_env

    out: dict[str, Any] = {}
    for label, kw in (("paper (3 vehicles)", {"preset": "paper"}),
                      ("random tree, 100 vehicles", {"preset": "chain5", "n_vehicles": 100,
                                                     "graph": "random_tree",
                                                     "graph_seed": 0})):
        res: dict[str, Any] = {}
        for backend in ("numpy", "numba"):
            env = parallel_env(**kw)
            try:
                env.core.set_backend(backend)
            except (ImportError, ValueError):
                continue
            env.reset(seed=0)
            rng = np.random.default_rng(0)
            shape = env.action_space(env.possible_agents[0]).shape
            pool = [{a: rng.uniform(-1, 1, shape) for a in env.possible_agents}
                    for _ in range(POOL)]
            k = [0]

            def one(env=env, pool=pool, k=k):
                env.step(pool[k[0] % POOL])
                k[0] += 1
                if not env.agents:
                    env.reset()

            total = _time_calls(one)
            phases = step_phases(env, pool[0])
            pr = cProfile.Profile()
            pr.enable()
            for _ in range(2000 if env.core.n_vehicles < 10 else 300):
                one()
            pr.disable()
            s = io.StringIO()
            pstats.Stats(pr, stream=s).sort_stats("tottime").print_stats(12)
            res[backend] = {"step_s": total, "phases_s": phases,
                            "cprofile_top": _trim_profile(s.getvalue())}
            print(label, backend, json.dumps({"step_us": 1e6 * total,
                                              **{k: 1e6 * v for k, v in phases.items()}}),
                  flush=True)
        out[label] = res
    return out


def step_phases(env, actions: dict) -> dict[str, float]:
    """Seconds per call of the parts of one ``parallel_env.step`` (medians, each timed
    on its own from the same state): the core's step and its parts, and the infos."""
    from auv_coord_env.dynamics.integrate import step as plant_step
    from auv_coord_env.envs.infos import agent_infos
    from auv_coord_env.envs.task import termination_codes, write_rewards

    core = env.core
    env.reset(seed=0)
    buf = np.array([actions[a] for a in env.possible_agents])[None]

    def core_step() -> None:
        res = core.step(buf)
        if res.terminated[0] or res.truncated[0]:
            core.reset(env.np_random)

    out = {"core.step (all of it)": _time_calls(core_step)}
    core.reset(env.np_random)
    res = core.step(buf)
    if core.fused is not None:
        f = core.fused
        # on copies of the state (the kernel advances it in place), reset to the same
        # state before every call: the copies cost ~0.3 us of the figure
        x0, r0, m0, s0 = core.x.copy(), core.rudder.copy(), core.message.copy(), core.steps
        x, r, m, st = x0.copy(), r0.copy(), m0.copy(), s0.copy()

        def kernel_call() -> None:
            x[...], r[...], m[...], st[...] = x0, r0, m0, s0
            f.step(x, r, m, st, buf, core.plant, True)

        out["fused kernel call (FusedStep.step: numba dispatch + the compiled step)"] = \
            _time_calls(kernel_call)
    else:
        command = np.clip(buf, -1, 1)[..., 0] * core.rudder_limit
        out["plant: actuator + RK4 (integrate.step)"] = _time_calls(
            lambda: plant_step(core.x, core.rudder, command, core.plant, core.dt,
                               core.substeps))
        out["delivery + observation + coordinated errors (snapshot)"] = \
            _time_calls(core.snapshot)
        out["termination (task.termination_codes)"] = _time_calls(
            lambda: termination_codes(core.x, core.task))
        snap = core.snapshot()
        term = termination_codes(core.x, core.task) != 0
        ratio = core.rudder / core.rudder_limit
        out["reward (task.write_rewards)"] = _time_calls(
            lambda: write_rewards(snap.table, core.task, ratio, term))
    out["per-agent infos (agent_infos)"] = _time_calls(lambda: agent_infos(res))
    return out


def _trim_profile(text: str) -> str:
    lines = [ln.rstrip() for ln in text.splitlines() if ln.strip()]
    keep = [ln for ln in lines if "ncalls" in ln or ln.lstrip()[:1].isdigit()]
    root = str(ROOT) + "/"
    return "\n".join(ln.replace(root, "").replace(sys.prefix + "/", "") for ln in keep[:13])


# -------------------------------------------------------------------- report
def versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for pkg in ("auv-coord-env", "numpy", "numba", "llvmlite", "gymnasium", "pettingzoo",
                "mpe2", "vmas", "torch", "stable-baselines3"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def machine() -> dict[str, str]:
    model = "?"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        nproc = subprocess.run(["nproc"], capture_output=True, text=True,
                               check=False).stdout.strip()
    except OSError:
        nproc = str(os.cpu_count())
    threads = "-"
    try:
        import numba

        threads = f"{numba.config.NUMBA_NUM_THREADS} (layer {numba.config.THREADING_LAYER})"
    except ImportError:
        pass
    try:
        mem = Path("/proc/meminfo").read_text().splitlines()[0].split(":", 1)[1].strip()
    except OSError:
        mem = "?"
    return {"cpu": model, "cores": nproc, "platform": platform.platform(),
            "memory": mem, "numba_threads": threads,
            "other_jobs": other_jobs()}


def other_jobs() -> str:
    """The other busy processes at the start (the machine is shared), by ps."""
    try:
        out = subprocess.run(["ps", "-eo", "pid,pcpu,args", "--sort=-pcpu"], check=False,
                             capture_output=True, text=True).stdout.splitlines()[1:]
    except OSError:
        return "?"
    busy = []
    for line in out:
        pid, pcpu, cmd = (line.split(None, 2) + ["", ""])[:3]
        if not pid.isdigit() or int(pid) == os.getpid() or float(pcpu) < 20 \
                or cmd.startswith("ps "):
            continue
        busy.append(f"{float(pcpu):.0f}% {cmd.strip()[:90]}")
    return "; ".join(busy[:4]) or "none above 20 % CPU"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sections", nargs="+", choices=SECTIONS, default=list(SECTIONS))
    parser.add_argument("--repeats", type=int, default=7, help="timed repeats per contender")
    parser.add_argument("--seconds", type=float, default=0.6, help="seconds per timed chunk")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true", help="fewer sizes/steps (smoke test)")
    parser.add_argument("--out", default=str(HERE), help="folder for RESULTS.md, scaling.png")
    args = parser.parse_args(argv)
    if args.quick:
        args.repeats, args.seconds = min(args.repeats, 3), min(args.seconds, 0.2)
    Path(args.out).mkdir(parents=True, exist_ok=True)

    results: dict[str, Any] = {
        "command": " ".join([Path(sys.executable).name, *sys.argv]),
        "machine": machine(), "versions": versions(), "load_start": load(),
        "started": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
    }
    for name in args.sections:
        print(f"== {name} (load {load()})", flush=True)
        t0 = time.perf_counter()
        results[name] = globals()[f"section_{name}"](args)
        results[f"{name}_seconds"] = time.perf_counter() - t0
    results["load_end"] = load()
    out = Path(args.out)
    (out / "results.json").write_text(json.dumps(results, indent=1, default=str))
    from report import write_report  # benchmarks/report.py

    write_report(results, out / "RESULTS.md")
    print(f"wrote {out / 'RESULTS.md'}")


if __name__ == "__main__":
    sys.path.insert(0, str(HERE))
    main()
