"""Command line: ``auv-coord <subcommand>`` (also ``python -m auv_coord_env``)."""

from __future__ import annotations

import argparse
import atexit
import math
import os
import sys
from collections.abc import Sequence
from typing import NoReturn


# argparse types: a bad value gives "argument --NAME: <message>" (ArgumentTypeError)
def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="auv-coord",
        description="Coordinated depth control of AUV fleets (Wang & Zhang 2018): "
        "reproduction, simulation, training and benchmarks.",
    )
    from . import __version__

    parser.add_argument("--version", action="version", version=f"auv-coord {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    rep = sub.add_parser(
        "reproduce",
        help="run the paper's Section 5 scenario (SMC and adaptive SMC) and write figures 4-9",
        description="Run Section 5 of the paper: 3 AUVs on the Figure 1 graph, SMC and "
        "adaptive SMC on the same uncertain plant. Writes fig4..fig9 PNGs and metrics.json.",
    )
    rep.add_argument("--out", required=True, help="output directory")
    rep.add_argument("--duration", type=_positive_float, default=300.0,
                     help="simulated time in seconds (default 300)")
    rep.add_argument("--dt", type=_positive_float, default=0.05,
                     help="control step in seconds (default 0.05; the boundary-layer variant "
                     "uses phi = k * dt)")
    rep.add_argument("--quiet", action="store_true", help="do not print the table")
    _add_train_parser(sub)
    _add_simulate_parser(sub)
    _add_benchmark_parsers(sub)
    return parser


def _add_simulate_parser(sub: argparse._SubParsersAction) -> None:
    from ._baselines import load

    POLICY_NAMES = load().POLICY_NAMES  # the policy registry (plain numpy)

    sim = sub.add_parser(
        "simulate",
        help="run a scenario file with a scripted controller and write figures 4-9",
        description="Run a scenario file (YAML/JSON, docs/scenarios.md; or the name of a "
        "shipped one in configs/scenarios/) with a scripted policy from baselines, acting on "
        "the env's observations, faults included. Writes fig4..fig9 PNGs and metrics.json "
        "as `reproduce` does.",
    )
    sim.add_argument("--scenario", required=True, metavar="FILE",
                     help="scenario file, or a shipped scenario's name (e.g. chain5_faults)")
    sim.add_argument("--controller", required=True, choices=list(POLICY_NAMES),
                     help="scripted policy")
    sim.add_argument("--out", required=True, help="output directory")
    sim.add_argument("--seed", type=_nonnegative_int, default=None,
                     help="episode seed (default: the file's seed, else 0)")
    sim.add_argument("--duration", type=_positive_float, default=None,
                     help="override the scenario's episode duration in seconds")
    sim.add_argument("--quiet", action="store_true", help="do not print the table")


def _simulate(args: argparse.Namespace) -> int:
    from .experiments.simulate import simulate_scenario

    simulate_scenario(args.scenario, args.controller, args.out, seed=args.seed,
                      duration=args.duration, quiet=args.quiet)
    return 0


def _integer(text: str, low: int) -> int:
    try:
        value = float(text)  # accepts 1e6
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value.is_integer() and value >= low):
        raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {text!r}")
    return int(value)


def _positive_int(text: str) -> int:
    return _integer(text, 1)


def _nonnegative_int(text: str) -> int:
    return _integer(text, 0)


