"""Reproduction of Section 5 of Wang & Zhang (2018): 3 AUVs, Figure 1 graph.

The scenario (from the paper): initial depths 10, 12 and 8 m, common desired
depth 20 m, gains lambda_z = 0.05, lambda = 1, k = 10, t = 0.05, rudder limit
15 deg.  What the paper does not give, and we fix (docs/reproduction.md):

* control step 0.05 s with 2 RK4 sub-steps; 300 s;
* Phi_z = 10 m, omega_theta = 0.5 rad/s, N = 0, adaptation gains (see
  :class:`~auv_coord_env.control.smc.AdaptationGains`);
* the **model uncertainty**, fixed before any result was looked at: the plant's
  pitch derivatives differ from the controllers' nominal Table-1 model by
  M_uw (m_z^alpha) +20 %, M_uq (m_z^omega) -20 %, M_uud (m_z^delta) -20 %, and
  the plant's centre of gravity sits 1 cm ahead of the centre of buoyancy
  (x_G = 0.01 m: a 157 N m nose-down trim moment that the nominal model lacks).

Runs on the same plant: SMC and adaptive SMC with the paper's ``sgn`` switching
(the reproduction proper, keys ``smc`` and ``asmc``) and, as documented variants,
both with a boundary layer phi = k dt = 0.5 rad/s (the smallest width for which the
discrete-time switching term is not a relay), and the boundary-layer adaptive SMC
with the proof's centralised adaptation signal ``(L^{-T} S)_i`` instead of the
distributed default (``asmc_boundary_layer_centralised``).  A second set starts
every vehicle at a 5 deg pitch (so the sliding surface starts away from 0) to time
the reaching phase of Section 5's "12 s / 6 s" claim (:func:`run_initial_pitch`).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import metrics
from ..control.smc import (
    AdaptationGains,
    AdaptiveSlidingModeController,
    DepthLoopGains,
    SlidingModeController,
    SMCGains,
)
from ..dynamics.plant import THETA, level_flight_state
from ..dynamics.vehicle import PAPER_AUV, Vehicle
from ..envs.config import EnvConfig
from ..envs.core import FleetCore
from ..files import atomic_savefig, atomic_write_text
from ..graph import CommGraph, figure1
from ..sim.closed_loop import Trajectory
from .rollout import PerWorld, rollout

__all__ = [
    "MODEL_UNCERTAINTY",
    "PaperSetup",
    "minmax_decimate",
    "minmax_indices",
    "paper_config",
    "reaching_time",
    "reproduce",
    "run_initial_pitch",
    "run_paper",
    "trajectory_metrics",
    "write_outputs",
]

#: The plant-vs-model mismatch of the reproduction (fixed before looking at results).
MODEL_UNCERTAINTY: dict[str, float] = {"M_uw": 1.2, "M_uq": 0.8, "M_uud": 0.8}
TRIM_OFFSET_X_G = 0.01  # m


def uncertain_plant(nominal: Vehicle = PAPER_AUV) -> Vehicle:
    """The 'true' vehicle of the reproduction: nominal model plus the stated error."""
    return nominal.scaled(**MODEL_UNCERTAINTY).replace(
        x_g=TRIM_OFFSET_X_G, name=f"{nominal.name}+uncertainty"
    )


@dataclass(frozen=True)
class PaperSetup:
    """Everything that defines the Section 5 runs."""

    graph: CommGraph = field(default_factory=figure1)
    nominal: Vehicle = PAPER_AUV
    plant: Vehicle = field(default_factory=uncertain_plant)
    initial_depths: tuple[float, ...] = (10.0, 12.0, 8.0)
    initial_pitch: float = 0.0  # [rad], every vehicle's pitch at t = 0 (w = q = 0)
    desired_depth: float = 20.0
    duration: float = 300.0
    dt: float = 0.05
    substeps: int = 2
    depth: DepthLoopGains = field(default_factory=lambda: DepthLoopGains(lambda_z=0.05))
    smc: SMCGains = field(default_factory=lambda: SMCGains(lam=1.0, t=0.05, k=10.0))
    adaptation: AdaptationGains = field(default_factory=AdaptationGains)

    def __post_init__(self) -> None:
        if len(self.initial_depths) != self.graph.n_vehicles:
            raise ValueError(
                f"initial_depths: need {self.graph.n_vehicles} depths, "
                f"got {len(self.initial_depths)}"
            )
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise ValueError(f"duration: must be > 0 s, got {self.duration!r}")
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"dt: must be > 0 s, got {self.dt!r}")

    @property
    def n_steps(self) -> int:
        return round(self.duration / self.dt)

    @property
    def boundary_layer(self) -> float:
        """phi = k dt: below it the discrete switching term k sat(s/phi) overshoots s = 0."""
        return self.smc.k * self.dt

    def controllers(self, variants: bool = True) -> dict[str, SlidingModeController]:
        """The runs by name; ``variants=False``: the paper's four laws only."""
        model = self.nominal.pitch_model()
        bl = dataclasses.replace(self.smc, boundary_layer=self.boundary_layer)
        out: dict[str, SlidingModeController] = {
            "smc": SlidingModeController(model, depth=self.depth, smc=self.smc),
            "asmc": AdaptiveSlidingModeController(
                model, depth=self.depth, smc=self.smc, adaptation=self.adaptation
            ),
            "smc_boundary_layer": SlidingModeController(model, depth=self.depth, smc=bl),
            "asmc_boundary_layer": AdaptiveSlidingModeController(
                model, depth=self.depth, smc=bl, adaptation=self.adaptation
            ),
        }
        if variants and self.adaptation.adaptation_signal != "centralised":
            central = dataclasses.replace(self.adaptation, adaptation_signal="centralised")
            out["asmc_boundary_layer_centralised"] = AdaptiveSlidingModeController(
                model, depth=self.depth, smc=bl, adaptation=central
            )
        return out

    def initial_state(self) -> np.ndarray:
        x = level_flight_state(
            (self.graph.n_vehicles,), self.plant.cruise_speed, np.array(self.initial_depths)
        )
        x[..., THETA] = self.initial_pitch
        return x


