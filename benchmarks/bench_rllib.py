"""RLlib sampling throughput: the native env runner vs RLlib's PettingZoo route, and scaling.

One run measures, in this process and interleaved (generic, native, generic, ...;
medians over the repeats; each ratio is the median of the per-repeat ratios, so a load
change hits both sides of a pair):

* ``runner``  agent-steps/s of ONE env runner (RLlib's ``EnvRunner.sample``, explore=True:
  env steps, the module's forward pass, the connectors, the episode bookkeeping), built
  in this process (no Ray cluster), the same :class:`FleetPPOTorchModule` (64-64 MLPs) on
  both sides:

  - ``generic x1``: what a new user writes - RLlib's ``MultiAgentEnvRunner`` over
    ``ParallelPettingZooEnv(auv_coord_env.parallel_env(...))``, one world per runner;
  - ``generic xB``: the same runner with ``num_envs_per_env_runner = B``: RLlib's
    ``SyncVectorMultiAgentEnv`` steps B PettingZoo envs one after the other (the best
    the generic route can do);
  - ``native loop xB``: :class:`FleetEnvRunner` with ``array_sampling = False``: B worlds
    in one ``FleetCore``, one compiled step per env step of all B worlds, RLlib's own
    sampling loop around it (connectors and ``add_env_step`` per agent and step);
  - ``native xB``: :class:`FleetEnvRunner` as shipped: the same worlds, sampled on arrays
    (one forward pass per step, the episodes built at the end of ``sample()``).

* ``env``     the envs alone (no RLlib): agent-steps/s of B ``ParallelPettingZooEnv``
  stepped in a loop vs one ``FleetVectorMultiAgentEnv`` of B worlds, with the per-agent
  dicts RLlib consumes - where the runner's time goes.
* ``train``   PPO (configs/rllib_ppo.yaml, one local env runner of B worlds, 20 s
  episodes) from the same seed with the runner's array sampling and with RLlib's loop,
  their iterations interleaved: wall time per iteration and the episode return mean
  (a check that the array path's episodes train as RLlib's do, and what it saves).
* ``scaling`` total agent-steps/s of 1 and 2 remote native env runners (Ray actors on a
  local Ray of 2 CPUs, sampling concurrently; the driver waits), B worlds each, with
  each runner's CPU time over wall time during its sample (1: it had a core to itself).

Settings: the ``paper`` preset (3 vehicles), 300 s episodes (they reset inside the
timing), random initial weights, ``torch.set_num_threads(1)`` in every process.

    .venv/bin/python benchmarks/bench_rllib.py                 # -> benchmarks/rllib_results.json
    .venv/bin/python benchmarks/bench_rllib.py --quick         # fewer, shorter repeats
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")

import numpy as np

HERE = Path(__file__).resolve().parent
ENV = {"preset": "paper", "initial_depth_range": [5.0, 15.0]}


def _ppo_config(env_runner: str, worlds: int, runners: int = 0) -> Any:
    """A PPOConfig whose env runner samples ``worlds`` worlds with our module."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    from auv_coord_env.rl.rllib.env import AUVCoordMultiAgentEnv, FleetEnvRunner
    from auv_coord_env.rl.rllib.module import FleetPPOTorchModule

    # both sides without RLlib's action unsquashing (the identity for Box(-1, 1); the env
    # clips): what differs is the env and the runner
    cfg = PPOConfig().framework("torch")
    same = {"env_config": ENV, "normalize_actions": False, "clip_actions": False}
    if env_runner == "native":
        cfg = cfg.environment(env=AUVCoordMultiAgentEnv, **same).env_runners(
            env_runner_cls=FleetEnvRunner)
    else:
        from ray.tune.registry import register_env

        register_env("auv_pz", _pz_env)
        cfg = cfg.environment(env="auv_pz", **same)
    return (cfg.env_runners(num_env_runners=runners, num_envs_per_env_runner=worlds,
                            rollout_fragment_length=100, num_cpus_per_env_runner=1)
            .multi_agent(policies={"shared"}, policy_mapping_fn=_shared)
            .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs={
                "shared": RLModuleSpec(module_class=FleetPPOTorchModule,
                                       model_config={"pi_hiddens": [64, 64],
                                                     "vf_hiddens": [64, 64]})}))
            .training(train_batch_size_per_learner=max(100 * worlds * max(runners, 1), 200))
            .debugging(seed=0, log_level="ERROR"))