def _add_train_parser(sub: argparse._SubParsersAction) -> None:
    from .rl.config import ALGOS, ENV_IDS  # plain python: no torch

    tr = sub.add_parser(
        "train",
        help="train PPO/SAC (stable-baselines3) on a Gymnasium id or the multi-agent env",
        description="Train a policy with stable-baselines3 (pip install -e '.[rl]'). "
        "Hyperparameters come from configs/<algo>.yaml (section = the env id); the run "
        "directory gets model.zip, vecnormalize.pkl, config.yaml, run.yaml (seed, versions, "
        "wall time), checkpoints/ and tb/ (TensorBoard). See docs/training.md. With --engine "
        "rllib: Ray RLlib PPO on auv_coord_v0 (configs/rllib_ppo.yaml; checkpoint/ instead of "
        "model.zip), see docs/distributed.md.",
    )
    tr.add_argument("--algo", required=True, choices=sorted(ALGOS), help="algorithm")
    tr.add_argument("--env", required=True, choices=list(ENV_IDS), metavar="ENV",
                    help=f"env id: one of {', '.join(ENV_IDS)} (auv_coord_v0: the PettingZoo "
                    "env, one policy shared by all agents)")
    tr.add_argument("--timesteps", type=_positive_int, default=None,
                    help="total environment steps, summed over sub-envs (default: the "
                    "config's n_timesteps; with --resume, the total to reach)")
    tr.add_argument("--seed", type=_nonnegative_int, default=0,
                    help="random seed (default 0); with --resume give the original run's seed: "
                    "the resumed segment is seeded from it and the checkpoint's step count")
    tr.add_argument("--out", required=True, help="run directory, e.g. runs/NAME")
    tr.add_argument("--config", default=None, metavar="FILE",
                    help="hyperparameter YAML keyed by env id (default configs/<algo>.yaml)")
    tr.add_argument("--resume", default=None, metavar="CHECKPOINT",
                    help="checkpoint zip (or run directory: its model.zip, or for a killed "
                    "run its newest complete checkpoint) to continue from; its "
                    "VecNormalize statistics are restored and the step count continues")
    tr.add_argument("--n-envs", type=_positive_int, default=None, metavar="B",
                    help="parallel envs (auv_coord_v0: worlds, each of N agents)")
    tr.add_argument("--env-config", default=None, metavar="FILE",
                    help="YAML mapping of env config keys (e.g. {preset: chain5}); "
                    "applied over the config's env_kwargs")
    tr.add_argument("--env-kwargs", nargs="+", default=None, metavar="KEY=VALUE",
                    help="env config keys, values in YAML (e.g. initial_depth_range=[5,30]); "
                    "applied last")
    tr.add_argument("--hyperparams", nargs="+", default=None, metavar="KEY=VALUE",
                    help="override config-section keys (e.g. learning_rate=1e-4 gamma=0.998)")
    tr.add_argument("--checkpoint-freq", type=_positive_int, default=None, metavar="STEPS",
                    help="steps between checkpoints (default: a tenth of the run, at least 10000)")
    tr.add_argument("--eval-freq", type=_nonnegative_int, default=0, metavar="STEPS",
                    help="steps between paper-scenario evaluations logged to TensorBoard "
                    "(auv_coord_v0 only; default 0 = off)")
    tr.add_argument("--no-tensorboard", action="store_true", help="no TensorBoard logs")
    bar = tr.add_mutually_exclusive_group()
    bar.add_argument("--progress-bar", dest="progress_bar", action="store_true", default=None,
                     help="force the progress bar (default: on for a terminal, off under CI)")
    bar.add_argument("--no-progress-bar", dest="progress_bar", action="store_false")
    tr.add_argument("--overwrite", action="store_true", help="replace an existing model in --out")
    tr.add_argument("--threads", type=_positive_int, default=1,
                    help="torch threads (default 1)")
    tr.add_argument("--verbose", type=_nonnegative_int, default=0,
                    help="SB3 verbosity (0 none, 1 info, 2 debug)")
    # the RLlib engine (docs/distributed.md); --checkpoint-freq, --seed, --config, --n-envs
    # (worlds per env runner), --env-config/--env-kwargs, --hyperparams, --overwrite and
    # --no-tensorboard apply to it too
    tr.add_argument("--engine", choices=("sb3", "rllib"), default="sb3",
                    help="sb3 (stable-baselines3, default) or rllib (Ray RLlib; needs the "
                    "distributed extra; hyperparameters from configs/rllib_<algo>.yaml)")
    tr.add_argument("--num-env-runners", type=_nonnegative_int, default=None, metavar="R",
                    help="rllib: Ray actors that sample, each stepping --n-envs worlds in one "
                    "call (default: the config's; 0 samples in the driver)")
    tr.add_argument("--address", default=None, metavar="ADDRESS",
                    help="rllib: Ray cluster to train on ('auto' or HOST:PORT; default: a "
                    "local Ray instance)")


