"""Train PPO / SAC on the AUV-fleet envs with stable-baselines3.

:func:`train` (also ``auv-coord train``) resolves the hyperparameters
(:func:`~.config.resolve_config`), builds the vectorised env, trains, and writes::

    OUT/
      config.yaml                      the resolved TrainConfig (written first)
      model.zip                        the final model
      vecnormalize.pkl                 VecNormalize statistics (if normalize)
      run.yaml                         seed, segment_seed, package versions, wall time,
                                       timesteps, command
      eval.yaml                        paper-scenario metrics of the final model (auv_coord_v0)
      checkpoints/model_<N>_steps.zip  periodic checkpoints, with
      checkpoints/model_vecnormalize_<N>_steps.pkl and model_<N>_steps.yaml (seed,
                                       segment_seed, versions, wall time so far, config)
      tb/<ALGO>_1/                     TensorBoard logs

Env ids: the Gymnasium ids (``DummyVecEnv`` of ``n_envs`` copies) or
``auv_coord_v0``, the multi-agent env with one policy shared by all agents
(:class:`~.vec_env.SharedPolicyVecEnv`: ``n_envs`` worlds x N agents).

Crash safety: every file is written to a temporary file in its folder and renamed
(:func:`auv_coord_env.files.atomic_write`), a checkpoint's yaml last; a run killed
(even with SIGKILL) resumes with ``resume=OUT`` (``--resume OUT``) from its newest
complete checkpoint and reaches the requested total.

Seeding: a fresh run seeds everything (torch, the algorithm, the env's generator) with
``seed``.  A resumed run is a new *segment* seeded with :func:`segment_seed` of ``seed``
and the checkpoint's step count, so that it does not replay the random streams (initial
states, fault draws, action noise) of the run's start; both seeds are in ``run.yaml``.

torch and stable-baselines3 are imported inside the functions.
"""

from __future__ import annotations

import os
import pickle
import platform
import sys
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..envs.config import OBSERVATION_KEYS
from ..files import atomic_write
from .config import ALGOS, TrainConfig, resolve_config
from .policy import (
    CHECKPOINT_PATTERN,
    CONFIG_FILE,
    MODEL_FILE,
    RUN_FILE,
    VECNORMALIZE_FILE,
    find_run_files,
)

__all__ = ["TrainResult", "latest_checkpoint", "make_env", "package_versions", "segment_seed",
           "train"]

EVAL_FILE = "eval.yaml"
REPLAY_BUFFER_FILE = "replay_buffer.pkl"
CHECKPOINT_DIR = "checkpoints"
CHECKPOINT_PREFIX = "model"
TENSORBOARD_DIR = "tb"
# derived seeds stay below 2**31: SB3 seeds sub-env k with seed + k and np.random.seed
# takes at most 2**32 - 1
_SEED_BOUND = 2**31
_PACKAGES = ("numpy", "torch", "stable-baselines3", "gymnasium", "pettingzoo", "auv-coord-env")


@dataclass(frozen=True)
class TrainResult:
    """What :func:`train` wrote: the run directory, the model, timesteps, wall time [s]."""

    out: Path
    model_path: Path
    num_timesteps: int
    wall_time_s: float
    config: TrainConfig
    eval: dict[str, Any] | None = None


