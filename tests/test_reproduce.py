"""Section 5 reproduction: physical facts, not the paper's numbers."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from auv_coord_env.cli import main
from auv_coord_env.control import AdaptationGains
from auv_coord_env.dynamics import PAPER_AUV
from auv_coord_env.experiments.reproduce import (
    PaperSetup,
    reaching_time,
    run_paper,
    uncertain_plant,
)

METRIC_KEYS = {
    "final_depth_error_m", "depth_settling_time_s", "surface_convergence_time_s",
    "final_pitch_deg", "max_abs_rudder_deg", "rudder_sign_changes", "depth_iae_m_s",
}


@pytest.fixture(scope="module")
def reproduction(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduction")
    assert main(["reproduce", "--out", str(out), "--quiet"]) == 0
    return out, json.loads((out / "metrics.json").read_text())


def test_outputs_are_written(reproduction):
    out, doc = reproduction
    for name in ("fig4_depth", "fig5_pitch", "fig6_rudder", "fig7_sliding_surface",
                 "fig8_depth_error", "fig9_pitch_error"):
        path = out / f"{name}.png"
        assert path.exists() and path.stat().st_size > 10_000, name
    assert {"smc", "asmc"} <= set(doc)
    for key in ("smc", "asmc"):
        assert METRIC_KEYS <= set(doc[key])
    assert doc["setup"]["duration_s"] >= 200


def test_no_nan_and_rudder_within_limit(reproduction):
    _, doc = reproduction
    runs = {"smc": doc["smc"], "asmc": doc["asmc"], **doc["variants"]}
    for name, m in runs.items():
        assert m["finite"], name
        assert m["max_abs_rudder_deg"] <= 15.0 + 1e-9, name


def test_adaptive_smc_with_boundary_layer_brings_every_vehicle_to_20m(reproduction):
    # The physical claim of Sec. 5.  It holds for the adaptive SMC realised with a
    # boundary layer; the literal sgn law at a 20 Hz control rate does not meet it
    # (docs/reproduction.md gives the figures and the reason).
    _, doc = reproduction
    assert doc["variants"]["asmc_boundary_layer"]["final_depth_error_m"] < 0.1


def test_pitches_tend_to_zero_at_the_common_depth(reproduction):
    _, doc = reproduction
    assert doc["variants"]["asmc_boundary_layer"]["final_pitch_deg"] < 0.5


def test_the_proofs_centralised_signal_is_a_different_law_that_also_converges(reproduction):
    # (65) with the proof's sigma = (L^-T S)_i, solved over the fleet, against the
    # distributed default sigma = L^-1 S = xi: not the same law, both reach the depth.
    _, doc = reproduction
    local = doc["variants"]["asmc_boundary_layer"]
    central = doc["variants"]["asmc_boundary_layer_centralised"]
    assert central["final_depth_error_m"] < 0.1
    assert abs(central["depth_iae_m_s"] - local["depth_iae_m_s"]) > 1.0


def test_started_off_the_surface_every_law_reaches_it_within_a_second(reproduction):
    # Section 5's "12 s (SMC) / 6 s (adaptive SMC)": from a 5 deg pitch, S(0) != 0, and
    # the surfaces reach the 0.02 band in well under a second; the boundary layer keeps
    # them there, the sampled sgn law chatters out again.
    _, doc = reproduction
    block = doc["initial_pitch"]
    assert block["pitch_deg"] == pytest.approx(5.0)
    for name, m in block["runs"].items():
        assert m["max_abs_initial_surface"] > 0.05, name
        assert m["surface_reaching_time_s"] is not None and m["surface_reaching_time_s"] < 1.0
        assert m["finite"] and m["max_abs_rudder_deg"] <= 15.0 + 1e-9, name
    for name in ("smc_boundary_layer", "asmc_boundary_layer"):
        assert block["runs"][name]["surface_convergence_time_s"] < 1.0, name
    for name in ("smc", "asmc"):
        assert block["runs"][name]["surface_convergence_time_s"] is None, name


def test_reaching_time_is_the_last_first_entry():
    t = np.arange(5) * 0.5
    s = np.array([[0.1, 0.0], [0.05, 0.3], [0.01, 0.01], [0.5, 0.0], [0.0, 0.0]])
    assert reaching_time(t, s, 0.02) == 1.0  # vehicle 0 at t = 1.0, vehicle 1 at t = 0
    assert reaching_time(t, np.full((5, 2), 1.0), 0.02) is None


def test_the_plant_is_not_the_controllers_model():
    plant = uncertain_plant()
    nominal, true = PAPER_AUV.pitch_model(), plant.pitch_model()
    assert true.b == pytest.approx(0.8 * nominal.b)
    assert true.a1 == pytest.approx(1.2 * nominal.a1)
    assert true.a5 != 0.0 and nominal.a5 == 0.0
    assert math.isclose(plant.x_g, 0.01)


def test_distributed_surface_adaptation_removes_the_steady_state_error():
    # The truly distributed variant of (65): sigma_i = s_i (own surface) instead of
    # (L^-1 S)_i.  Under the stated model error it must still beat the fixed-gain SMC.
    setup = PaperSetup()
    bl = dataclasses.replace(setup.smc, boundary_layer=setup.boundary_layer)
    s = dataclasses.replace(setup, smc=bl, adaptation=AdaptationGains(adaptation_signal="surface"))
    runs = run_paper(s, variants=False)
    err = {k: np.abs(runs[k].depth[-1] - 20.0).max() for k in ("smc", "asmc")}
    assert err["asmc"] < 0.1, err
    assert err["smc"] > 0.2, err  # the model error leaves SMC off depth: a real comparison
    assert np.all(np.abs(runs["asmc"].rudder) <= PAPER_AUV.rudder_limit + 1e-12)


def test_reproduction_on_the_env_path_equals_the_controllers_alone():
    """run_paper flies the scripted policies through the env (rollout, one world each);
    the controllers run without the env (sim.closed_loop, the reference runner) give
    the same runs, the centralised variant and a non-zero initial pitch included."""
    from auv_coord_env.dynamics.plant import X, coefficients
    from auv_coord_env.sim.closed_loop import simulate
    from auv_coord_env.sim.schedule import DepthSchedule

    setup = dataclasses.replace(PaperSetup(), duration=10.0, initial_pitch=math.radians(5.0))
    runs = run_paper(setup)
    assert len(runs) == 5
    plant = coefficients(setup.plant)
    sched = DepthSchedule.constant(setup.desired_depth)
    for name, ctrl in setup.controllers().items():
        alone = simulate(ctrl, setup.graph, plant, setup.initial_state(), sched,
                         dt=setup.dt, substeps=setup.substeps, n_steps=setup.n_steps)
        # the env spaces the vehicles along track (x = -(i-1) 20 m); nothing depends on x
        np.testing.assert_allclose(np.delete(runs[name].x, X, axis=-1),
                                   np.delete(alone.x, X, axis=-1), rtol=0, atol=1e-12)
        for field in ("rudder", "command", "surface", "theta_d", "theta_f",
                      "depth_error", "pitch_error"):
            np.testing.assert_allclose(getattr(runs[name], field), getattr(alone, field),
                                       rtol=0, atol=1e-12, err_msg=f"{name}.{field}")
    # the variants really differ (each world flew its own controller)
    assert not np.allclose(runs["smc"].rudder, runs["smc_boundary_layer"].rudder)
    assert not np.allclose(runs["asmc_boundary_layer"].x,
                           runs["asmc_boundary_layer_centralised"].x)


@pytest.mark.parametrize("case", ["paper", "initial_pitch", "surface_anti_windup_deadzone"])
def test_grouped_controllers_fly_the_per_world_runs(case):
    """run_paper's default flies the worlds' policies as one batched controller with
    per-world gains (GroupedSMCPolicy); each world is the run of its own policy flown
    alone on its world (PerWorld), every recorded signal to 1e-12."""
    setup = dataclasses.replace(PaperSetup(), duration=20.0)
    variants = True
    if case == "initial_pitch":
        setup = dataclasses.replace(setup, initial_pitch=math.radians(5.0))
    elif case == "surface_anti_windup_deadzone":  # the adaptation branches the paper's skip
        variants = False
        setup = dataclasses.replace(setup, adaptation=AdaptationGains(
            adaptation_signal="surface", anti_windup_limit=math.radians(5.0),
            adaptation_deadzone=2e-4))
    grouped = run_paper(setup, variants=variants)
    alone = run_paper(setup, variants=variants, grouped=False)
    assert list(grouped) == list(alone) and len(grouped) == (5 if variants else 4)
    for name in alone:
        for field in ("x", "rudder", "command", "surface", "theta_d", "theta_f",
                      "depth_error", "pitch_error"):
            np.testing.assert_allclose(getattr(grouped[name], field),
                                       getattr(alone[name], field), rtol=0, atol=1e-12,
                                       err_msg=f"{name}.{field}")
    # the worlds flew different laws (a group that ignored its per-world gains fails here)
    assert not np.allclose(grouped["smc"].rudder, grouped["smc_boundary_layer"].rudder)
    assert not np.allclose(grouped["asmc"].rudder, grouped["asmc_boundary_layer"].rudder)
    assert not np.allclose(grouped["smc_boundary_layer"].rudder,
                           grouped["asmc_boundary_layer"].rudder)


def test_a_group_needs_a_shared_model_and_depth_loop():
    from auv_coord_env.control.smc import (
        DepthLoopGains,
        GroupedSlidingModeController,
        SlidingModeController,
    )

    model = PAPER_AUV.pitch_model()
    with pytest.raises(ValueError, match="share"):
        GroupedSlidingModeController([
            SlidingModeController(model), SlidingModeController(
                model, depth=DepthLoopGains(lambda_z=0.1))])
    group = GroupedSlidingModeController([SlidingModeController(model)] * 2)
    with pytest.raises(ValueError, match="one world per"):
        group.reset((3, 3))


def test_the_figure_worker_draws_the_serial_figures(tmp_path):
    """reproduce() draws half the figures in a spawned process: the same files, byte for
    byte, as drawing them all here."""
    from auv_coord_env.experiments.reproduce import reproduce

    serial, parallel = tmp_path / "serial", tmp_path / "parallel"
    reproduce(serial, duration=10.0, quiet=True, parallel=False)
    reproduce(parallel, duration=10.0, quiet=True, parallel=True)
    names = sorted(p.name for p in serial.iterdir())
    assert len(names) == 7 and names == sorted(p.name for p in parallel.iterdir())
    for name in names:
        assert (serial / name).read_bytes() == (parallel / name).read_bytes(), name


def test_a_free_core_is_judged_by_the_runnable_tasks_now(monkeypatch, tmp_path):
    """reproduce()'s default: the figure worker only where a second core is free now
    (/proc/loadavg's runnable count, less this process), not by the 1-minute average."""
    import builtins
    import os

    from auv_coord_env.experiments import reproduce as rp

    real_open = builtins.open

    def loadavg(text):
        fake = tmp_path / "loadavg"
        fake.write_text(text)
        monkeypatch.setattr(builtins, "open", lambda p, *a, **k: real_open(
            fake if p == "/proc/loadavg" else p, *a, **k))

    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)
    loadavg("1.90 1.50 1.20 1/117 27453\n")  # the runs before, but only us runnable now
    assert rp._free_core()
    loadavg("0.10 0.10 0.10 2/117 27453\n")  # another task running beside us
    assert not rp._free_core()
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0}, raising=False)
    loadavg("0.00 0.00 0.00 1/117 27453\n")
    assert not rp._free_core()
