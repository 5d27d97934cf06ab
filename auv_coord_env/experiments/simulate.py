"""Running a scenario file with a scripted policy (``auv-coord simulate``).

:func:`run_scenario` flies one episode of a scenario (``configs/scenarios/`` or a file,
:func:`auv_coord_env.envs.config.load_scenario`) with a scripted policy of
:mod:`baselines` acting on the observations only, through the environment's
:class:`~auv_coord_env.envs.core.FleetCore` and :func:`~.rollout.rollout`, so delays,
losses, noise and disturbances act exactly as in the envs.  :func:`simulate_scenario`
writes the figures and ``metrics.json`` of ``auv-coord reproduce`` for that run.
Nothing here imports gymnasium or pettingzoo.
"""

from __future__ import annotations

import json
import math
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from ..dynamics.vehicle import get_vehicle
from ..envs.config import EnvConfig, Scenario, load_scenario
from ..envs.core import FleetCore
from ..faults.network import LinkFaults
from ..files import atomic_write_text
from ..sim.closed_loop import Trajectory
from .rollout import Episode, rollout

__all__ = ["run_scenario", "simulate_scenario"]


def _config_for(scenario: Scenario | str | PathLike, duration: float | None
                ) -> tuple[Scenario, EnvConfig]:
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
) -> tuple[Episode, dict[str, Any]]:
    """One episode of the scenario under a scripted policy.

    The policy (``baselines.make_policy(controller, core)``) acts on the observations
    only and assumes the scenario's ``autopilot_model`` or else its nominal vehicle (a
    model mismatch changes only the plant).

    Parameters
    ----------
    scenario
        A :class:`~auv_coord_env.envs.config.Scenario`, a file or a shipped scenario's name.
    controller
        One of ``baselines.POLICY_NAMES`` (``"smc-bl"``/``"asmc-bl"``: boundary layer
        ``phi = k dt``; a ``smc=`` gains keyword overrides it).
    seed
        Seed of the episode's generator (default: the file's ``seed``, else 0).
    duration
        Override of the episode length [s].
    policy_kwargs
        Passed to ``make_policy`` (e.g. ``model=`` or gains).

    Returns
    -------
    episode
        The :class:`~.rollout.Episode` with the full state ``x``, the commanded and actual
        rudder, the TRUE coordinated errors (``z_tilde`` = eq. (15) on the nominal
        graph, ``pitch_error``) and in ``extras`` the controller's ``surface``,
        ``theta_d``, ``theta_f`` (its ``last_batch_terms``; the PID has no sliding
        surface and reports its pitch error there, see ``baselines.pid``).
    summary
        Plain-Python summary: ``scenario``, ``controller``, ``seed``, ``steps``,
        ``termination_reason``, per-vehicle ``disconnected_fraction`` /
        ``isolated_fraction`` (fraction of samples; None without communication faults).
    """
    from .._baselines import load

    scripted = load()  # the scripted policies (top-level baselines, checked)
    POLICY_NAMES, make_policy = scripted.POLICY_NAMES, scripted.make_policy

    if controller not in POLICY_NAMES:
        raise ValueError(f"controller: unknown controller {controller!r}; allowed: "
                         f"{list(POLICY_NAMES)}")
    sc, cfg = _config_for(scenario, duration)
    if seed is None:
        seed = 0 if sc.seed is None else sc.seed
    core = FleetCore(cfg, n_worlds=1)
    if sc.autopilot_model is not None:
        policy_kwargs.setdefault("model", get_vehicle(sc.autopilot_model))
    policy = make_policy(controller, core, **policy_kwargs)

    def controller_signals() -> dict[str, np.ndarray]:
        terms = policy.last_batch_terms
        assert terms is not None
        return {k: np.asarray(getattr(terms, k)) for k in ("surface", "theta_d", "theta_f")}

    ep = rollout(core, policy, np.random.default_rng(seed), seeds=[seed], record_state=True,
                 extras=controller_signals).episode(0)
    summary = {
        "scenario": str(sc.path),
        "controller": controller,
        "seed": int(seed),
        "steps": ep.steps,
        "termination_reason": ep.termination_reason,
        "disconnected_fraction": (None if ep.disconnected_fraction is None
                                  else ep.disconnected_fraction.tolist()),
        "isolated_fraction": (None if ep.isolated_fraction is None
                              else ep.isolated_fraction.tolist()),
    }
    return ep, summary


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

    ``metrics.json`` has the layout of ``auv-coord reproduce``'s: the run's metrics
    under the controller's name (:func:`~.reproduce.trajectory_metrics`), ``variants``
    (empty), ``setup`` (the scenario and its resolved config) and ``episode`` (seed,
    length, termination, disconnection).  Returns that dict.
    """
    from . import reproduce as rep

    sc, cfg = _config_for(scenario, duration)
    ep, episode = run_scenario(sc, controller, seed=seed, duration=duration)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    limit = float(min(v.rudder_limit for v in cfg.vehicles))
    assert ep.x is not None
    traj = Trajectory(t=ep.t, x=ep.x, rudder=ep.rudder, command=ep.command,
                      desired_depth=ep.desired_depth, depth_error=ep.z_tilde,
                      pitch_error=ep.pitch_error, **ep.extras)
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
                "topology": cfg.topology.enabled,
                "disturbances": cfg.disturbances.enabled,
                "model_mismatch": cfg.model_mismatch.enabled,
            },
            "config": _plain(cfg.to_dict()),
        },
        "episode": episode,
    }
    atomic_write_text(out / "metrics.json", json.dumps(doc, indent=2))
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
