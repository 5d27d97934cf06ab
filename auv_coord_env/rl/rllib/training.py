"""Train PPO with RLlib on the multi-agent env (``auv-coord train --engine rllib``).

:func:`train_rllib` resolves the hyperparameters (:func:`~.config.resolve_rllib_config`),
connects to Ray (:func:`~auv_coord_env.distributed.ray_session`: a local instance, or
the cluster at ``address``), builds the algorithm (:func:`build_algorithm`), trains until
``n_timesteps`` env steps are sampled, and writes the run directory with the
conventions of the SB3 runs::

    OUT/
      config.yaml                    the resolved RLlibTrainConfig (written first)
      run.yaml                       engine, seed, versions, wall time, steps, iterations,
                                     where the env runners ran (node ids), command
      checkpoint/                    the final RLlib checkpoint (Algorithm.save_to_path)
      checkpoints/steps_<N>/         periodic RLlib checkpoints
      progress.jsonl                 RLlib's metrics, one JSON line per iteration
      tb/RLlibPPO_1/                 TensorBoard scalars (the same metrics)

The env: :class:`~.env.FleetEnvRunner` steps ``n_envs`` worlds per env runner in one
:class:`~auv_coord_env.envs.FleetCore` (``num_env_runners`` Ray actors; 0 samples in the
driver).  Modules: :class:`~.module.FleetPPOTorchModule`, one shared by all agents
(``policies: shared``, module id ``"shared"``) or one per agent class (``by_class``:
``"leader_aware"`` and ``"follower"``, :func:`~.env.agent_classes`); with
``central_critic`` the critic sees the world's global state.

Seeding: ``config.debugging(seed=seed)``: RLlib seeds torch and numpy in every process
and gives env runner i the env seed ``seed + i`` (its worlds' one generator).  Resuming
a run is not supported yet.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any

import yaml

from ._api import EnvConfig, FleetCore
from .config import RLlibTrainConfig, resolve_rllib_config

__all__ = [
    "CHECKPOINT_DIR",
    "CONFIG_FILE",
    "PROGRESS_FILE",
    "RUN_FILE",
    "AgentClassMapping",
    "RLlibTrainResult",
    "build_algorithm",
    "build_ppo_config",
    "env_runner_nodes",
    "env_runner_sampling",
    "module_ids",
    "train_rllib",
]

CONFIG_FILE = "config.yaml"
RUN_FILE = "run.yaml"
CHECKPOINT_DIR = "checkpoint"
CHECKPOINTS_DIR = "checkpoints"
PROGRESS_FILE = "progress.jsonl"
_PACKAGES = ("numpy", "torch", "ray", "gymnasium", "pettingzoo", "auv-coord-env")


@dataclass
class RLlibTrainResult:
    """What :func:`train_rllib` did: ``out``, ``checkpoint`` (the final checkpoint
    directory), ``num_env_steps``, ``num_agent_steps``, ``iterations``, ``wall_time_s``,
    ``config``, ``env_runner_nodes`` (node id per remote env runner),
    ``env_runner_sampling`` (how each sampling env runner sampled its last batch:
    ``"arrays"``, FleetEnvRunner's array path, or ``"rllib"``, RLlib's loop)."""

    out: Path
    checkpoint: Path
    num_env_steps: int
    num_agent_steps: int
    iterations: int
    wall_time_s: float
    config: RLlibTrainConfig
    env_runner_nodes: list[str]
    env_runner_sampling: list[str] = field(default_factory=list)


class AgentClassMapping:
    """RLlib's ``policy_mapping_fn`` of ``policies: by_class``: agent id -> its class
    (a picklable callable; the classes of the nominal graph, :func:`~.env.agent_classes`)."""

    def __init__(self, classes: Mapping[str, str]) -> None:
        self.classes = dict(classes)

    def __call__(self, agent_id: str, episode: Any = None, **kwargs: Any) -> str:
        return self.classes[agent_id]


def _shared(agent_id: str, episode: Any = None, **kwargs: Any) -> str:
    return "shared"


def module_ids(cfg: RLlibTrainConfig) -> tuple[list[str], Callable[..., str]]:
    """(module ids, policy_mapping_fn) of ``cfg.policies``."""
    if cfg.policies == "shared":
        return ["shared"], _shared
    from .env import AGENT_CLASSES, agent_classes

    classes = agent_classes(EnvConfig.from_kwargs(**cfg.env_kwargs))
    ids = [c for c in AGENT_CLASSES if c in classes.values()]
    return ids, AgentClassMapping(classes)


def _model_config(cfg: RLlibTrainConfig) -> dict[str, Any]:
    from .module import observation_scales, state_scales

    env_cfg = EnvConfig.from_kwargs(**cfg.env_kwargs)
    core = FleetCore(env_cfg, 1)
    mc = dict(cfg.model)
    mc["obs_scale"] = observation_scales(core.layout)
    if cfg.central_critic:
        mc["state_scale"] = state_scales(core.n_vehicles, env_cfg.message_dim,
                                         env_cfg.duration)
    return mc


def build_ppo_config(cfg: RLlibTrainConfig, seed: int, *,
                     env_runner_resources: Mapping[str, float] | None = None) -> Any:
    """The ``PPOConfig`` of a resolved config (new API stack).

    ``env_runner_resources``: Ray custom resources each env runner needs (e.g.
    ``{"worker_node": 1}`` to place them on the nodes that offer it).
    """
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    from .env import AUVCoordMultiAgentEnv, FleetEnvRunner
    from .module import FleetPPOTorchModule

    ids, mapping = module_ids(cfg)
    mc = _model_config(cfg)
    env_config = {**cfg.env_kwargs, "global_state": cfg.central_critic}
    runners: dict[str, Any] = {
        "env_runner_cls": FleetEnvRunner,
        "num_env_runners": cfg.num_env_runners,
        "num_envs_per_env_runner": cfg.n_envs,
        "rollout_fragment_length": cfg.rollout_fragment_length,
        "num_cpus_per_env_runner": 1,
    }
    if env_runner_resources:
        runners["custom_resources_per_env_runner"] = dict(env_runner_resources)
    return (
        PPOConfig()
        # the env clips actions to its Box(-1, 1) itself: RLlib's unsquash would be the
        # identity (and costs a tree walk per agent and step)
        .environment(env=AUVCoordMultiAgentEnv, env_config=env_config,
                     normalize_actions=False, clip_actions=False)
        .framework("torch")
        .env_runners(**runners)
        .multi_agent(policies=set(ids), policy_mapping_fn=mapping,
                     policies_to_train=list(ids))
        .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs={
            mid: RLModuleSpec(module_class=FleetPPOTorchModule, model_config=dict(mc))
            for mid in ids}))
        .training(**cfg.training_kwargs())
        .debugging(seed=int(seed), log_level="WARN")
    )


def build_algorithm(cfg: RLlibTrainConfig, seed: int, **kwargs: Any) -> Any:
    """The RLlib ``Algorithm`` of :func:`build_ppo_config` (Ray must be initialised)."""
    return build_ppo_config(cfg, seed, **kwargs).build_algo()


def env_runner_sampling(algo: Any) -> list[str]:
    """``last_sampling`` of every env runner that samples (the remote ones, else the
    local one): ``"arrays"`` or ``"rllib"`` (:class:`~.env.FleetEnvRunner`)."""
    group = algo.env_runner_group
    remote = group.num_remote_env_runners() > 0
    return [str(s) for s in group.foreach_env_runner(
        lambda runner: getattr(runner, "last_sampling", None), local_env_runner=not remote)]


def env_runner_nodes(algo: Any) -> list[str]:
    """The Ray node id of every remote env runner of ``algo`` (in runner order)."""
    import ray

    return list(algo.env_runner_group.foreach_env_runner(
        lambda runner: ray.get_runtime_context().get_node_id(), local_env_runner=False))


def package_versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def _write_yaml(path: Path, data: Any) -> None:
    with path.open("w") as fh:
        yaml.safe_dump(data, fh, sort_keys=False)


def _scalars(result: Mapping[str, Any], prefix: str = "") -> dict[str, float]:
    """The numeric leaves of an RLlib result dict, as ``"a/b/c": float``."""
    out: dict[str, float] = {}
    for key, value in result.items():
        if not prefix and key == "config":  # the algorithm config, not a metric
            continue
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(_scalars(value, name + "/"))
        elif isinstance(value, bool):
            continue
        elif isinstance(value, (int, float)) or hasattr(value, "item"):
            try:
                f = float(value)
            except (TypeError, ValueError):
                continue
            out[name] = f
    return out


def _steps(result: Mapping[str, Any], key: str) -> int:
    runners = result.get("env_runners", {})
    v = runners.get(key, result.get(key, 0))
    if isinstance(v, Mapping):  # per-agent counts
        v = sum(float(x) for x in v.values())
    return int(float(v))


def train_rllib(
    algo: str,
    env: str,
    timesteps: int | None = None,
    seed: int = 0,
    out: str | os.PathLike | None = None,
    *,
    config: str | os.PathLike | Mapping[str, Any] | None = None,
    n_envs: int | None = None,
    num_env_runners: int | None = None,
    address: str | None = None,
    num_cpus: int | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
    hyperparams: Mapping[str, Any] | None = None,
    checkpoint_freq: int | None = None,
    tensorboard: bool = True,
    overwrite: bool = False,
    command: Sequence[str] | None = None,
    progress: Callable[[str], None] | None = None,
) -> RLlibTrainResult:
    """Train with RLlib and write the run directory ``out`` (see the module docstring).

    Parameters
    ----------
    algo, env
        ``"ppo"``, ``"auv_coord_v0"``.
    timesteps
        Env steps to sample (default: the config's ``n_timesteps``); training stops
        after the first iteration that reaches them.
    seed
        RLlib's seed (torch, numpy, env runner i's worlds: ``seed + i``).
    out
        Run directory (required).
    config, n_envs, num_env_runners, env_kwargs, hyperparams
        As :func:`~.config.resolve_rllib_config`.
    address
        Ray: None or ``"local"`` starts a local instance of ``num_cpus`` CPUs (default
        ``num_env_runners + 1``); ``"auto"`` / ``"HOST:PORT"`` joins a cluster.
    checkpoint_freq
        Env steps between checkpoints (default: a tenth of the run); the final
        checkpoint is always written.
    tensorboard
        Also write ``tb/`` (needs the ``tensorboard`` package; skipped without it).
    overwrite
        Replace an existing run in ``out``.
    command
        The command line, recorded in ``run.yaml``.
    progress
        Called with one line per iteration.
    """
    if out is None:
        raise ValueError("out: give the run directory")
    cfg = resolve_rllib_config(algo, env, config=config, timesteps=timesteps, n_envs=n_envs,
                               num_env_runners=num_env_runners, env_kwargs=env_kwargs,
                               hyperparams=hyperparams)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed: expected an integer >= 0, got {seed!r}")
    outp = Path(out)
    if (outp / CHECKPOINT_DIR).exists() and not overwrite:
        raise FileExistsError(f"out: {str(outp)!r} already holds a run ({CHECKPOINT_DIR}/); "
                              "pass overwrite=True (--overwrite) or another directory")
    outp.mkdir(parents=True, exist_ok=True)
    for stale in (CHECKPOINT_DIR, CHECKPOINTS_DIR, "tb"):
        if (outp / stale).exists():
            shutil.rmtree(outp / stale)
    (outp / PROGRESS_FILE).unlink(missing_ok=True)
    _write_yaml(outp / CONFIG_FILE, cfg.to_dict())
    every = checkpoint_freq if checkpoint_freq is not None else max(cfg.n_timesteps // 10, 1)
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise ValueError(f"checkpoint_freq: expected an integer >= 1, got {checkpoint_freq!r}")

    from ...distributed import ray_session

    writer = _tb_writer(outp) if tensorboard else None
    started = datetime.now(timezone.utc)
    cpus = num_cpus if num_cpus is not None else cfg.num_env_runners + 1
    with ray_session(address, num_cpus=cpus):
        t0 = time.perf_counter()
        algorithm = build_algorithm(cfg, seed)
        try:
            nodes = env_runner_nodes(algorithm)
            env_steps = agent_steps = iterations = 0
            next_ckpt = every
            with (outp / PROGRESS_FILE).open("w") as log:
                while env_steps < cfg.n_timesteps:
                    result = algorithm.train()
                    iterations += 1
                    env_steps = _steps(result, "num_env_steps_sampled_lifetime")
                    agent_steps = _steps(result, "num_agent_steps_sampled_lifetime")
                    scalars = _scalars(result)
                    scalars.update(iteration=iterations, env_steps=env_steps,
                                   agent_steps=agent_steps,
                                   wall_time_s=time.perf_counter() - t0)
                    log.write(json.dumps(scalars, sort_keys=True) + "\n")
                    log.flush()
                    if writer is not None:
                        for k, v in scalars.items():
                            writer.add_scalar(k, v, env_steps)
                    if progress is not None:
                        ret = result.get("env_runners", {}).get("episode_return_mean")
                        progress(f"iteration {iterations}: {env_steps} env steps, "
                                 f"episode return mean {ret}")
                    if env_steps >= next_ckpt and env_steps < cfg.n_timesteps:
                        algorithm.save_to_path(
                            str((outp / CHECKPOINTS_DIR / f"steps_{env_steps}").resolve()))
                        next_ckpt = env_steps + every
            sampling = env_runner_sampling(algorithm)
            checkpoint = (outp / CHECKPOINT_DIR).resolve()
            algorithm.save_to_path(str(checkpoint))
            wall = time.perf_counter() - t0
        finally:
            algorithm.stop()
            if writer is not None:
                writer.close()
    run = {
        "engine": "rllib", "algo": algo, "env": env, "seed": seed,
        "num_env_steps": env_steps, "num_agent_steps": agent_steps, "iterations": iterations,
        "wall_time_s": round(wall, 3), "started_utc": started.isoformat(timespec="seconds"),
        "address": address or "local", "num_env_runners": cfg.num_env_runners,
        "worlds_per_env_runner": cfg.n_envs, "env_runner_nodes": nodes,
        "env_runner_sampling": sampling, "cpu_count": os.cpu_count(),
        "versions": package_versions(),
        "command": list(command) if command is not None else None,
    }
    _write_yaml(outp / RUN_FILE, run)
    return RLlibTrainResult(out=outp, checkpoint=checkpoint, num_env_steps=env_steps,
                            num_agent_steps=agent_steps, iterations=iterations,
                            wall_time_s=round(wall, 3), config=cfg, env_runner_nodes=nodes,
                            env_runner_sampling=sampling)


def _tb_writer(out: Path) -> Any:
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:  # tensorboard is not installed: metrics are in progress.jsonl
        return None
    return SummaryWriter(str(out / "tb" / "RLlibPPO_1"))
