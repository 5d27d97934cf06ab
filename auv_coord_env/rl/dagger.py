"""DAgger: a fleet policy cloned from the PID teacher over domain-randomised scenarios.

This is imitation learning, not reinforcement learning: the student (an SB3 PPO
actor-critic with the :class:`~.set_encoder.SlotSetExtractor`, saved as a normal SB3
``model.zip`` so that :class:`~.policy.LearnedPolicy` and the benchmark load it) is
regressed onto the rudder command of the cascaded PID autopilot
(:class:`baselines.pid.PIDPolicy`), which acts from the same observation the student
gets.  The reward of the env plays no part; the critic stays untrained (a PPO
fine-tune could start from it).

Per iteration ``i`` (Ross et al. 2011, DAgger):

1. draw ``configs_per_iter`` scenarios from the :class:`~.randomisation.DomainRandomisation`
   (every draw from the run's one generator);
2. fly each with ``worlds`` worlds for the scenario's episode: the action is the
   teacher's in a world with probability ``beta_i = beta_decay ** i`` (chosen per world
   and episode; iteration 0 is pure teacher), else the student's; the teacher is
   stepped on every observation either way (its integral follows the visited states);
3. keep every ``subsample``-th step's (observation, teacher action) of the worlds not
   yet terminated, append to the aggregated data set;
4. fit the student's deterministic action (the Gaussian mean) to the teacher's action
   by mean squared error on the whole aggregate (``epochs`` passes, Adam).

After the last iteration, ``polish_epochs`` more passes on the final aggregate with the
learning rate decayed geometrically to ``polish_final_lr``.  Why: a steady rudder error
of the clone is cancelled only by its integral memory, slowly, and the PID's integral
term is small (about 6e-4 of the rudder range per m s of integrated error, measured).
The earlier recipe (4 iterations x 3 scenarios, no polish) left a steady bias of +4.6e-3
of the range against the teacher on ``cycles20_faults`` (its link delay), a 0.1-0.3 m
offset at the end of the episode and 30 % success there; polish and 6 scenarios per
iteration brought the bias under 3e-4 for three seeds (``docs/training.md``).

The teacher is the PID by default (the shipped policy's); ``--teacher smooth`` takes
the gain-scheduled, message-free SMC of :mod:`baselines.smooth` instead (``teacher`` in
:class:`DaggerSettings`; ``docs/training.md``, "DAgger with the smooth teacher").  That
teacher acts on its reference filter's state, which the observation does not carry;
``--memory integral_lowpass`` gives the student a low-pass of its error as a stand-in,
and the ``features`` hook of :func:`train_dagger` the teacher's state itself (a
diagnostic: ``benchmarks/dagger_oracle.py``; "Why the clone's rudder is rough").
``--student-memory reference_filter`` makes the student recurrent: it carries a filter
(26) of its own (:mod:`.reference_memory`), driven by two more outputs (the filter's
input theta_f and bandwidth omega) that are fitted to the teacher's; before the teacher
labels a step its filter is set to the student's memory, so every label is a function
of what the student sees ("A student that carries the filter").

Run: ``python -m auv_coord_env.rl.dagger --seed 0 --out runs/dagger_s0`` (options:
``--help``).  Writes ``model.zip``, ``config.yaml`` (a :class:`~.config.TrainConfig`
whose ``env_kwargs`` are the observation keys the benchmark gives the policy) and
``dagger.json`` (settings, per-iteration losses and timings, the wall time).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..envs.config import OBSERVATION_KEYS, EnvConfig
from ..envs.core import FleetCore
from ..envs.task import OBSERVATION_MEMORIES
from .randomisation import DomainRandomisation
from .reference_memory import COMMAND_DIM, KIND, STATE_DIM, ReferenceMemory

__all__ = ["DaggerSettings", "Student", "train_dagger"]


_ROOT = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class DaggerSettings:
    """The settings of one :func:`train_dagger` run (defaults: the shipped policy's)."""

    seed: int = 0
    randomisation: str = str(_ROOT / "configs" / "dr_fleet.yaml")
    iterations: int = 5
    configs_per_iter: int = 6
    worlds: int = 32  # a step costs about the same for 2 or 32 worlds (measured)
    episode_duration: float = 160.0  # the transient, a hold, most of the schedules' ramps
    subsample: int = 20
    beta_decay: float = 0.5
    epochs: int = 4
    batch_size: int = 512
    learning_rate: float = 1e-3
    polish_epochs: int = 12  # passes after the last iteration, at a decaying rate
    polish_final_lr: float = 1e-5
    own_sizes: tuple[int, ...] = (64, 64)
    slot_sizes: tuple[int, ...] = (32, 32)
    net_arch: tuple[int, ...] = (64, 64)
    randomise: bool = True  # False: every episode is the base config on the paper graph
    #: "pid" (the cascaded PID, the shipped policy's) or "smooth" (the gain-scheduled,
    #: message-free SMC of baselines.smooth: docs/training.md, "A teacher for it")
    teacher: str = "pid"
    #: keep every step (not every subsample-th) of the first ``dense_start_s`` seconds of
    #: each episode: the transient from the initial condition is a small share of the
    #: steps but, for a smooth teacher, most of its rudder movement (0: off; tried with
    #: the smooth teacher in docs/training.md, it did not make the clone smooth)
    dense_start_s: float = 0.0
    #: "none", or "reference_filter": the student carries the reference filter (26) as
    #: its own memory, driven by two more outputs (:mod:`.reference_memory`; needs the
    #: smooth teacher, whose filter state is set to the student's memory before it labels)
    student_memory: str = "none"
    base_overrides: dict[str, Any] = field(default_factory=dict)


class Student:
    """The student: an SB3 PPO whose actor is trained by regression.

    ``extra_dim``: floats appended to each observation, read by the extractor as more
    memory floats (``SlotSetExtractor``'s ``extra_memory``): the state of the student's
    own memory (``student_memory``, :mod:`.reference_memory`) or those of a ``features``
    hook of :func:`train_dagger` (a diagnostic, e.g. ``benchmarks/dagger_oracle.py``).
    ``act_dim``: the outputs, the rudder first (3 with the memory: and its command).
    Defaults: the env's observation, the rudder only.
    """

    def __init__(self, config: EnvConfig, settings: DaggerSettings, extra_dim: int = 0,
                 act_dim: int = 1) -> None:
        import torch
        from stable_baselines3 import PPO

        from ..envs.task import ObservationLayout
        from .set_encoder import SlotSetExtractor
        from .vec_env import SharedPolicyVecEnv

        torch.manual_seed(settings.seed)
        env: Any = SharedPolicyVecEnv(1, config=config)
        layout: ObservationLayout = env.layout
        if extra_dim or act_dim != 1:
            env = _spaces_only(layout.obs_dim + extra_dim, act_dim)
        kw = SlotSetExtractor.kwargs_for(layout, own_sizes=settings.own_sizes,
                                         slot_sizes=settings.slot_sizes,
                                         **({"extra_memory": extra_dim} if extra_dim else {}))
        kw["net_arch"] = {"pi": list(settings.net_arch), "vf": list(settings.net_arch)}
        kw["log_std_init"] = -2.0
        self.model = PPO("MlpPolicy", env, policy_kwargs=kw, seed=settings.seed,
                         device="cpu", verbose=0)
        self.policy = self.model.policy
        self.torch = torch
        self.optim = torch.optim.Adam(
            [p for n, p in self.policy.named_parameters()
             if not n.startswith(("value_net", "mlp_extractor.value_net", "log_std"))],
            lr=settings.learning_rate)

    def mean(self, obs: Any) -> Any:
        """The deterministic action (Gaussian mean) of a float32 tensor batch."""
        p = self.policy
        features = p.extract_features(obs, p.pi_features_extractor)
        assert isinstance(features, self.torch.Tensor)  # one extractor (not the pi/vf pair)
        return p.action_net(p.mlp_extractor.forward_actor(features))

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Outputs (..., act_dim) of observations (..., obs_dim), clipped to [-1, 1]."""
        t = self.torch
        with t.no_grad():
            x = t.as_tensor(obs.reshape(-1, obs.shape[-1]), dtype=t.float32)
            a = self.mean(x).numpy().astype(np.float64)
        return np.clip(a, -1.0, 1.0).reshape(obs.shape[:-1] + (a.shape[-1],))

    def fit(self, obs: np.ndarray, target: np.ndarray, epochs: int, batch_size: int,
            rng: np.random.Generator, lr: tuple[float, float] | None = None) -> float:
        """``epochs`` passes of MSE regression; returns the last epoch's mean loss.

        ``lr = (first, last)``: the learning rate of each pass, decayed geometrically
        from ``first`` to ``last``; ``None`` keeps the optimiser's rate.
        """
        t = self.torch
        X = t.as_tensor(obs, dtype=t.float32)
        Y = t.as_tensor(target, dtype=t.float32)
        n = X.shape[0]
        last = float("nan")
        rates = None if lr is None else np.geomspace(lr[0], lr[1], max(epochs, 1))
        self.policy.train()
        for e in range(epochs):
            if rates is not None:
                for group in self.optim.param_groups:
                    group["lr"] = float(rates[e])
            perm = t.as_tensor(rng.permutation(n))
            total = 0.0
            for s in range(0, n, batch_size):
                idx = perm[s:s + batch_size]
                loss = ((self.mean(X[idx]) - Y[idx]) ** 2).mean()
                self.optim.zero_grad()
                loss.backward()
                self.optim.step()
                total += float(loss.detach()) * len(idx)
            last = total / n
        self.policy.eval()
        return last


def _spaces_only(obs_dim: int, act_dim: int = 1) -> Any:
    """A one-env VecEnv with the student's spaces and no dynamics (PPO needs an env to
    build its policy; the student is never stepped through it)."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv

    class Spaces(gym.Env):
        observation_space = gym.spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32)
        action_space = gym.spaces.Box(-1.0, 1.0, (act_dim,), np.float32)

        def reset(self, *, seed: int | None = None, options: dict | None = None) -> Any:
            return np.zeros(obs_dim, np.float32), {}

        def step(self, action: Any) -> Any:  # pragma: no cover - never stepped
            raise NotImplementedError("the student's spaces only")

    return DummyVecEnv([Spaces])