def _train(args: argparse.Namespace, argv: Sequence[str] | None) -> int:
    from .rl.config import load_config_file, merge_env_kwargs, parse_key_values

    env_kwargs: dict = {}
    if args.env_config is not None:
        env_kwargs = load_config_file(args.env_config)
    env_kwargs = merge_env_kwargs(env_kwargs, parse_key_values(args.env_kwargs, "--env-kwargs"))
    if args.engine == "rllib":
        return _train_rllib(args, argv, env_kwargs)
    from .rl.training import train

    result = train(
        args.algo, args.env, args.timesteps, args.seed, args.out,
        config=args.config, resume=args.resume, n_envs=args.n_envs,
        env_kwargs=env_kwargs, hyperparams=parse_key_values(args.hyperparams, "--hyperparams"),
        checkpoint_freq=args.checkpoint_freq, eval_freq=args.eval_freq,
        tensorboard=not args.no_tensorboard, progress_bar=args.progress_bar,
        overwrite=args.overwrite, n_threads=args.threads, verbose=args.verbose,
        command=["auv-coord", *(sys.argv[1:] if argv is None else argv)],
    )
    line = (f"{args.algo} on {args.env}: {result.num_timesteps} steps in "
            f"{result.wall_time_s:.1f} s -> {result.model_path}")
    if result.eval is not None:
        ev = result.eval
        # the IAE of an episode that ended early covers only what was flown: say so
        ended = "not terminated" if ev["termination_reason"] is None \
            else f"TERMINATED: {ev['termination_reason']}"
        line += (f"; paper episode flown {ev['duration']:.1f} s ({ended}), depth IAE "
                 f"{ev['depth_iae']:.1f} m s, max |rudder| {ev['max_abs_rudder_deg']:.2f} deg")
    print(line)
    return 0


def _train_rllib(args: argparse.Namespace, argv: Sequence[str] | None, env_kwargs: dict) -> int:
    unsupported = [flag for flag, value in (("--resume", args.resume), ("--eval-freq",
                   args.eval_freq)) if value]
    if unsupported:
        raise ValueError(f"--engine rllib: {', '.join(unsupported)} not supported")
    from .rl.config import parse_key_values
    from .rl.rllib.training import train_rllib

    result = train_rllib(
        args.algo, args.env, args.timesteps, args.seed, args.out, config=args.config,
        n_envs=args.n_envs, num_env_runners=args.num_env_runners, address=args.address,
        env_kwargs=env_kwargs, hyperparams=parse_key_values(args.hyperparams, "--hyperparams"),
        checkpoint_freq=args.checkpoint_freq, tensorboard=not args.no_tensorboard,
        overwrite=args.overwrite, command=["auv-coord", *(sys.argv[1:] if argv is None else argv)],
        progress=(lambda line: print(line, file=sys.stderr)) if args.verbose else None,
    )
    print(f"rllib {args.algo} on {args.env}: {result.num_env_steps} env steps "
          f"({result.num_agent_steps} agent steps) in {result.iterations} iterations, "
          f"{result.wall_time_s:.1f} s -> {result.checkpoint}")
    return 0