def paper_config(setup: PaperSetup) -> EnvConfig:
    """The environment of ``setup``: its graph, true plant, initial state, desired depth,
    control step and duration (ideal links, no faults)."""
    return EnvConfig.from_kwargs(
        n_vehicles=setup.graph.n_vehicles, graph=setup.graph, vehicle=setup.plant,
        initial_depths=list(setup.initial_depths), initial_pitch=setup.initial_pitch,
        desired_depth=setup.desired_depth, control_dt=setup.dt, substeps=setup.substeps,
        episode_duration=setup.duration,
    )


def setup_policies(setup: PaperSetup, core: FleetCore, variants: bool = True
                   ) -> dict[str, Any]:
    """The controllers of :meth:`PaperSetup.controllers` as the scripted policies of the
    environment (``baselines``), with the setup's gains and the nominal model."""
    from baselines.scripted import ASMCPolicy, SMCPolicy  # top level: imported when run

    kw: dict[str, Any] = {"model": setup.nominal, "layout": core.layout, "dt": setup.dt,
          "rudder_limit": float(np.min(core.rudder_limit)), "depth": setup.depth}
    out: dict[str, Any] = {}  # name -> baselines.scripted.ScriptedPolicy
    for name, ctrl in setup.controllers(variants).items():
        if isinstance(ctrl, AdaptiveSlidingModeController):
            central = ctrl.adaptation.adaptation_signal == "centralised"
            out[name] = ASMCPolicy(
                **kw, smc=ctrl.smc, adaptation=ctrl.adaptation,
                follower_laplacian=setup.graph.normalized_laplacian[1:, 1:] if central else None,
            )
        else:
            out[name] = SMCPolicy(**kw, smc=ctrl.smc)
    return out


#: The controller signals the figures show, from each policy's ``last_batch_terms``.
_SIGNALS = ("depth_error", "pitch_error", "surface", "theta_d", "theta_f")