def package_versions() -> dict[str, str]:
    """Versions of python and of the packages a trained model depends on."""
    out = {"python": platform.python_version()}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def segment_seed(seed: int, timesteps_done: int) -> int:
    """The seed of a training segment that starts after ``timesteps_done`` steps.

    ``0`` steps (a fresh run) gives ``seed`` itself, so fresh runs keep their streams.
    Otherwise a value in [0, 2**31) drawn from ``SeedSequence([seed, timesteps_done])``:
    reproducible, and unrelated to ``seed`` and to the segments that start elsewhere.
    SB3 checkpoints hold no RNG states, so a resumed run cannot continue the original
    streams; this keeps it from replaying their start instead.
    """
    for name, value in (("seed", seed), ("timesteps_done", timesteps_done)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
            raise ValueError(f"{name}: expected an integer >= 0, got {value!r}")
    if timesteps_done == 0:
        return int(seed)
    state = np.random.SeedSequence([int(seed), int(timesteps_done)]).generate_state(1, np.uint32)
    return int(state[0]) % _SEED_BOUND


def _checkpoint_timesteps(model_path: Path) -> int:
    """``num_timesteps`` stored in an SB3 model zip (read before the env is built)."""
    from stable_baselines3.common.save_util import load_from_zip_file

    data, _, _ = load_from_zip_file(model_path, load_data=True, device="cpu")
    if not data or "num_timesteps" not in data:
        raise ValueError(f"resume: {str(model_path)!r} has no num_timesteps; not an SB3 model?")
    return int(data["num_timesteps"])


def _write_yaml(path: Path, data: Mapping[str, Any]) -> None:
    with atomic_write(path) as fh:
        yaml.safe_dump(dict(data), fh, sort_keys=False)


def _save_model(model: Any, path: Path) -> None:
    """``model.save`` to a temporary file, then renamed: a kill never leaves a torn zip."""
    with atomic_write(path, "wb") as fh:
        model.save(fh)


def _save_vecnormalize(venv: Any, path: Path) -> None:
    """``VecNormalize.save`` (a pickle of the wrapper) written atomically."""
    with atomic_write(path, "wb") as fh:
        pickle.dump(venv, fh)


def _save_replay_buffer(model: Any, path: Path) -> None:
    with atomic_write(path, "wb") as fh:
        model.save_replay_buffer(fh)


def latest_checkpoint(run_dir: str | Path) -> Path | None:
    """The newest *complete* checkpoint zip in ``run_dir/checkpoints`` (None: none).

    Complete: its ``<prefix>_<N>_steps.yaml`` exists.  Every checkpoint file is written
    atomically and the yaml last, so a run killed while saving leaves at worst an
    older complete checkpoint and no torn file.
    """
    folder = Path(run_dir) / CHECKPOINT_DIR
    best: tuple[int, Path] | None = None
    for p in folder.glob(f"{CHECKPOINT_PREFIX}_*_steps.zip"):
        m = CHECKPOINT_PATTERN.match(p.name)
        if m is None or m["prefix"] != CHECKPOINT_PREFIX or not p.with_suffix(".yaml").is_file():
            continue
        steps = int(m["steps"])
        if best is None or steps > best[0]:
            best = (steps, p)
    return None if best is None else best[1]


def _resume_source(resume: str | Path) -> Path:
    """A checkpoint zip, or a run directory: its ``model.zip`` if the run finished, else
    (a run that was killed) its newest complete checkpoint."""
    p = Path(resume)
    if p.is_dir() and not (p / MODEL_FILE).is_file():
        ckpt = latest_checkpoint(p)
        if ckpt is None:
            raise FileNotFoundError(
                f"resume: {str(p)!r} has neither {MODEL_FILE} nor a complete checkpoint in "
                f"{CHECKPOINT_DIR}/")
        return ckpt
    return p


def _progress_bar_default() -> bool:
    """On when tqdm and rich are installed, stderr is a terminal and not under CI."""
    if os.environ.get("CI", "").strip().lower() in ("1", "true", "yes"):
        return False
    if not sys.stderr.isatty():
        return False
    try:
        import rich  # noqa: F401
        import tqdm  # noqa: F401
    except ImportError:
        return False
    return True


def make_env(cfg: TrainConfig, seed: int | None = None):
    """The (un-normalised) SB3 VecEnv of ``cfg``: SharedPolicyVecEnv or DummyVecEnv+Monitor."""
    from stable_baselines3.common.vec_env import VecMonitor

    if cfg.multi_agent:
        from .vec_env import SharedPolicyVecEnv

        venv = SharedPolicyVecEnv(cfg.n_envs, **cfg.env_kwargs)
        if seed is not None:
            venv.seed(seed)
        return VecMonitor(venv)
    from stable_baselines3.common.env_util import make_vec_env

    import auv_coord_env  # noqa: F401  (registers the Gymnasium ids)

    return make_vec_env(cfg.env, n_envs=cfg.n_envs, seed=seed, env_kwargs=dict(cfg.env_kwargs))


def _replay_buffer_path(model_path: Path) -> Path:
    """``<prefix>_replay_buffer_<N>_steps.pkl`` beside a checkpoint, else ``replay_buffer.pkl``."""
    m = CHECKPOINT_PATTERN.match(model_path.name)
    if m:
        return model_path.with_name(f"{m['prefix']}_replay_buffer_{m['steps']}_steps.pkl")
    return model_path.with_name(REPLAY_BUFFER_FILE)


def _checkpoint_callback(save_freq_steps: int, out: Path, meta: dict[str, Any],
                         t_start: float, save_replay_buffer: bool, n_envs: int):
    from stable_baselines3.common.callbacks import CheckpointCallback

    class _Checkpoint(CheckpointCallback):
        """SB3's CheckpointCallback (the same files) with every file written atomically
        and ``<prefix>_<N>_steps.yaml`` last: its presence marks a complete checkpoint
        (:func:`latest_checkpoint`)."""

        def _on_step(self) -> bool:
            if self.n_calls % self.save_freq != 0:
                return True
            _save_model(self.model, Path(self._checkpoint_path(extension="zip")))
            if (self.save_replay_buffer and hasattr(self.model, "replay_buffer")
                    and self.model.replay_buffer is not None):
                _save_replay_buffer(self.model, Path(
                    self._checkpoint_path("replay_buffer_", extension="pkl")))
            vn = self.model.get_vec_normalize_env()
            if self.save_vecnormalize and vn is not None:
                _save_vecnormalize(vn, Path(self._checkpoint_path("vecnormalize_",
                                                                  extension="pkl")))
            _write_yaml(Path(self._checkpoint_path(extension="yaml")), {
                **meta, "num_timesteps": int(self.num_timesteps),
                "wall_time_s": round(meta["wall_time_before_s"]
                                     + time.perf_counter() - t_start, 3),
            })
            return True

    return _Checkpoint(
        save_freq=max(save_freq_steps // n_envs, 1), save_path=str(out / CHECKPOINT_DIR),
        name_prefix=CHECKPOINT_PREFIX, save_replay_buffer=save_replay_buffer,
        save_vecnormalize=True,
    )


def _paper_eval_callback(eval_freq: int, env_kwargs: Mapping[str, Any], n_envs: int):
    from stable_baselines3.common.callbacks import BaseCallback

    from .evaluate import paper_metrics

    class _PaperEval(BaseCallback):
        """Every ``eval_freq`` steps: deterministic paper-scenario rollout, logged as
        ``eval/depth_iae``, ``eval/max_abs_rudder_deg`` and ``eval/duration_s`` (the IAE
        of an episode that terminated early covers only its ``duration``)."""

        def __init__(self) -> None:
            super().__init__()
            self.every = max(eval_freq // n_envs, 1)
            self.history: list[tuple[int, float]] = []

        def _on_step(self) -> bool:
            if self.n_calls % self.every == 0:
                vn = self.model.get_vec_normalize_env()
                policy = self.model.policy

                def act(obs: Any) -> Any:  # (1, N, obs_dim) -> (1, N, 1 + M), deterministic
                    x = obs.reshape(-1, obs.shape[-1])
                    if vn is not None:
                        x = vn.normalize_obs(x)
                    a, _ = policy.predict(x, deterministic=True)
                    return a.reshape(obs.shape[:-1] + (-1,))

                m = paper_metrics(act, env_kwargs=env_kwargs)
                self.history.append((int(self.num_timesteps), m["depth_iae"]))
                self.logger.record("eval/depth_iae", m["depth_iae"])
                self.logger.record("eval/max_abs_rudder_deg", m["max_abs_rudder_deg"])
                self.logger.record("eval/duration_s", m["duration"])
                if self.verbose or self.model.verbose:
                    print(f"eval @ {self.num_timesteps}: depth IAE {m['depth_iae']:.1f} m s over "
                          f"{m['duration']:.2f} s (ended: {m['termination_reason']}), "
                          f"max |rudder| {m['max_abs_rudder_deg']:.2f} deg", flush=True)
            return True

    return _PaperEval()


def _whole_rollouts(steps: int, rollout: int) -> int:
    """``steps`` rounded up to a multiple of ``rollout`` (what SB3's learn runs)."""
    return -(-int(steps) // int(rollout)) * int(rollout)


def train(
    algo: str,
    env: str,
    timesteps: int | None = None,
    seed: int = 0,
    out: str | Path = "runs/default",
    *,
    config: str | Path | Mapping[str, Any] | None = None,
    resume: str | Path | None = None,
    n_envs: int | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
    hyperparams: Mapping[str, Any] | None = None,
    checkpoint_freq: int | None = None,
    eval_freq: int = 0,
    eval_env_kwargs: Mapping[str, Any] | None = None,
    final_eval: bool | None = None,
    tensorboard: bool = True,
    progress_bar: bool | None = None,
    save_replay_buffer: bool = False,
    overwrite: bool = False,
    n_threads: int = 1,
    device: str = "cpu",
    verbose: int = 0,
    command: Sequence[str] | None = None,
) -> TrainResult:
    """Train ``algo`` on ``env`` and save the model, its config and provenance in ``out``.

    Parameters
    ----------
    algo
        ``"ppo"`` or ``"sac"``.
    env
        A registered Gymnasium id or ``"auv_coord_v0"`` (multi-agent, parameter sharing).
    timesteps
        **Total** environment steps (over all sub-envs); default the config's
        ``n_timesteps``.  With ``resume`` training continues from the checkpoint's
        step count up to this total.
    seed
        Seeds SB3 (torch, the algorithm) and the env's generator.  With ``resume``,
        pass the original run's seed: the resumed segment is seeded with
        :func:`segment_seed` ``(seed, checkpoint steps)``, recorded as ``segment_seed``.
    out
        The run directory (created).  An existing ``model.zip`` there is an error
        unless ``overwrite`` or ``resume``.
    config
        Hyperparameter YAML (default ``configs/<algo>.yaml``) or a loaded mapping.
    resume
        A checkpoint zip or a run directory (its ``model.zip``; for a run that was
        killed before it finished, its newest complete checkpoint,
        :func:`latest_checkpoint`); its VecNormalize statistics (and the replay buffer,
        if saved) are restored.  Pass the same env, config and seed, and ``out`` may be
        the same directory: the run then continues where it was killed.
    n_envs, env_kwargs, hyperparams
        Overrides of the config section (see :func:`~.config.resolve_config`).
    checkpoint_freq
        Steps between checkpoints (default: a tenth of ``timesteps``, at least 10 000).
    eval_freq
        Steps between paper-scenario evaluations logged to TensorBoard (0: none;
        ``auv_coord_v0`` only).
    eval_env_kwargs
        The evaluation scenario (default ``{"preset": "paper"}``).
    final_eval
        Evaluate the final model on that scenario into ``eval.yaml`` (default:
        on for ``auv_coord_v0``).
    progress_bar
        None: on when tqdm and rich are installed, stderr is a TTY and CI is unset.
    n_threads
        ``torch.set_num_threads`` (1: these envs are small; leave the cores to the env).

    Returns
    -------
    TrainResult
    """
    cfg = resolve_config(algo, env, config=config, timesteps=timesteps, n_envs=n_envs,
                         env_kwargs=env_kwargs, hyperparams=hyperparams)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed: expected an integer >= 0, got {seed!r}")
    if eval_freq and not cfg.multi_agent:
        raise ValueError(f"eval_freq: the paper evaluation needs env 'auv_coord_v0', got {env!r}")
    final_eval = cfg.multi_agent if final_eval is None else bool(final_eval)
    # the paper scenario, observed as in training (a fixed n_slots, the memory)
    eval_kwargs = dict(eval_env_kwargs or {
        "preset": "paper", **{k: cfg.env_kwargs[k] for k in OBSERVATION_KEYS
                              if k in cfg.env_kwargs}})
    out = Path(out)
    if (out / MODEL_FILE).exists() and not (overwrite or resume is not None):
        raise FileExistsError(f"{str(out / MODEL_FILE)!r} exists; pass overwrite=True "
                              "(--overwrite) or another out")
    # nothing is written to ``out`` until the env, the model and the step count are
    # validated (below, before learn)

    import stable_baselines3
    import torch
    from stable_baselines3.common.vec_env import VecNormalize

    torch.set_num_threads(int(n_threads))
    algo_cls = getattr(stable_baselines3, ALGOS[algo])
    versions = package_versions()

    resumed_from, wall_before, stats_path, steps_done = None, 0.0, None, 0
    if resume is not None:
        model_path, stats_path, _ = find_run_files(_resume_source(resume))
        resumed_from = str(model_path)
        steps_done = _checkpoint_timesteps(model_path)
        run_file = model_path.with_suffix(".yaml")
        if not run_file.is_file():
            run_file = model_path.parent / RUN_FILE
        if run_file.is_file():
            with run_file.open() as fh:
                saved = yaml.safe_load(fh) or {}
            wall_before = float(saved.get("wall_time_s", 0.0))
            if saved.get("seed") is not None and saved["seed"] != seed:
                # allowed (a deliberate new branch), but the usual cause is a forgotten
                # --seed (the CLI's default is 0)
                warnings.warn(f"resume: the checkpoint's run was seeded with {saved['seed']}, "
                              f"this segment with seed={seed}; pass the original seed to "
                              "continue that run", stacklevel=2)
    # a resumed segment gets its own seed: the original one would replay the run's start
    seg_seed = segment_seed(seed, steps_done)
    venv = make_env(cfg, seg_seed)
    if cfg.normalize is not None:
        if stats_path is not None:
            venv = VecNormalize.load(str(stats_path), venv)
            venv.training = True
        else:
            venv = VecNormalize(venv, **cfg.normalize)
    elif stats_path is not None:
        raise ValueError(f"resume: {str(stats_path)!r} holds VecNormalize statistics but the "
                         "config has normalize off")

    tb = str(out / TENSORBOARD_DIR) if tensorboard else None
    if resumed_from is not None:
        model = algo_cls.load(resumed_from, env=venv, device=device, tensorboard_log=tb,
                              verbose=verbose)
        model.set_random_seed(seg_seed)
        buffer = _replay_buffer_path(Path(resumed_from))
        if hasattr(model, "load_replay_buffer") and buffer.is_file():
            model.load_replay_buffer(str(buffer))
    else:
        model = algo_cls(cfg.policy, venv, seed=seed, device=device, tensorboard_log=tb,
                         verbose=verbose, **cfg.algo_kwargs())
    if tb is None:
        # without this SB3 creates an empty /tmp/SB3-<date> folder for its default logger
        from stable_baselines3.common.logger import Logger, make_output_format

        model.set_logger(Logger(None, [make_output_format("stdout", "")] if verbose else []))
    start_steps = int(model.num_timesteps)
    remaining = cfg.n_timesteps - start_steps
    if remaining <= 0:
        raise ValueError(f"timesteps: the checkpoint is at {start_steps} steps, already >= the "
                         f"requested total {cfg.n_timesteps}")
    # SB3 collects whole rollouts (on-policy: n_steps per sub-env; off-policy: one step per
    # sub-env), so it runs past a total that is not a multiple of one; ask for what it will
    # run, so that the progress bar and the learning-rate schedule end at it
    remaining = _whole_rollouts(remaining, getattr(model, "n_steps", 1) * venv.num_envs)
    out.mkdir(parents=True, exist_ok=True)
    _write_yaml(out / CONFIG_FILE, cfg.to_dict())

    meta = {
        "algo": algo, "env": env, "seed": seed, "segment_seed": seg_seed,
        "segment_start_timesteps": start_steps, "versions": versions,
        "resumed_from": resumed_from, "wall_time_before_s": wall_before,
        "config": cfg.to_dict(),
    }
    t0 = time.perf_counter()
    freq = checkpoint_freq if checkpoint_freq is not None else max(cfg.n_timesteps // 10, 10_000)
    callbacks = [_checkpoint_callback(int(freq), out, meta, t0, save_replay_buffer,
                                      venv.num_envs)]
    if eval_freq:
        callbacks.append(_paper_eval_callback(int(eval_freq), eval_kwargs, venv.num_envs))
    started = datetime.now(timezone.utc)
    model.learn(
        total_timesteps=remaining, callback=callbacks, tb_log_name=ALGOS[algo],
        reset_num_timesteps=resume is None,
        progress_bar=_progress_bar_default() if progress_bar is None else bool(progress_bar),
    )
    wall = time.perf_counter() - t0

    model_path = out / MODEL_FILE
    _save_model(model, model_path)
    if isinstance(venv, VecNormalize):
        _save_vecnormalize(venv, out / VECNORMALIZE_FILE)
    if save_replay_buffer and hasattr(model, "save_replay_buffer"):
        _save_replay_buffer(model, _replay_buffer_path(model_path))
    run = {
        "algo": algo, "env": env, "seed": seed, "segment_seed": seg_seed,
        "segment_start_timesteps": start_steps,
        "num_timesteps": int(model.num_timesteps),
        "timesteps_this_run": int(model.num_timesteps) - start_steps,
        "wall_time_s": round(wall_before + wall, 3),
        "wall_time_this_run_s": round(wall, 3),
        "resumed_from": resumed_from,
        "started_utc": started.isoformat(timespec="seconds"),
        "n_threads": int(n_threads), "cpu_count": os.cpu_count(),
        "versions": versions,
        "command": list(command) if command is not None else None,
    }
    _write_yaml(out / RUN_FILE, run)
    venv.close()

    result_eval = None
    if final_eval:
        from .evaluate import paper_metrics
        from .policy import LearnedPolicy

        result_eval = paper_metrics(LearnedPolicy.load(out), env_kwargs=eval_kwargs)
        _write_yaml(out / EVAL_FILE, {"env_kwargs": eval_kwargs, **result_eval})
    return TrainResult(out=out, model_path=model_path, num_timesteps=int(model.num_timesteps),
                       wall_time_s=round(wall_before + wall, 3), config=cfg, eval=result_eval)