TEACHERS = ("pid", "smooth")


def make_teacher(name: str, core: FleetCore) -> Any:
    """The scripted teacher ``name`` (one of :data:`TEACHERS`) acting on ``core``."""
    if name == "pid":
        from baselines import make_policy

        return make_policy("pid", core)
    if name == "smooth":
        from baselines.smooth import make_teacher as smooth_teacher

        return smooth_teacher(core)
    raise ValueError(f"teacher: unknown teacher {name!r}; allowed: {list(TEACHERS)}")


#: ``features(teacher, obs) -> (..., extra_dim)``: floats appended to the student's
#: observation, computed before the teacher acts on ``obs``
Features = Callable[[Any, np.ndarray], np.ndarray]


def _fly(cfg: EnvConfig, student: Student | None, beta: float, settings: DaggerSettings,
         rng: np.random.Generator, features: Features | None = None
         ) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """One scenario's worlds under the DAgger mixture: (obs, teacher labels, stats).

    With ``settings.student_memory == "reference_filter"`` each vehicle carries a
    :class:`~.reference_memory.ReferenceMemory` state: the student sees it after the
    observation; the teacher's filter is set to it before the teacher acts (so the
    teacher's rudder is a function of what the student sees), and the labels are the
    teacher's rudder and its filter input (theta_f, omega), encoded.  The state then
    steps with the acting policy's command: the teacher's in the teacher's worlds, the
    student's own outputs in the others.
    """
    W = settings.worlds
    core = FleetCore(cfg, n_worlds=W)
    teacher = make_teacher(settings.teacher, core)
    teacher.reset()
    res = core.reset(rng)
    use_teacher = rng.random(W) < beta if student is not None else np.ones(W, dtype=bool)
    alive = np.ones(W, dtype=bool)
    memory = _memory(settings, cfg)
    state = None if memory is None else memory.initial_state(res.obs.shape[:-1])
    xs, ys = [], []
    steps = core.episode_steps
    dense = round(settings.dense_start_s / cfg.control_dt)
    for k in range(steps):
        obs = res.obs
        if features is not None:
            obs = np.concatenate([obs, features(teacher, obs)], axis=-1)
        if memory is not None and state is not None:
            obs = np.concatenate([obs, memory.features(state)], axis=-1)
            ctrl = teacher.batch_controller
            if ctrl is not None:  # the teacher acts from the student's reference state
                ctrl.state.theta_d = state[..., 0].copy()
                ctrl.state.theta_d_rate = state[..., 1].copy()
        ta = np.clip(teacher(res.obs)[..., :1], -1.0, 1.0)
        label = ta
        if memory is not None and state is not None:
            ctrl = teacher.batch_controller
            label = np.concatenate([ta, memory.encode_command(*ctrl.last_filter_command())],
                                   axis=-1)
            teacher_next = np.stack([ctrl.state.theta_d, ctrl.state.theta_d_rate], axis=-1)
        if (k % settings.subsample == 0 or k < dense) and alive.any():
            xs.append(obs[alive].reshape(-1, obs.shape[-1]))
            ys.append(label[alive].reshape(-1, label.shape[-1]))
        if use_teacher.all() or student is None:
            a = ta
            if memory is not None:
                state = teacher_next
        else:
            out = student.act(obs)
            a = np.where(use_teacher[:, None, None], ta, out[..., :1])
            if memory is not None and state is not None:
                own = memory.step(state, *memory.decode_command(out[..., 1:]))
                state = np.where(use_teacher[:, None, None], teacher_next, own)
        res = core.step(a)
        alive &= ~res.terminated
        if not alive.any():
            break
    stats = {"n_vehicles": cfg.n_vehicles, "terminated_worlds": int((~alive).sum()),
             "student_worlds": int((~use_teacher).sum())}
    return np.concatenate(xs), np.concatenate(ys), stats