def run_paper(setup: PaperSetup | None = None, *, variants: bool = True,
              grouped: bool = True, backend: str = "auto") -> dict[str, Trajectory]:
    """Run every controller of the setup on the same plant; trajectories by name.

    The controllers fly as the scripted policies of the environment, each in one world
    of one batched :class:`~auv_coord_env.envs.core.FleetCore` (the rollout path of the
    benchmark: :func:`~.rollout.rollout`).  ``grouped`` (default): the worlds' policies
    fly as one batched controller (``baselines.scripted.GroupedSMCPolicy``, per-world
    gains); False: each policy on its own world (:class:`~.rollout.PerWorld`), the
    same runs (``tests/test_reproduce.py``) at about twice the cost.  ``backend``: the
    grouped controller's step, compiled (``"auto"`` with numba, :mod:`~auv_coord_env.
    control.compiled`) or ``"numpy"`` (the reference, ~2.5x slower here)."""
    from baselines.scripted import GroupedSMCPolicy  # top level: imported when run

    setup = setup or PaperSetup()
    probe = FleetCore(paper_config(setup), n_worlds=1)
    policies = setup_policies(setup, probe, variants)
    core = FleetCore(paper_config(setup), n_worlds=len(policies))
    fleet: GroupedSMCPolicy | PerWorld
    if grouped:
        group = GroupedSMCPolicy(list(policies.values()), backend=backend)
        fleet = group

        def signals() -> dict[str, np.ndarray]:
            terms = group.last_batch_terms
            return {k: np.asarray(getattr(terms, k)) for k in _SIGNALS}
    else:
        fleet = PerWorld(list(policies.values()))

        def signals() -> dict[str, np.ndarray]:
            terms = [p.last_batch_terms for p in policies.values()]
            return {k: np.concatenate([np.asarray(getattr(t, k)) for t in terms])
                    for k in _SIGNALS}

    ro = rollout(core, fleet, None, record_state=True, extras=signals)
    out = {}
    for b, name in enumerate(policies):
        ep = ro.episode(b)
        if ep.termination_reason is not None:
            raise RuntimeError(f"{name}: the run ended at step {ep.steps} "
                               f"({ep.termination_reason}); the reproduction needs all of it")
        assert ep.x is not None
        out[name] = Trajectory(t=ep.t, x=ep.x, rudder=ep.rudder, command=ep.command,
                               desired_depth=ep.desired_depth,
                               **{k: ep.extras[k] for k in _SIGNALS})
    return out


#: The initial pitch of the reaching-phase runs [rad] and their duration [s].
INITIAL_PITCH = math.radians(5.0)
INITIAL_PITCH_DURATION = 30.0


def run_initial_pitch(setup: PaperSetup | None = None, *, pitch: float = INITIAL_PITCH,
                      duration: float = INITIAL_PITCH_DURATION) -> dict[str, Trajectory]:
    """The paper's four laws started at pitch ``pitch`` [rad] (level otherwise).

    The reference filter (26) starts at theta_d = 0, so the coordinated pitch error
    of the vehicle that hears v0 starts at ``pitch`` and its surface at
    ``lambda * pitch``: a reaching phase to time (the default start has S(0) = 0).
    """
    setup = dataclasses.replace(setup or PaperSetup(), initial_pitch=pitch, duration=duration)
    return run_paper(setup, variants=False)


def reaching_time(t: np.ndarray, s: np.ndarray, band: float) -> float | None:
    """First time at which every sliding surface has entered ``|s_i| <= band`` [s]: the
    largest over vehicles of each one's first sample inside (0 for a vehicle that
    starts inside); None if one never enters.  Unlike the settling time it does not
    ask the surface to stay inside (a sampled ``sgn`` law chatters out again)."""
    inside = np.abs(np.asarray(s)) <= band  # (T, N)
    if not inside.any(axis=0).all():
        return None
    return round(float(np.max(np.asarray(t)[inside.argmax(axis=0)])), 9)


def trajectory_metrics(tr: Trajectory, rudder_limit: float) -> dict:
    """The metrics of metrics.json for one run (see :func:`metrics.rollout_metrics`)."""
    out = metrics.rollout_metrics(
        tr.t, tr.depth, tr.desired_depth, tr.pitch, tr.rudder, tr.surface,
        settle_band=0.2, surface_band=0.02, delta_max=rudder_limit,
    )
    out["finite"] = bool(np.all(np.isfinite(tr.x)))
    return out