def _float_list(text: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated numbers, got {text!r}") from None


def _depth_range(text: str) -> tuple[float, float] | None:
    if text.strip() == "scenario":
        return None
    values = _float_list(text)
    if len(values) != 2 or not 0.0 <= values[0] < values[1]:
        raise argparse.ArgumentTypeError(
            f"expected LOW,HIGH in m with 0 <= LOW < HIGH, or 'scenario'; got {text!r}")
    return values[0], values[1]


def _add_benchmark_parsers(sub: argparse._SubParsersAction) -> None:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--policies", default="scripted",
                        help="comma-separated: smc, asmc (paper gains, sgn), smc-bl, asmc-bl "
                        "(boundary layer phi = k dt), pid, 'scripted' (all of these), "
                        "ppo:PATH, sac:PATH (a trained run directory or model zip, or a "
                        "shipped model by name: ppo:ppo_paper, ppo:ppo_paper_faults), "
                        "rllib:DIR (an RLlib run or checkpoint directory) (default: scripted)")
    common.add_argument("--scenarios", default="paper",
                        help="comma-separated shipped scenario names (configs/scenarios/: "
                        "paper, paper_uncertain, paper_faults, chain5, chain5_faults, "
                        "random_tree10_faults, cycles20_faults, ...) or scenario files "
                        "(default paper)")
    common.add_argument("--initial-depth-range", type=_depth_range, default=(5.0, 15.0),
                        metavar="LOW,HIGH|scenario",
                        help="every episode draws each vehicle's initial depth uniformly "
                        "from [LOW, HIGH] m, from its seed; 'scenario' keeps each "
                        "scenario's own initial condition (e.g. the paper's 10/12/8 m) "
                        "(default 5,15)")
    common.add_argument("--episodes", type=_positive_int, default=10, metavar="K",
                        help="episodes per scenario (and condition) (default 10)")
    common.add_argument("--seed", type=_nonnegative_int, default=0, metavar="S",
                        help="master seed; episode e of scenario s has seed f(S, s, e), "
                        "which fixes its initial depths and, in either mode, every fault draw "
                        "(each episode has its own generator) (default 0)")
    common.add_argument("--out", required=True, help="output directory")
    common.add_argument("--duration", type=_positive_float, default=None,
                        help="episode length in seconds for every scenario (default: each "
                        "scenario's, 300 s for the paper)")
    common.add_argument("--no-batch", action="store_true",
                        help="one world per episode (each exactly parallel_env(...)"
                        ".reset(seed=seed)) instead of K worlds at once")
    common.add_argument("--workers", type=_positive_int, default=1, metavar="W",
                        help="without --ray: run the units of work (a group of policies on "
                        "one scenario or condition) in W processes of this machine (the "
                        "same rows; default 1)")
    common.add_argument("--no-group", action="store_true",
                        help="one core per policy and scenario, instead of flying the "
                        "policies that share a scenario's config (the scripted ones) as "
                        "the worlds of one core (the same episodes and rows; slower)")
    common.add_argument("--quiet", action="store_true", help="print nothing but errors")
    common.add_argument("--threads", type=_positive_int, default=1,
                        help="torch threads of the learned policies (default 1: their "
                        "networks are small, and a thread pool only competes with the "
                        "simulation for the cores)")
    common.add_argument("--overwrite", action="store_true",
                        help="replace the results of an earlier run in --out (default: refuse)")
    common.add_argument("--ray", nargs="?", const="local", default=None, metavar="ADDRESS",
                        help="run the episodes as Ray tasks, one per group of policies and "
                        "scenario (and condition; see --no-group): without ADDRESS on a "
                        "local Ray instance, 'auto' or HOST:PORT on a running cluster (needs "
                        "the distributed extra); the CSV is the local run's, row for row "
                        "(docs/distributed.md)")
    bm = sub.add_parser(
        "benchmark", parents=[common],
        help="every policy on the same seeded episodes of every scenario: results.csv, "
        "summary.md, figures",
        description="Fly every policy on the same K seeded episodes of every scenario and write "
        "results.csv (one row per policy, scenario and episode), summary.md / summary.json "
        "(mean and 95 percent interval per metric: Student-t, Wilson for the 0/1 columns), "
        "depth_<scenario>.png and "
        "bar_<metric>.png. See docs/benchmark.md.",
    )
    bm.add_argument("--plot-episodes", type=_nonnegative_int, default=1, metavar="E",
                    help="episodes drawn in the depth figures (default 1)")
    rb = sub.add_parser(
        "robustness", parents=[common],
        help="sweep packet loss, delay and switching topologies: depth IAE, its ratio to the "
        "fault-free episode and success rate in robustness.csv, robustness.md, figures",
        description="Fly every policy under communication faults (follower links; the leader "
        "link stays ideal): packet loss, delay, Markov link failures and a topology schedule, K "
        "episodes per level with the same initial depths at every level. Writes "
        "robustness.csv, robustness_summary.csv, robustness.md and robustness_<sweep>_"
        "<scenario>.png (depth IAE and success rate). See docs/robustness.md.",
    )
    rb.add_argument("--loss", type=_float_list, default=None, metavar="P,P,...",
                    help="packet-loss probabilities (default 0,0.1,0.2,0.3,0.4,0.5)")
    rb.add_argument("--delay", type=_float_list, default=None, metavar="S,S,...",
                    help="delays in seconds, rounded to control steps (default 0,0.5,1,1.5,2)")
    rb.add_argument("--availability", type=_float_list, default=None, metavar="A,A,...",
                    help="long-run link availability of the Markov link failures, mean outage "
                    "2 s (default 1,0.9,0.7,0.5)")
    rb.add_argument("--no-schedule", action="store_true",
                    help="leave out the two deterministic topology conditions (the switching "
                    "schedule chain/star during the descent, and the isolation of vehicle 2)")