STUDENT_MEMORIES = ("none", KIND)


def _memory(settings: DaggerSettings, cfg: EnvConfig) -> ReferenceMemory | None:
    """The student's memory of ``settings`` (None: none) at the config's control period."""
    return ReferenceMemory(dt=cfg.control_dt) if settings.student_memory == KIND else None


def train_dagger(settings: DaggerSettings, out: str | Path | None = None, *,
                 features: Features | None = None, extra_dim: int = 0) -> dict[str, Any]:
    """Run DAgger (module docstring); save to ``out`` if given; returns the log.

    ``features``/``extra_dim``: a hook that appends ``extra_dim`` floats to the
    student's observation (:class:`Student`; a diagnostic: the saved model then needs
    the same floats, which the benchmark does not give it).
    """
    if (features is None) != (extra_dim == 0):
        raise ValueError("features, extra_dim: give both (a hook and its width) or neither")
    if settings.teacher not in TEACHERS:
        raise ValueError(f"teacher: unknown teacher {settings.teacher!r}; allowed: "
                         f"{list(TEACHERS)}")
    if not (isinstance(settings.dense_start_s, (int, float))
            and 0 <= settings.dense_start_s < float("inf")):
        raise ValueError(f"dense_start_s: must be a finite time >= 0 s, got "
                         f"{settings.dense_start_s!r}")
    if settings.student_memory not in STUDENT_MEMORIES:
        raise ValueError(f"student_memory: unknown memory {settings.student_memory!r}; "
                         f"allowed: {list(STUDENT_MEMORIES)}")
    with_memory = settings.student_memory == KIND
    if with_memory and settings.teacher != "smooth":
        raise ValueError(f"student_memory: {KIND!r} needs teacher 'smooth' (the teacher "
                         f"whose reference filter it is), got teacher {settings.teacher!r}")
    if with_memory and features is not None:
        raise ValueError(f"features: not with student_memory {KIND!r} (the saved policy "
                         "would need both)")
    import torch

    torch.set_num_threads(1)
    start = time.perf_counter()
    cpu_start = time.process_time()
    rng = np.random.default_rng(settings.seed)
    dr = DomainRandomisation.from_yaml(settings.randomisation)
    base = {**dr.base, **settings.base_overrides,
            "episode_duration": settings.episode_duration}
    dr = DomainRandomisation(**{**{f: getattr(dr, f) for f in dr.__dataclass_fields__},
                                "base": base})
    fixed = EnvConfig.from_kwargs(preset="paper", n_slots=dr.n_slots,
                                  **{k: v for k, v in base.items() if k != "vehicle"},
                                  initial_depths=None,
                                  initial_depth_range=list(dr.initial_depth_range))
    if with_memory:
        student = Student(fixed, settings, STATE_DIM, 1 + COMMAND_DIM)
    else:
        student = Student(fixed, settings, extra_dim)
    shape = student.model.observation_space.shape
    act_shape = student.model.action_space.shape
    assert shape is not None and act_shape is not None
    X = np.empty((0, shape[0]), dtype=np.float32)
    Y = np.empty((0, act_shape[0]), dtype=np.float32)
    log: dict[str, Any] = {"settings": asdict(settings), "iterations": []}
    for it in range(settings.iterations):
        t0 = time.perf_counter()
        beta = settings.beta_decay ** it
        stats = []
        for _ in range(settings.configs_per_iter):
            cfg = dr.draw(rng) if settings.randomise else fixed
            x, y, st = _fly(cfg, None if it == 0 else student, beta, settings, rng, features)
            X = np.concatenate([X, x.astype(np.float32)])
            Y = np.concatenate([Y, y.astype(np.float32)])
            stats.append(st)
        t1 = time.perf_counter()
        loss = student.fit(X, Y, settings.epochs, settings.batch_size, rng)
        t2 = time.perf_counter()
        entry = {"iteration": it, "beta": beta, "samples": int(X.shape[0]), "loss": loss,
                 "rollout_s": round(t1 - t0, 1), "fit_s": round(t2 - t1, 1),
                 "terminated_worlds": sum(s["terminated_worlds"] for s in stats),
                 "n_vehicles": [s["n_vehicles"] for s in stats]}
        log["iterations"].append(entry)
        print(json.dumps(entry), flush=True)
    if settings.polish_epochs > 0:
        t1 = time.perf_counter()
        loss = student.fit(X, Y, settings.polish_epochs, settings.batch_size, rng,
                           lr=(settings.learning_rate, settings.polish_final_lr))
        log["polish"] = {"epochs": settings.polish_epochs, "loss": loss,
                         "fit_s": round(time.perf_counter() - t1, 1)}
        print(json.dumps(log["polish"]), flush=True)
    log["wall_time_s"] = round(time.perf_counter() - start, 1)
    # the process's CPU time: what one run costs on one core, whatever else shares it
    log["cpu_time_s"] = round(time.process_time() - cpu_start, 1)
    log["machine"] = {"platform": platform.platform(), "cpu_count": os.cpu_count(),
                      "torch_threads": torch.get_num_threads()}
    if out is not None:
        save(student, fixed, settings, log, Path(out))
    return log