LABELS = {
    "smc": "SMC (paper gains, sgn)",
    "asmc": "Adaptive SMC (paper gains, sgn)",
    "smc_boundary_layer": "SMC, boundary layer",
    "asmc_boundary_layer": "Adaptive SMC, boundary layer",
    "asmc_boundary_layer_centralised": "Adaptive SMC, boundary layer, (L^-T S)_i",
    "smc-bl": "SMC, boundary layer",
    "asmc-bl": "Adaptive SMC, boundary layer",
    "pid": "Cascaded PID",
}

FIGURES = (
    ("fig4_depth", "Depth z_i", "depth [m]", lambda tr: tr.depth),
    ("fig5_pitch", "Pitch theta_i", "pitch [deg]", lambda tr: np.degrees(tr.pitch)),
    ("fig6_rudder", "Rudder delta_i", "rudder [deg]", lambda tr: np.degrees(tr.rudder)),
    ("fig7_sliding_surface", "Sliding surface s_i, eq. (33)", "s [rad/s]", lambda tr: tr.surface),
    ("fig8_depth_error", "Coordinated depth error, eq. (15)", "z_tilde [m]",
     lambda tr: tr.depth_error),
    ("fig9_pitch_error", "Coordinated pitch error, eq. (27)", "e [deg]",
     lambda tr: np.degrees(tr.pitch_error)),
)


