"""The cascaded PID baseline as a policy, and the reproducible procedure that tuned it.

:class:`PIDPolicy` wraps :class:`auv_coord_env.control.pid.PIDController` with the API of
:class:`baselines.scripted.SMCPolicy`.  :func:`tune_pid` is the grid search that chose
the default :class:`~auv_coord_env.control.pid.PIDGains` (``docs/baselines.md``); run it
with ``python -c "import baselines.pid as p; p.main()"`` (240 candidates, 2-3 minutes on
one core).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from auv_coord_env import metrics
from auv_coord_env.control.pid import PIDController, PIDGains
from auv_coord_env.dynamics.vehicle import PitchModel, Vehicle
from auv_coord_env.envs.config import EnvConfig
from auv_coord_env.envs.core import FleetCore
from auv_coord_env.envs.task import ObservationLayout
from auv_coord_env.experiments.rollout import PerWorld, rollout

from .scripted import ScriptedPolicy

__all__ = ["TUNING_GRID", "PIDPolicy", "TuningResult", "evaluate_pid", "main", "tune_pid"]


_PID = PIDGains()  # the tuned defaults (frozen: one shared instance is safe)


class PIDPolicy(ScriptedPolicy):
    """Cascaded PI (coordinated depth) / PD (pitch) autopilot as a policy.

    Parameters
    ----------
    model, layout, dt, rudder_limit
        See :class:`~baselines.scripted.ScriptedPolicy`; only the sign of the model's
        ``b`` is used.
    pid
        :class:`PIDGains` (default: the tuned gains, ``docs/baselines.md``).

    Reads from its observation: own u, w, q, z, theta; the leader block (a_i0, z_d,
    dz_d/dt); each slot's weight, depth and depth rate (no messages, so it runs with
    any ``message_dim``, 0 included).  Sends: its pitch command theta_c and 0.
    """

    reads_messages = False

    def __init__(
        self, *, model: PitchModel | Vehicle, layout: ObservationLayout, dt: float,
        rudder_limit: float, pid: PIDGains = _PID,
    ) -> None:
        super().__init__(model=model, layout=layout, dt=dt, rudder_limit=rudder_limit)
        if not isinstance(pid, PIDGains):
            raise TypeError(f"pid: expected a PIDGains, got {type(pid).__name__}")
        self.pid = pid
        self._warn_outside_envelope()

    def uses_default_gains(self) -> bool:
        return self.pid == _PID

    def _new_controller(self) -> PIDController:
        return PIDController(self.rudder_limit, gains=self.pid, model=self.model)


# ------------------------------------------------------------------------ tuning
#: The coarse grid of :func:`tune_pid` (every combination is tried).  ``k_i = 0`` is
#: left out on purpose: the nominal scenario has no trim error, so it would never
#: reward integral action, which the baseline needs against real (unknown) trim.
TUNING_GRID: dict[str, tuple[float, ...]] = {
    "k_p": (0.05, 0.1, 0.15, 0.2, 0.3),
    "k_i": (0.001, 0.003, 0.01),
    "k_theta": (0.25, 0.5, 1.0, 2.0),
    "k_q": (0.25, 0.5, 1.0, 2.0),
}


@dataclass(frozen=True)
class TuningResult:
    """Outcome of :func:`tune_pid`.

    ``best``: the feasible candidate of least depth IAE (None if none is feasible);
    ``rows``: one dict per candidate (its gains and the metrics of
    :func:`evaluate_pid`, plus ``feasible``), in grid order; ``criteria``: the limits.
    """

    best: PIDGains | None
    rows: tuple[dict[str, Any], ...]
    criteria: dict[str, float] = field(default_factory=dict)


def evaluate_pid(
    candidates: Sequence[PIDGains],
    *,
    config: EnvConfig | None = None,
    model: PitchModel | Vehicle | None = None,
) -> list[dict[str, Any]]:
    """Fly every candidate once on ``config`` (default: the nominal ``"paper"`` preset).

    All candidates run together as the worlds of one :class:`FleetCore` (the envs'
    batched world), each driven by its own :class:`PIDPolicy` through the batched call,
    from the config's fixed initial depths, for the config's whole episode.

    Returns per candidate: ``depth_iae_m_s`` (:func:`metrics.iae` of z - z_d summed over
    vehicles, samples k = 0..T), ``overshoot_m`` (:func:`metrics.overshoot`),
    ``max_command_deg`` (largest |commanded rudder| before the actuator),
    ``final_depth_error_m`` (max_i |z_i(T) - z_d|), ``depth_settling_time_s`` (0.2 m
    band, None if never) and ``terminated`` (the episode ended early).
    """
    cfg = config or EnvConfig.from_kwargs(preset="paper")
    if cfg.initial_depths is None:
        raise ValueError("config: tuning needs fixed initial_depths (a reproducible scenario)")
    cands = list(candidates)
    if not cands or not all(isinstance(c, PIDGains) for c in cands):
        raise TypeError("candidates: expected a non-empty sequence of PIDGains")
    core = FleetCore(cfg, n_worlds=len(cands))
    nominal = model if model is not None else cfg.vehicles[0]
    limit = min(v.rudder_limit for v in cfg.vehicles)
    policies = [
        PIDPolicy(model=nominal, layout=core.layout, dt=cfg.control_dt, rudder_limit=limit,
                  pid=g)
        for g in cands
    ]

    def commands() -> dict[str, np.ndarray]:  # the commanded rudder before the actuator
        return {"command": np.concatenate([p.last_batch_terms.rudder for p in policies])}  # type: ignore[union-attr]

    ro = rollout(core, PerWorld(policies), None, extras=commands)
    rows = []
    for w in range(len(cands)):
        ep = ro.episode(w)
        finite = ep.t.shape[0] == ep.steps + 1  # not cut short by a non-finite state
        m = metrics.episode_metrics(ep.t, ep.depth, ep.desired_depth, ep.pitch, ep.rudder,
                                    terminated=ep.termination_reason is not None,
                                    steps=ep.steps, settle_band=0.2, delta_max=limit)
        rows.append({
            "depth_iae_m_s": m["depth_iae_m_s"] if finite else math.inf,
            "overshoot_m": m["overshoot_m"] if finite else math.inf,
            "max_command_deg": math.degrees(np.abs(ro.extras["command"][:, w]).max()),
            "final_depth_error_m": m["final_depth_error_m"] if finite else math.inf,
            "depth_settling_time_s": m["depth_settling_time_s"] if finite else None,
            "terminated": bool(m["terminated"]),
        })
    return rows


def tune_pid(
    grid: Mapping[str, Sequence[float]] | None = None,
    *,
    config: EnvConfig | None = None,
    overshoot_limit: float = 1.0,
    final_error_limit: float = 0.2,
    base: PIDGains = _PID,
) -> TuningResult:
    """Coarse grid search of the PID gains on the nominal paper scenario.

    Every combination of ``grid`` (default :data:`TUNING_GRID`; keys are
    :class:`PIDGains` fields, the others keep ``base``'s values) is flown by
    :func:`evaluate_pid` on ``config`` (default: ``"paper"`` preset, the *nominal*
    Table-1 vehicle, 10/12/8 m -> 20 m, 300 s).  A candidate is feasible when the
    episode did not end early, its overshoot is at most ``overshoot_limit`` [m], its
    commanded rudder never exceeds the rudder limit (the autopilot never asks for more
    than the fin can give) and every vehicle ends within ``final_error_limit`` [m] of
    z_d.  The feasible candidate of least depth IAE wins (ties: the first in grid order).
    """
    grid = dict(TUNING_GRID if grid is None else grid)
    names = {f.name for f in fields(PIDGains)}
    unknown = sorted(set(grid) - names)
    if unknown:
        raise TypeError(f"grid: unknown PIDGains field(s) {unknown}; allowed: {sorted(names)}")
    keys = list(grid)
    combos = list(itertools.product(*(tuple(grid[k]) for k in keys)))
    base_kw = {f.name: getattr(base, f.name) for f in fields(PIDGains)}
    cands = [PIDGains(**{**base_kw, **dict(zip(keys, c))}) for c in combos]
    cfg = config or EnvConfig.from_kwargs(preset="paper")
    limit = math.degrees(min(v.rudder_limit for v in cfg.vehicles))
    results = evaluate_pid(cands, config=cfg)
    rows = []
    for combo, res in zip(combos, results):
        ok = (not res["terminated"] and res["overshoot_m"] <= overshoot_limit
              and res["max_command_deg"] <= limit and res["final_depth_error_m"]
              <= final_error_limit)
        rows.append({**dict(zip(keys, combo)), **res, "feasible": bool(ok)})
    feasible = [i for i, r in enumerate(rows) if r["feasible"]]
    best = min(feasible, key=lambda i: rows[i]["depth_iae_m_s"]) if feasible else None
    return TuningResult(
        best=None if best is None else cands[best],
        rows=tuple(rows),
        criteria={"overshoot_limit_m": overshoot_limit, "rudder_limit_deg": limit,
                  "final_error_limit_m": final_error_limit},
    )


def main(out: str | None = None) -> TuningResult:  # pragma: no cover - the tuning run
    """Run :func:`tune_pid` with its defaults, print the ten best and (if ``out``) write
    every row as JSON."""
    import json
    import time

    start = time.perf_counter()
    res = tune_pid()
    if out is not None:
        with open(out, "w") as fh:
            json.dump({"criteria": res.criteria, "rows": list(res.rows)}, fh, indent=1)
    n_ok = sum(r["feasible"] for r in res.rows)
    print(f"{len(res.rows)} candidates, {n_ok} feasible, "
          f"{time.perf_counter() - start:.0f} s")
    ranked = sorted((r for r in res.rows if r["feasible"]), key=lambda r: r["depth_iae_m_s"])
    for r in ranked[:10]:
        print({k: (round(v, 4) if isinstance(v, float) else v) for k, v in r.items()})
    print("best:", res.best)
    return res


if __name__ == "__main__":  # pragma: no cover
    main()