def _shared(agent_id: Any, episode: Any = None, **kwargs: Any) -> str:
    return "shared"


def _pz_env(config: dict) -> Any:
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    import auv_coord_env

    return ParallelPettingZooEnv(auv_coord_env.parallel_env(**config))


def _runner(kind: str, worlds: int) -> Any:
    import torch
    from ray.rllib.env.multi_agent_env_runner import MultiAgentEnvRunner

    from auv_coord_env.rl.rllib.env import FleetEnvRunner

    torch.set_num_threads(1)
    native = kind.startswith("native")
    cfg = _ppo_config("native" if native else "generic", worlds)
    runner = (FleetEnvRunner if native else MultiAgentEnvRunner)(config=cfg)
    if kind == "native loop":
        runner.array_sampling = False
    return runner


def _time_sample(runner: Any, env_steps: int) -> float:
    """agent-steps/s of ``runner.sample(num_timesteps=env_steps)`` (3 agents per env step)."""
    t0 = time.perf_counter()
    episodes = runner.sample(num_timesteps=env_steps, explore=True)
    dt = time.perf_counter() - t0
    agent_steps = sum(e.agent_steps() for e in episodes)
    return agent_steps / dt


def section_runner(worlds: int, repeats: int, budget: int) -> dict[str, Any]:
    """One env runner: generic x1, generic xB, native loop xB, native xB (agent-steps/s)."""
    kinds = {"generic x1": ("generic", 1), f"generic x{worlds}": ("generic", worlds),
             f"native loop x{worlds}": ("native loop", worlds),
             f"native x{worlds}": ("native", worlds)}
    runners = {k: _runner(kind, b) for k, (kind, b) in kinds.items()}
    # env steps per timed sample (a world's step is one env step): ~200 vector steps of the
    # B-world runners, fewer single-world steps (they are the slow side)
    steps = {k: (budget // 4 if b == 1 else budget * b // 20) for k, (_, b) in kinds.items()}
    for k, r in runners.items():  # warm-up: module, connectors, numba
        r.sample(num_timesteps=min(steps[k], 200), explore=True)
    rates: dict[str, list[float]] = {k: [] for k in kinds}
    order = list(kinds)
    for rep in range(repeats):
        for k in (order if rep % 2 == 0 else order[::-1]):
            rates[k].append(_time_sample(runners[k], steps[k]))
    for r in runners.values():
        r.stop()
    native = rates[f"native x{worlds}"]
    out = {k: statistics.median(v) for k, v in rates.items()}
    ratios = {k: statistics.median(n / g for n, g in zip(native, v))
              for k, v in rates.items() if k != f"native x{worlds}"}
    return {"agent_steps_per_s": out, "native_over": ratios, "repeats": repeats,
            "env_steps_per_sample": steps, "raw": rates}


def section_env(worlds: int, repeats: int, steps: int) -> dict[str, Any]:
    """The envs alone: B ParallelPettingZooEnv in a loop vs one B-world vector env."""
    from auv_coord_env.rl.rllib.env import FleetVectorMultiAgentEnv

    pz = [_pz_env(ENV) for _ in range(worlds)]
    vec = FleetVectorMultiAgentEnv(ENV, worlds)
    rng = np.random.default_rng(0)
    names = vec.names
    pool = [[{n: rng.uniform(-1, 1, 3) for n in names} for _ in range(worlds)]
            for _ in range(16)]
    for i, e in enumerate(pz):
        e.reset(seed=i)
    vec.reset(seed=0)

    def run_pz() -> float:
        t0 = time.perf_counter()
        for k in range(steps):
            acts = pool[k % 16]
            for b, e in enumerate(pz):
                _, _, te, tr, _ = e.step(acts[b])
                if te["__all__"] or tr["__all__"]:
                    e.reset()
        return steps * worlds * 3 / (time.perf_counter() - t0)

    def run_vec() -> float:
        t0 = time.perf_counter()
        for k in range(steps):
            vec.step(pool[k % 16])
        return steps * worlds * 3 / (time.perf_counter() - t0)

    run_pz(), run_vec()
    a, b = [], []
    for rep in range(repeats):
        if rep % 2 == 0:
            a.append(run_pz())
            b.append(run_vec())
        else:
            b.append(run_vec())
            a.append(run_pz())
    return {"agent_steps_per_s": {f"ParallelPettingZooEnv x{worlds} (loop)": statistics.median(a),
                                  f"FleetVectorMultiAgentEnv x{worlds}": statistics.median(b)},
            "ratio": statistics.median(y / x for x, y in zip(a, b)), "repeats": repeats}


def section_scaling(worlds: int, repeats: int, env_steps: int) -> dict[str, Any]:
    """1 vs 2 remote native env runners on a local Ray (2 CPUs): total agent-steps/s."""
    import ray

    from auv_coord_env.distributed import ray_session

    out: dict[str, Any] = {}
    with ray_session("local", num_cpus=2):
        for n in (1, 2):
            algo = _ppo_config("native", worlds, runners=n).build_algo()
            group = algo.env_runner_group

            def sample(runner: Any, steps: int = env_steps) -> tuple[int, float, float]:
                """(agent steps, CPU seconds, wall seconds) of one sample() in the actor."""
                import torch

                torch.set_num_threads(1)
                c0, w0 = time.process_time(), time.perf_counter()
                n = sum(e.agent_steps() for e in runner.sample(num_timesteps=steps,
                                                               explore=True))
                return n, time.process_time() - c0, time.perf_counter() - w0

            group.foreach_env_runner(sample, local_env_runner=False)  # warm-up
            rates, cpu_share = [], []
            for _ in range(repeats):
                t0 = time.perf_counter()
                done = group.foreach_env_runner(sample, local_env_runner=False)
                rates.append(sum(d[0] for d in done) / (time.perf_counter() - t0))
                # CPU time / wall time of each runner's sample(): 1 = it had a core to itself
                cpu_share.append([d[1] / d[2] for d in done])
            nodes = group.foreach_env_runner(
                lambda r: ray.get_runtime_context().get_node_id(), local_env_runner=False)
            algo.stop()
            out[f"{n} env runner{'s' if n > 1 else ''}"] = {
                "agent_steps_per_s": statistics.median(rates), "raw": rates,
                "runners": len(nodes), "cpu_share_per_runner": cpu_share,
                "load_avg": os.getloadavg()}
    one = out["1 env runner"]["agent_steps_per_s"]
    out["speedup"] = out["2 env runners"]["agent_steps_per_s"] / one
    return out


def section_train(worlds: int, iterations: int, seeds: list[int]) -> dict[str, Any]:
    """PPO with array sampling vs RLlib's loop, per seed, iterations interleaved.  The
    untrained policy ends most 20 s episodes early (surface or depth limits), so the
    episode length, not the return (a longer episode sums more cost), shows learning."""
    from auv_coord_env.distributed import ray_session
    from auv_coord_env.rl.rllib import config as rconf
    from auv_coord_env.rl.rllib.training import build_algorithm

    cfg = rconf.resolve_rllib_config(
        "ppo", "auv_coord_v0", timesteps=iterations * worlds * 128, n_envs=worlds,
        num_env_runners=0, env_kwargs={**ENV, "episode_duration": 20.0},
        hyperparams={"rollout_fragment_length": 128,
                     "train_batch_size_per_learner": worlds * 128,
                     "minibatch_size": worlds * 64})
    full = round(20.0 / 0.05)
    out: dict[str, Any] = {"worlds": worlds, "env_steps_per_iteration": worlds * 128,
                           "iterations": iterations, "episode_steps": full, "seeds": {}}
    with ray_session("local", num_cpus=1):
        for seed in seeds:
            algos = {"arrays": build_algorithm(cfg, seed=seed),
                     "rllib loop": build_algorithm(cfg, seed=seed)}
            algos["rllib loop"].env_runner_group.foreach_env_runner(
                lambda r: setattr(r, "array_sampling", False), local_env_runner=True)
            curves: dict[str, dict[str, list]] = {
                name: {"wall_s": [], "episode_return_mean": [], "episode_len_mean": [],
                       "episodes": [], "sampling": []} for name in algos}
            for it in range(iterations):
                for name in (list(algos) if it % 2 == 0 else list(algos)[::-1]):
                    t0 = time.perf_counter()
                    res = algos[name].train()
                    c = curves[name]
                    c["wall_s"].append(time.perf_counter() - t0)
                    runners = res.get("env_runners", {})
                    for key in ("episode_return_mean", "episode_len_mean"):
                        c[key].append(float(runners.get(key, float("nan"))))
                    c["episodes"].append(int(runners.get("num_episodes", 0)))
                    c["sampling"].append(algos[name].env_runner_group.foreach_env_runner(
                        lambda r: r.last_sampling, local_env_runner=True)[0])
            for a in algos.values():
                a.stop()
            summary = {}
            for name, c in curves.items():
                lens = c["episode_len_mean"]
                first = next((i + 1 for i, v in enumerate(lens) if v >= full), None)
                summary[name] = {
                    "median_iteration_wall_s": statistics.median(c["wall_s"][1:]),
                    "first_iteration_at_full_length": first,
                    "mean_len_last_20": statistics.fmean(lens[-20:]),
                    "mean_len_first_10": statistics.fmean(lens[:10])}
            out["seeds"][str(seed)] = {"curves": curves, "summary": summary}
    walls = {name: statistics.median(v["summary"][name]["median_iteration_wall_s"]
                                     for v in out["seeds"].values())
             for name in ("arrays", "rllib loop")}
    out["median_iteration_wall_s"] = walls
    out["iteration_speedup"] = walls["rllib loop"] / walls["arrays"]
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--worlds", type=int, default=64,
                   help="B worlds per env runner (64; the train section uses 16)")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--quick", action="store_true", help="2 repeats, short samples")
    p.add_argument("--sections", nargs="+", default=["runner", "env", "scaling"],
                   choices=["runner", "env", "scaling", "train"])
    p.add_argument("--iterations", type=int, default=80, help="PPO iterations of 'train'")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="seeds of 'train'")
    p.add_argument("--out", default=str(HERE / "rllib_results.json"))
    args = p.parse_args(argv)
    repeats = 2 if args.quick else args.repeats
    budget = 1000 if args.quick else 4000  # env steps per timed sample (x3 agent steps)
    import ray
    import torch

    result: dict[str, Any] = {
        "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "machine": {"cpu_count": os.cpu_count(), "python": platform.python_version(),
                    "ray": ray.__version__, "torch": torch.__version__,
                    "load_avg_start": os.getloadavg()},
        "settings": {"worlds": args.worlds, "repeats": repeats, "env": ENV,
                     "command": " ".join([Path(sys.executable).name, *sys.argv])},
    }
    if "runner" in args.sections:
        result["runner"] = section_runner(args.worlds, repeats, budget)
        print(json.dumps(result["runner"]["agent_steps_per_s"], indent=1),
              result["runner"]["native_over"], flush=True)
    if "env" in args.sections:
        result["env"] = section_env(args.worlds, repeats, budget // args.worlds * 4 or 20)
        print(json.dumps(result["env"], indent=1), flush=True)
    if "train" in args.sections:
        result["train"] = section_train(16, args.iterations, args.seeds)
        tr = result["train"]
        print(json.dumps({seed: v["summary"] for seed, v in tr["seeds"].items()}, indent=1),
              tr["median_iteration_wall_s"], flush=True)
    if "scaling" in args.sections:
        result["scaling"] = section_scaling(args.worlds, repeats, budget)
        print(json.dumps({k: v if not isinstance(v, dict) else v["agent_steps_per_s"]
                          for k, v in result["scaling"].items()}, indent=1), flush=True)
    result["machine"]["load_avg_end"] = os.getloadavg()
    Path(args.out).write_text(json.dumps(result, indent=2))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