def minmax_indices(bucket: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The indices, ascending, of each bucket's first, minimum, maximum and last sample
    of ``y``; ``bucket``: each sample's bucket, an integer array, non-decreasing (a
    bucket's samples are contiguous) and finite ``y`` (see :func:`minmax_decimate`)."""
    bucket, y = np.asarray(bucket), np.asarray(y)
    n = len(y)
    if n == 0:
        return np.zeros(0, np.int64)
    starts = np.flatnonzero(np.r_[True, bucket[1:] != bucket[:-1]])
    ends = np.r_[starts[1:], n] - 1
    order = np.lexsort((y, bucket))  # by bucket, then by value: a bucket's min first
    return np.unique(np.concatenate([starts, ends, order[starts], order[ends]]))


def minmax_decimate(x: np.ndarray, y: np.ndarray, n_buckets: int
                    ) -> tuple[np.ndarray, np.ndarray]:
    """The samples of the line ``(x, y)`` that draw its envelope at ``n_buckets`` columns.

    Why: the ``sgn`` laws' rudder, surfaces and errors chatter from sample to sample, so
    matplotlib's path simplification cannot shorten their 6,000-sample lines and Agg
    rasterises every up-and-down stroke, most of them over the same pixel column.  Min-max
    decimation (the usual technique of plotting tools for dense signals) splits the x
    range ``[x[0], x[-1]]`` into ``n_buckets`` equal buckets and keeps, in each, the first,
    the minimum, the maximum and the last sample, in their time order
    (:func:`minmax_indices`).  Where the buckets are the pixel columns (as
    :func:`plot_figures` makes them) the drawn line covers the same columns over the same
    vertical extent (each column's min and max, and the original segments between
    neighbouring columns, from last to first); only the overdraw inside a column goes.

    ``x`` must be non-decreasing.  The line is returned unchanged (the same arrays) where
    it has at most ``4 * n_buckets`` samples (nothing to gain), where a value is not
    finite (NaN has no min/max order) or where ``x`` spans no range."""
    x, y = np.asarray(x), np.asarray(y)
    if x.ndim != 1 or x.shape != y.shape:
        raise ValueError(f"minmax_decimate: x and y must be 1-D of one length, got "
                         f"{x.shape} and {y.shape}")
    if n_buckets < 1:
        raise ValueError(f"minmax_decimate: n_buckets must be >= 1, got {n_buckets}")
    if len(x) <= 4 * n_buckets or not (np.isfinite(x).all() and np.isfinite(y).all()):
        return x, y
    span = float(x[-1] - x[0])
    if not span > 0:
        return x, y
    bucket = np.minimum(((x - x[0]) * (n_buckets / span)).astype(np.int64), n_buckets - 1)
    keep = minmax_indices(bucket, y)
    return x[keep], y[keep]


def _decimate_lines(fig: Any, dpi: float) -> None:
    """Min-max decimate every dense line of ``fig`` to the pixel columns it is drawn in
    at ``dpi`` (:func:`minmax_indices`, one bucket per column).  Call it after the
    layout, which fixes the axes' positions: the kept samples include each line's
    endpoints and its min and max, so the autoscaled limits stay as they were."""
    for ax in fig.axes:
        ax.get_xlim()  # settles a pending autoscale: transData is final
        for line in ax.get_lines():
            x = np.asarray(line.get_xdata(orig=True), float)
            y = np.asarray(line.get_ydata(orig=True), float)
            if x.ndim != 1 or x.shape != y.shape or len(x) < 8:
                continue
            if not (np.isfinite(x).all() and np.isfinite(y).all()):
                continue
            px = ax.transData.transform(np.column_stack([x, y]))[:, 0] * (dpi / fig.dpi)
            column = np.floor(px).astype(np.int64)
            if np.any(np.diff(column) < 0):  # x not increasing on screen: leave it
                continue
            keep = minmax_indices(column, y)
            if len(keep) < len(x):
                line.set_data(x[keep], y[keep])


#: The resolution of the figures [dots per inch].
FIGURE_DPI = 110

#: plot_figures' subplot margins (figure fractions), for one row and for two.
_MARGINS = {
    False: {"left": 0.09, "right": 0.985, "bottom": 0.15, "top": 0.82, "wspace": 0.06,
            "hspace": 0.2},
    True: {"left": 0.09, "right": 0.985, "bottom": 0.08, "top": 0.9, "wspace": 0.06,
           "hspace": 0.16},
}


def plot_figures(runs: dict[str, Trajectory], out: Path,
                 names: Sequence[str] | None = None, *, decimate: bool = True) -> list[Path]:
    """Figures 4-9: SMC | adaptive SMC side by side; row 2 the boundary-layer variant.

    ``names``: only these figures (file stems of :data:`FIGURES`); all if None.
    ``decimate``: draw each dense line through min-max decimation with one bucket per
    pixel column it spans (:func:`minmax_decimate`: the same envelope at the figure's
    resolution, from at most 4 samples a column); False: every sample."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid = [["smc", "asmc"], ["smc_boundary_layer", "asmc_boundary_layer"]]
    grid = [[k for k in row if k in runs] for row in grid]
    grid = [row for row in grid if row] or [[k] for k in runs]  # other runs: one column
    ncols = max(len(row) for row in grid)
    paths = []
    for fname, title, ylabel, signal in FIGURES:
        if names is not None and fname not in names:
            continue
        fig, axes = plt.subplots(
            len(grid), ncols, figsize=(5.5 * ncols + 0.5, 3.4 * len(grid)), sharex=True,
            sharey="row", squeeze=False,
        )
        for r, row in enumerate(grid):
            for c, key in enumerate(row):
                ax, tr = axes[r][c], runs[key]
                y = signal(tr)
                for i in range(y.shape[1]):
                    ax.plot(tr.t, y[:, i], lw=0.9, label=f"AUV {i + 1}")
                if fname == "fig4_depth":
                    ax.plot(tr.t, tr.desired_depth, "k--", lw=0.8, label="desired z_d")
                    if c == 0:  # shared y axis: invert once per row (depth points down)
                        ax.invert_yaxis()
                # y given: no automatic title placement (it measures every tick box; the
                # axes have no top decorations for the title to clear)
                ax.set_title(LABELS.get(key, key), fontsize=10, y=1.0)
                if c == 0:  # a row shares its y axis
                    ax.set_ylabel(ylabel)
                ax.grid(alpha=0.3)
                if r == len(grid) - 1:
                    ax.set_xlabel("time [s]")
            axes[r][0].legend(fontsize=8, loc="best")
        fig.suptitle(f"{title} (Wang & Zhang 2018, Fig. {fname[3]})")
        # Fixed margins, not tight_layout: every figure has the same grid and labels,
        # and tight_layout's measuring pass (it lays out every tick and text once
        # before the drawing does it again) was ~40 % of a figure's cost.
        fig.subplots_adjust(**_MARGINS[len(grid) > 1])
        if decimate:
            _decimate_lines(fig, FIGURE_DPI)
        path = out / f"{fname}.png"
        atomic_savefig(fig, path, dpi=FIGURE_DPI)
        plt.close(fig)
        paths.append(path)
    return paths


def format_table(results: dict[str, dict]) -> str:
    """A short fixed-width table of the main metrics."""
    cols = [
        ("final_depth_error_m", "final|dz| m", "{:.3f}"),
        ("depth_settling_time_s", "settle s", "{:.1f}"),
        ("surface_convergence_time_s", "s-conv s", "{:.1f}"),
        ("final_pitch_deg", "pitch deg", "{:.3f}"),
        ("max_abs_rudder_deg", "max|d| deg", "{:.2f}"),
        ("rudder_sign_changes", "sign chg", "{:d}"),
        ("depth_iae_m_s", "IAE m s", "{:.1f}"),
    ]
    width = max([22, *(len(name) + 2 for name in results)])
    head = f"{'controller':<{width}}" + "".join(f"{h:>13}" for _, h, _ in cols)
    lines = [head, "-" * len(head)]
    for name, m in results.items():
        cells = [("-" if m[k] is None else f.format(m[k])) for k, _, f in cols]
        lines.append(f"{name:<{width}}" + "".join(f"{c:>13}" for c in cells))
    return "\n".join(lines)


def initial_pitch_metrics(tr: Trajectory, rudder_limit: float, band: float = 0.02) -> dict:
    """:func:`trajectory_metrics` plus the surfaces' reaching time and start value."""
    out = trajectory_metrics(tr, rudder_limit)
    out["surface_reaching_time_s"] = reaching_time(tr.t, tr.surface, band)
    out["max_abs_initial_surface"] = float(np.max(np.abs(tr.surface[0])))
    return out


def write_outputs(runs: dict[str, Trajectory], setup: PaperSetup, out: Path,
                  pitch_runs: dict[str, Trajectory] | None = None, *,
                  figures: Sequence[str] | None = None) -> dict:
    """metrics.json and the figures ``figures`` (:func:`plot_figures`' ``names``) in
    ``out``; the metrics of ``runs`` by name."""
    out.mkdir(parents=True, exist_ok=True)
    limit = setup.plant.rudder_limit
    results = {name: trajectory_metrics(tr, limit) for name, tr in runs.items()}
    doc = {
        "smc": results["smc"],
        "asmc": results["asmc"],
        "variants": {k: v for k, v in results.items() if k not in ("smc", "asmc")},
        "setup": {
            "graph": "figure1",
            "initial_depths_m": list(setup.initial_depths),
            "desired_depth_m": setup.desired_depth,
            "duration_s": setup.duration,
            "control_dt_s": setup.dt,
            "substeps": setup.substeps,
            "gains": {
                "lambda_z": setup.depth.lambda_z, "phi_z": setup.depth.phi_z,
                "omega_theta": setup.depth.omega_theta, "lambda": setup.smc.lam,
                "k": setup.smc.k, "t": setup.smc.t, "N": setup.smc.n,
                "boundary_layer_variant": setup.boundary_layer,
                "adaptation": {
                    "k1": list(setup.adaptation.k1), "k2": setup.adaptation.k2,
                    "k3": setup.adaptation.k3, "signal": setup.adaptation.adaptation_signal,
                },
            },
            "rudder_limit_deg": math.degrees(limit),
            "model_uncertainty": {
                "scale_factors": MODEL_UNCERTAINTY, "plant_x_g_m": TRIM_OFFSET_X_G,
            },
            "plant_pitch_model": setup.plant.pitch_model().__dict__,
            "nominal_pitch_model": setup.nominal.pitch_model().__dict__,
        },
    }
    if pitch_runs:
        first = next(iter(pitch_runs.values()))
        doc["initial_pitch"] = {
            "pitch_deg": math.degrees(float(first.pitch[0, 0])),
            "duration_s": float(first.t[-1]),
            "surface_band": 0.02,
            "runs": {name: initial_pitch_metrics(tr, limit) for name, tr in pitch_runs.items()},
        }
    atomic_write_text(out / "metrics.json", json.dumps(doc, indent=2))
    plot_figures(runs, out, figures)
    return results


def _free_core() -> bool:
    """Whether a second core is free for the figure worker: two usable cores or more and
    at most ``cores - 2`` other runnable tasks.  On Linux the count is the kernel's
    number of runnable tasks now (``/proc/loadavg``, less this process); elsewhere the
    1-minute load average (which still counts a run that has just ended, e.g. the one
    before in a shell loop).  False where neither is known."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not on every platform
        cores = os.cpu_count() or 1
    others: float
    try:
        with open("/proc/loadavg", encoding="ascii") as fh:
            others = int(fh.read().split()[3].split("/")[0]) - 1
    except (OSError, ValueError, IndexError):
        try:
            others = os.getloadavg()[0]
        except (AttributeError, OSError):
            return False
    return cores >= 2 and others <= cores - 2


class _FigureWorker:
    """One spawned process beside the main one that draws some of the figures (about
    0.6 s each, mostly matplotlib's Python and Agg's rasterising).  Spawned, not forked:
    this process has BLAS and numba threads.  It imports matplotlib while the main
    process simulates, draws what :meth:`draw` sends, and ends without the interpreter's
    teardown (``os._exit``, after closing its files: ~0.5 s saved that the main process
    would otherwise wait for)."""

    def __init__(self) -> None:
        import multiprocessing

        ctx = multiprocessing.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_figure_process, args=(child,), daemon=True)
        self._proc.start()
        child.close()

    def draw(self, runs: dict[str, Trajectory], out: Path, names: Sequence[str]) -> None:
        self._conn.send((runs, out, list(names)))

    def result(self) -> None:
        """Wait for the figures; re-raises the worker's error."""
        try:
            error = self._conn.recv()
        except EOFError:
            raise RuntimeError("the figure worker ended without drawing "
                               f"(exit code {self._proc.exitcode})") from None
        if error is not None:
            raise error

    def close(self) -> None:
        self._conn.close()  # a worker still waiting for work sees EOF and ends
        self._proc.join(timeout=30)
        if self._proc.is_alive():  # pragma: no cover - a hung worker
            self._proc.kill()


def _figure_process(conn: Any) -> None:  # pragma: no cover - runs in the worker
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot  # the import is the point: done while waiting

    code = 0
    try:
        runs, out, names = conn.recv()
        try:
            plot_figures(runs, out, names)
            conn.send(None)
        except Exception as exc:  # reported in the main process
            conn.send(exc)
    except EOFError:  # the main process needed no figures from us
        pass
    except BaseException:
        code = 1
    finally:
        conn.close()
    os._exit(code)


def reproduce(
    out: str | Path, *, duration: float = 300.0, dt: float = 0.05, quiet: bool = False,
    parallel: bool | None = None,
) -> dict:
    """Run Section 5 and write figures 4-9 and metrics.json into ``out``.

    ``parallel``: a second (spawned) process loads matplotlib while this one simulates,
    then draws half the figures (the same files as ``parallel=False``).  None (default):
    only if a core is free (:func:`_free_core`: 2 usable cores or more and no more than
    ``cores - 2`` other runnable tasks): the worker's own imports cost about 1.5 s of CPU,
    which a busy machine pays in wall time."""
    setup = PaperSetup(duration=duration, dt=dt)
    if parallel is None:  # a second process pays only with a free core
        parallel = _free_core()
    worker = _FigureWorker() if parallel else None
    try:
        runs = run_paper(setup)
        names = [f[0] for f in FIGURES]
        there = names[: len(names) // 2] if worker is not None else []
        Path(out).mkdir(parents=True, exist_ok=True)
        if worker is not None:
            worker.draw(runs, Path(out), there)
        pitch_runs = run_initial_pitch(setup, duration=min(duration, INITIAL_PITCH_DURATION))
        results = write_outputs(runs, setup, Path(out), pitch_runs,
                                figures=[n for n in names if n not in there])
        if worker is not None:
            worker.result()
    finally:
        if worker is not None:
            worker.close()
    if not quiet:
        print(format_table(results))
        print(f"\nstarted at {math.degrees(INITIAL_PITCH):g} deg pitch (metrics.json "
              "'initial_pitch'): surfaces first inside |s| <= 0.02 after "
              + ", ".join(f"{k} {reaching_time(tr.t, tr.surface, 0.02):.2f} s"
                          for k, tr in pitch_runs.items()))
        print(f"\nwrote {Path(out) / 'metrics.json'} and fig4..fig9 PNGs")
    return results