def save(student: Student, config: EnvConfig, settings: DaggerSettings, log: dict[str, Any],
         out: Path) -> None:
    """``model.zip``, ``config.yaml`` (TrainConfig with the observation keys) and
    ``dagger.json`` in ``out``."""
    import yaml

    out.mkdir(parents=True, exist_ok=True)
    student.model.save(out / "model.zip")
    env_kwargs = {k: getattr(config, k) for k in OBSERVATION_KEYS}
    # n_timesteps 0: no RL step was taken (the actor is imitation-learned)
    train_cfg: dict[str, Any] = {"algo": "ppo", "env": "auv_coord_v0", "n_timesteps": 0,
                                 "normalize": None, "env_kwargs": env_kwargs}
    memory = _memory(settings, config)
    if memory is not None:  # LearnedPolicy carries the memory (rl/reference_memory.py)
        train_cfg["policy_memory"] = memory.to_dict()
    (out / "config.yaml").write_text(yaml.safe_dump(train_cfg, sort_keys=False))
    (out / "dagger.json").write_text(json.dumps(log, indent=1))


def main(argv: list[str] | None = None) -> dict[str, Any]:  # pragma: no cover - the run
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    d = DaggerSettings()
    ap.add_argument("--seed", type=int, default=d.seed)
    ap.add_argument("--out", default=None)
    ap.add_argument("--iterations", type=int, default=d.iterations)
    ap.add_argument("--configs-per-iter", type=int, default=d.configs_per_iter)
    ap.add_argument("--worlds", type=int, default=d.worlds)
    ap.add_argument("--episode-duration", type=float, default=d.episode_duration)
    ap.add_argument("--epochs", type=int, default=d.epochs)
    ap.add_argument("--polish-epochs", type=int, default=d.polish_epochs)
    ap.add_argument("--no-randomise", action="store_true",
                    help="ablation: every episode is the paper graph without faults")
    ap.add_argument("--memory", choices=OBSERVATION_MEMORIES, default="integral",
                    help="observation_memory (none: the ablation; integral_lowpass: for "
                         "the smooth teacher, docs/training.md)")
    ap.add_argument("--teacher", choices=TEACHERS, default=d.teacher,
                    help="the scripted teacher (docs/training.md)")
    ap.add_argument("--dense-start", type=float, default=d.dense_start_s, metavar="SECONDS",
                    help="keep every step of each episode's first SECONDS (0: off)")
    ap.add_argument("--student-memory", choices=STUDENT_MEMORIES, default=d.student_memory,
                    help="reference_filter: the student carries the filter (26), driven by "
                         "two more outputs (with --teacher smooth; docs/training.md)")
    a = ap.parse_args(argv)
    s = DaggerSettings(seed=a.seed, iterations=a.iterations, configs_per_iter=a.configs_per_iter,
                       worlds=a.worlds, episode_duration=a.episode_duration, epochs=a.epochs,
                       polish_epochs=a.polish_epochs,
                       randomise=not a.no_randomise, teacher=a.teacher,
                       dense_start_s=a.dense_start, student_memory=a.student_memory,
                       base_overrides={"observation_memory": a.memory})
    return train_dagger(s, a.out)


if __name__ == "__main__":  # pragma: no cover
    main()