def _benchmark(args: argparse.Namespace, argv: Sequence[str] | None) -> int:
    import shlex
    from pathlib import Path

    from .experiments.benchmark import (
        LEARNED_PREFIXES,
        format_summary,
        run_benchmark,
        split_names,
    )

    command = shlex.join(["auv-coord", *(sys.argv[1:] if argv is None else argv)])
    log = None if args.quiet else (lambda line: print(line, file=sys.stderr))
    # the overwrite guard, as train's: an earlier run's results are not replaced silently
    marker = Path(args.out) / ("results.csv" if args.command == "benchmark"
                               else "robustness.csv")
    if marker.exists() and not args.overwrite:
        print(f"auv-coord {args.command}: error: {str(marker)!r} exists; pass --overwrite or "
              "another --out", file=sys.stderr)
        return 2
    if any(str(name).split(":", 1)[0] in LEARNED_PREFIXES
           for name in split_names(args.policies)):
        try:
            import torch
        except ImportError:
            pass  # resolving the policy reports the missing extra
        else:
            torch.set_num_threads(args.threads)
    try:
        if args.command == "benchmark":
            result = run_benchmark(
                args.policies, args.scenarios, args.episodes, args.seed, args.out,
                duration=args.duration, initial_depth_range=args.initial_depth_range,
                batch=not args.no_batch, group=not args.no_group,
                plot_episodes=args.plot_episodes, progress=log, command=command, ray=args.ray,
                workers=args.workers,
            )
            text, files = format_summary(result), result.files
        else:
            from .experiments import robustness as rb

            sweep = rb.run_robustness(
                args.policies, args.scenarios, args.episodes, args.seed, args.out,
                duration=args.duration, initial_depth_range=args.initial_depth_range,
                batch=not args.no_batch, group=not args.no_group, progress=log,
                command=command, loss_levels=rb.LOSS_LEVELS if args.loss is None else args.loss,
                delay_levels_s=rb.DELAY_LEVELS_S if args.delay is None else args.delay,
                availability=rb.LINK_AVAILABILITY if args.availability is None
                else args.availability,
                schedule=not args.no_schedule, ray=args.ray, workers=args.workers,
            )
            text, files = rb.format_robustness(sweep), sweep.files
    except (ValueError, TypeError, FileNotFoundError, ImportError, ConnectionError) as exc:
        print(f"auv-coord {args.command}: error: {exc}", file=sys.stderr)
        return 2
    if not args.quiet:
        print(text)
        print(f"wrote {len(files)} files to {args.out}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; the exit status (0 ok, 2 bad input)."""
    return _run_command(build_parser().parse_args(argv), argv)


#: The commands that have written and closed every output file when they return.
_QUICK_EXIT = ("reproduce", "benchmark", "robustness", "simulate")


def run() -> NoReturn:
    """The program's entry (``auv-coord``, ``python -m auv_coord_env``): :func:`main`,
    then exit.

    After a command of :data:`_QUICK_EXIT` the process ends without the interpreter's
    teardown (the atexit handlers run first; the streams are flushed): with numba's
    kernels and matplotlib loaded, deallocating every module and object takes 0.5-1 s
    and writes nothing (mypy ends its runs the same way).  The other commands (``train``:
    TensorBoard and checkpoint writers) exit normally."""
    argv = sys.argv[1:]
    args = build_parser().parse_args(argv)
    code = _run_command(args, argv)
    if args.command in _QUICK_EXIT:
        atexit._run_exitfuncs()  # what a normal exit runs first (pools, logging, Ray)
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


def _run_command(args: argparse.Namespace, argv: Sequence[str] | None) -> int:
    if args.command in ("benchmark", "robustness"):
        return _benchmark(args, argv)  # reports its own errors
    try:
        if args.command == "reproduce":
            from .experiments.reproduce import reproduce

            reproduce(args.out, duration=args.duration, dt=args.dt, quiet=args.quiet)
            return 0
        if args.command == "train":
            return _train(args, argv)
        if args.command == "simulate":
            return _simulate(args)
    except (ValueError, TypeError, OSError, ImportError) as exc:
        # bad input (a scenario key, a path, a missing extra): one line, not a traceback
        print(f"auv-coord {args.command}: error: {exc}", file=sys.stderr)
        return 2
    raise AssertionError(f"unhandled command {args.command}")  # argparse guarantees


if __name__ == "__main__":
    run()
