"""Scenario files: one YAML (or JSON) file that describes a fleet, its mission and its faults.

A scenario file is a mapping of :class:`~auv_coord_env.envs.config.EnvConfig`
keys (``n_vehicles``, ``graph``, ``vehicle``, ``initial_depths``,
``desired_depth``, ``episode_duration``, ``control_dt``, ``substeps``,
``link_faults``, ``topology``, ``disturbances``, ``model_mismatch``, ...) plus
three descriptive keys, ``name``, ``description`` and ``seed`` (the default seed
of ``auv-coord simulate``).  Keys it leaves out keep their defaults (the
paper's Section 5 setup).  The full schema is ``docs/scenarios.md``.

* :func:`load_scenario` reads and validates a file: unknown keys, wrong types
  and values out of range raise ``TypeError`` / ``ValueError`` whose message
  starts with the file name and names the key, the value and what is allowed.
* ``parallel_env(scenario=FILE)``, ``gymnasium.make(id, scenario=FILE)`` and
  ``EnvConfig.from_kwargs(scenario=FILE)`` apply the file's keys as a preset
  (explicit keyword arguments override them).
* :func:`run_scenario` runs it with a scripted policy from :mod:`baselines`
  (acting on observations only) through the environment's
  :class:`~auv_coord_env.envs.core.FleetCore`, and :func:`simulate_scenario`
  (``auv-coord simulate``) writes the figures and ``metrics.json`` of
  ``auv-coord reproduce`` for that run.

The shipped scenarios live in ``configs/scenarios/`` (:data:`SCENARIO_DIR`); a
bare name such as ``"chain5_faults"`` is looked up there.  Nothing here imports
gymnasium or pettingzoo.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import yaml

from .envs.config import EnvConfig
from .faults.network import LinkFaults
from .sim.closed_loop import Trajectory

__all__ = [
    "CONTROLLERS",
    "METADATA_KEYS",
    "SCENARIO_DIR",
    "Scenario",
    "list_scenarios",
    "load_scenario",
    "run_scenario",
    "scenario_path",
    "simulate_scenario",
]

#: The shipped scenario files (``configs/scenarios/`` of the source tree).
SCENARIO_DIR = Path(__file__).resolve().parent.parent / "configs" / "scenarios"

#: Descriptive keys of a scenario file that are not environment keys.
METADATA_KEYS = ("name", "description", "seed")

#: Keys that make no sense inside a scenario file.
_FORBIDDEN = {
    "preset": "a scenario file starts from the defaults (the paper's setup); write its keys "
              "out instead",
    "scenario": "scenario files do not nest",
}

#: Scripted controllers of ``auv-coord simulate`` and the benchmark: the paper's sgn
#: laws, the same with the boundary layer phi = k dt, and the cascaded PID; the names
#: of ``baselines.make_policy`` (``baselines.POLICY_NAMES``; the core does not import
#: baselines, a test checks that the two agree).
CONTROLLERS = ("smc", "asmc", "smc-bl", "asmc-bl", "pid")

_SUFFIXES = (".yaml", ".yml", ".json")


@dataclass(frozen=True)
class Scenario:
    """A validated scenario file.

    Attributes
    ----------
    path
        The file.
    name, description
        From the file (``name`` defaults to the file's stem).
    seed
        The file's default seed (None: none given).
    keys
        The file's environment keys as written (read-only mapping); what
        ``scenario=`` applies as a preset.
    config
        ``EnvConfig.from_kwargs(**keys)``: the validated configuration.
    """

    path: Path
    name: str
    description: str
    seed: int | None
    keys: Mapping[str, Any] = field(repr=False)
    config: EnvConfig = field(repr=False)


def scenario_path(spec: str | PathLike) -> Path:
    """The file of ``spec``: an existing path, or the name of a shipped scenario."""
    if not isinstance(spec, (str, PathLike)):
        raise TypeError(f"scenario: expected a file path or a scenario name, got {spec!r}")
    path = Path(spec)
    if path.is_dir():
        raise IsADirectoryError(f"scenario: {str(spec)!r} is a directory, expected a YAML or "
                                f"JSON file or a shipped scenario name {list_scenarios()}")
    if path.exists():
        return path
    if path.suffix or path.parent != Path("."):
        raise FileNotFoundError(f"scenario: no file {str(spec)!r}; shipped scenarios: "
                                f"{list_scenarios()}")
    shipped = SCENARIO_DIR / f"{spec}.yaml"
    if shipped.exists():
        return shipped
    raise FileNotFoundError(
        f"scenario: no file {str(spec)!r} and no shipped scenario of that name; shipped: "
        f"{list_scenarios()}"
    )


def list_scenarios() -> list[str]:
    """Names of the shipped scenarios (files in :data:`SCENARIO_DIR`)."""
    if not SCENARIO_DIR.is_dir():
        return []
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml"))


def _read(path: Path) -> dict[str, Any]:
    if path.suffix.lower() not in _SUFFIXES:
        raise ValueError(f"scenario: {path}: expected a YAML or JSON file (suffix one of "
                         f"{list(_SUFFIXES)}), got suffix {path.suffix!r}")
    text = path.read_text()
    try:
        data = json.loads(text) if path.suffix == ".json" else yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as exc:
        kind = "JSON" if path.suffix == ".json" else "YAML"
        raise ValueError(f"{path}: not valid {kind} ({exc})") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise TypeError(
            f"{path}: a scenario file must hold a mapping of config keys, got "
            f"{type(data).__name__}"
        )
    return data


def load_scenario(spec: str | PathLike) -> Scenario:
    """Read and validate a scenario file (YAML, or JSON for ``.json``).

    Parameters
    ----------
    spec
        A path, or the name of a shipped scenario (:func:`list_scenarios`).

    Raises
    ------
    FileNotFoundError
        No such file.
    TypeError
        Unknown or misplaced key, or a value of the wrong type.
    ValueError
        A value out of range, or a file that is not valid YAML / JSON.  Every
        message starts with the file name and names the key.
    """
    path = scenario_path(spec)
    data = _read(path)
    allowed = [k for k in EnvConfig.allowed_keys() if k not in _FORBIDDEN] + list(METADATA_KEYS)
    for key, why in _FORBIDDEN.items():
        if key in data:
            raise TypeError(f"{path}: key {key!r} is not allowed in a scenario file ({why})")
    unknown = sorted(str(k) for k in set(data) - set(allowed))
    if unknown:
        raise TypeError(f"{path}: unknown key(s) {unknown}; allowed: {allowed}")
    meta = {k: data.pop(k) for k in METADATA_KEYS if k in data}
    for key in ("name", "description"):
        if key in meta and not isinstance(meta[key], str):
            raise TypeError(f"{path}: {key}: expected a string, got {meta[key]!r}")
    seed = meta.get("seed")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise ValueError(f"{path}: seed: must be an integer >= 0 or null, got {seed!r}")
    try:
        config = EnvConfig.from_kwargs(**data)
    except (TypeError, ValueError) as exc:
        raise type(exc)(f"{path}: {exc}") from None
    # record the file (provenance; EnvConfig.replace would read the file again)
    config = dataclasses.replace(config, scenario=str(path))
    return Scenario(
        path=path, name=meta.get("name", path.stem), description=meta.get("description", ""),
        seed=seed, keys=MappingProxyType(data), config=config,
    )


# ---------------------------------------------------------------------- running
def _config_for(scenario: Scenario | str | PathLike, duration: float | None) -> tuple[
        Scenario, EnvConfig]:
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    cfg = sc.config
    if duration is not None:
        if isinstance(duration, bool) or not isinstance(duration, (int, float)) \
                or not (math.isfinite(duration) and duration > 0):
            raise ValueError(f"duration: must be a finite number of seconds > 0, got {duration!r}")
        cfg = cfg.replace(episode_duration=float(duration))
    return sc, cfg


def run_scenario(
    scenario: Scenario | str | PathLike,
    controller: str = "smc",
    *,
    seed: int | None = None,
    duration: float | None = None,
    **policy_kwargs: Any,
) -> tuple[Trajectory, dict[str, Any]]:
    """One episode of the scenario under a scripted policy; its log as a Trajectory.

    The policy (``baselines.make_policy(controller, core)``) acts on the
    observations only and assumes the scenario's nominal vehicle (a model
    mismatch changes only the plant).  It runs through the environment's
    :class:`~auv_coord_env.envs.core.FleetCore` (one world), so delays, losses,
    noise and disturbances act exactly as in the envs.

    Parameters
    ----------
    scenario
        A :class:`Scenario`, a file or a shipped scenario's name.
    controller
        One of :data:`CONTROLLERS` (``"smc-bl"``/``"asmc-bl"``: boundary layer
        ``phi = k dt``; a ``smc=`` gains keyword overrides it).
    seed
        Seed of the episode's generator (default: the file's ``seed``, else 0).
    duration
        Override of the episode length [s].
    policy_kwargs
        Passed to ``make_policy`` (e.g. ``model=`` or gains).

    Returns
    -------
    trajectory
        ``Trajectory`` with T = steps + 1 samples (fewer when the episode
        terminates early): true states ``x``, the actual ``rudder`` over each
        step, the ``command`` [rad], the TRUE coordinated errors (``depth_error``
        = z_tilde of eq. (15) on the nominal graph, ``pitch_error``) and the
        controller's ``surface``, ``theta_d``, ``theta_f`` (its
        ``last_batch_terms``; the PID has no sliding surface and reports its
        pitch error there, see ``baselines.pid``).
    episode
        Plain-Python summary: ``seed``, ``steps``, ``termination_reason``,
        per-vehicle ``disconnected_fraction`` / ``isolated_fraction`` (fraction
        of samples; None without communication faults).
    """
    from baselines import make_policy  # the scripted policies (not part of the core)

    from .envs.core import TERMINATION_REASONS, FleetCore

    if controller not in CONTROLLERS:
        raise ValueError(f"controller: unknown controller {controller!r}; allowed: "
                         f"{list(CONTROLLERS)}")
    sc, cfg = _config_for(scenario, duration)
    if seed is None:
        seed = 0 if sc.seed is None else sc.seed
    core = FleetCore(cfg, n_worlds=1)
    policy = make_policy(controller, core, **policy_kwargs)
    snap = core.reset(np.random.default_rng(seed))
    policy.reset()
    limit = core.rudder_limit
    steps = core.episode_steps
    names = ("rudder", "command", "depth_error", "pitch_error", "surface", "theta_d", "theta_f")
    log: dict[str, list] = {k: [] for k in ("t", "x", "desired_depth", *names)}
    disc: list[np.ndarray] = []
    iso: list[np.ndarray] = []
    reason = None
    for k in range(steps + 1):
        action = policy(snap.obs)
        terms = policy.last_batch_terms
        assert terms is not None
        log["t"].append(float(snap.t[0]))
        log["x"].append(core.x[0].copy())
        log["desired_depth"].append(float(snap.desired_depth[0]))
        log["command"].append(action[0, :, 0] * limit)
        log["depth_error"].append(snap.z_tilde[0].copy())
        log["pitch_error"].append(snap.pitch_error[0].copy())
        for name in ("surface", "theta_d", "theta_f"):
            log[name].append(np.asarray(getattr(terms, name))[0].copy())
        if snap.disconnected is not None and snap.isolated is not None:
            disc.append(snap.disconnected[0].copy())
            iso.append(snap.isolated[0].copy())
        if k == steps or reason is not None:
            log["rudder"].append(core.rudder[0].copy())  # no rudder applied after the end
            break
        res = core.step(action)
        log["rudder"].append(core.rudder[0].copy())
        if res.terminated[0]:
            reason = TERMINATION_REASONS[int(res.reason[0])]
        snap = res
    arrays = {k: np.asarray(v, dtype=float) for k, v in log.items()}
    traj = Trajectory(**arrays)
    episode = {
        "scenario": str(sc.path),
        "controller": controller,
        "seed": int(seed),
        "steps": len(log["t"]) - 1,
        "termination_reason": reason,
        "disconnected_fraction": (np.mean(disc, axis=0).tolist() if disc else None),
        "isolated_fraction": (np.mean(iso, axis=0).tolist() if iso else None),
    }
    return traj, episode


def simulate_scenario(
    scenario: Scenario | str | PathLike,
    controller: str,
    out: str | PathLike,
    *,
    seed: int | None = None,
    duration: float | None = None,
    quiet: bool = False,
) -> dict[str, Any]:
    """Run the scenario (:func:`run_scenario`) and write figures 4-9 and ``metrics.json``.

    ``metrics.json`` has the layout of ``auv-coord reproduce``'s: the run's
    metrics under the controller's name (the keys of
    :func:`~auv_coord_env.experiments.reproduce.trajectory_metrics`),
    ``variants`` (empty), ``setup`` (the scenario and its resolved config) and
    ``episode`` (seed, length, termination, disconnection).  Returns that dict.
    """
    from .experiments import reproduce as rep

    sc, cfg = _config_for(scenario, duration)
    traj, episode = run_scenario(sc, controller, seed=seed, duration=duration)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    limit = float(min(v.rudder_limit for v in cfg.vehicles))
    result = rep.trajectory_metrics(traj, limit)
    doc = {
        controller: result,
        "variants": {},
        "setup": {
            "scenario": str(sc.path),
            "name": sc.name,
            "description": sc.description,
            "n_vehicles": cfg.n_vehicles,
            "duration_s": cfg.duration,
            "control_dt_s": cfg.control_dt,
            "substeps": cfg.substeps,
            "rudder_limit_deg": math.degrees(limit),
            "faults_on": {
                "link_faults": cfg.link_faults != LinkFaults(),
                "topology": cfg.topology.enabled,  # type: ignore[union-attr]
                "disturbances": cfg.disturbances.enabled,  # type: ignore[union-attr]
                "model_mismatch": cfg.model_mismatch.enabled,  # type: ignore[union-attr]
            },
            "config": _plain(cfg.to_dict()),
        },
        "episode": episode,
    }
    (out / "metrics.json").write_text(json.dumps(doc, indent=2))
    rep.plot_figures({controller: traj}, out)  # one column: this controller
    if not quiet:
        print(rep.format_table({controller: result}))
        print(f"\nwrote {out / 'metrics.json'} and fig4..fig9 PNGs")
    return doc


def _plain(value: Any) -> Any:
    """JSON-safe copy: infinities as strings (json.dumps would write Infinity)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value
