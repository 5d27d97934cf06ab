"""The speed benchmark's scripts (``benchmarks/bench_envs.py``, ``benchmarks/report.py``).

No timing is asserted here (speed targets live in ``benchmarks/RESULTS.md``); these
check that the scripts run, write what they promise, and that the report's verdicts
follow the measured numbers.
"""

from __future__ import annotations

import importlib.util
import itertools
import json
import re
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


def _load(name: str):
    if str(BENCH) not in sys.path:
        sys.path.insert(0, str(BENCH))  # bench_envs imports report as a sibling
    spec = importlib.util.spec_from_file_location(f"_bench_{name}", BENCH / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


def _summary_rows(text: str) -> dict[str, str]:
    """Summary table of RESULTS.md: first cell -> verdict cell."""
    part = text.split("## Summary against the targets", 1)[1].split("\n## ", 1)[0]
    rows = {}
    for line in part.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 6 and cells[0] not in ("target", "---"):
            rows[cells[0]] = cells[5]
    return rows


def test_report_verdicts_follow_the_committed_results(tmp_path):
    report = _load("report")
    results = json.loads((BENCH / "results.json").read_text())
    out = tmp_path / "RESULTS.md"
    report.write_report(results, out)
    rows = _summary_rows(out.read_text())
    (single,) = results["single"]
    verdict = next(v for k, v in rows.items() if k.startswith("env-steps/s vs MPE"))
    assert verdict.startswith("met") == (single["ratio"] >= 20.0), verdict
    assert f"{single['ratio']:.1f}x" in verdict
    (large,) = results["large"]
    verdict = next(v for k, v in rows.items() if k.startswith("agent-steps/s vs MPE"))
    assert verdict.startswith("met") == (large["ratio"] >= 200.0), verdict
    vec = [r for r in results["vector"] if r["label"] == "vector1024"]
    best = max(r["ours_agent_steps"] for r in vec)
    verdict = next(v for k, v in rows.items() if k.startswith("vector env, 1,024"))
    assert verdict.startswith("met") == (best >= 5e6), verdict
    serial = next(r for r in vec if "serial" in r["ours"] and "threads 1" in r["peer"])
    verdict = next(v for k, v in rows.items() if k.startswith("the same, one core each"))
    assert verdict.startswith("met") == (serial["ratio"] >= 6.0), verdict
    # the hand-written notes are included verbatim
    text = out.read_text()
    assert (BENCH / "PROFILING.md").read_text().strip() in text
    assert (BENCH / "NOTES.md").read_text().strip() in text


def test_report_flags_a_missed_target(tmp_path):
    report = _load("report")
    results = json.loads((BENCH / "results.json").read_text())
    (single,) = results["single"]
    single["ratio"] = 19.0  # a run below the target must read as missed
    out = tmp_path / "RESULTS.md"
    report.write_report(results, out)
    verdict = next(v for k, v in _summary_rows(out.read_text()).items()
                   if k.startswith("env-steps/s vs MPE"))
    assert verdict.startswith("**missed**") and "19.0x < 20x" in verdict


def test_bench_script_quick_run_writes_results(tmp_path):
    """A short run of two sections; the peers are timed when installed (the ``bench``
    extra), otherwise their rows say so."""
    pytest.importorskip("numba")
    bench = _load("bench_envs")
    bench.main(["--quick", "--sections", "single", "profile", "--repeats", "1",
                "--seconds", "0.05", "--out", str(tmp_path)])
    results = json.loads((tmp_path / "results.json").read_text())
    (row,) = results["single"]
    assert row["ours_env_steps"] > 0
    assert ("ratio" in row) == (bench.mpe_module()[0] is not None)
    phases = results["profile"]["paper (3 vehicles)"]
    assert set(phases) == {"numpy", "numba"}
    for pr in phases.values():
        assert pr["step_s"] > 0 and all(v > 0 for v in pr["phases_s"].values())
    text = (tmp_path / "RESULTS.md").read_text()
    assert "## One world, 3 agents" in text and re.search(r"python \d", text)


def test_pid_tv_pareto_no_pid_gain_set_is_both_as_smooth_and_as_fast_as_asmc_bl(capsys):
    """docs/training.md's reading of benchmarks/pid_tv_pareto.py: on ``paper`` no PID gain
    set of the grid has both a rudder TV and a depth IAE at or below ASMC-bl's, while
    the tuned default is faster than ASMC-bl (so the script measures a real trade-off)."""
    _load("pid_tv_pareto").main()
    ref, pid = _pareto_rows(capsys.readouterr().out)
    assert len(ref) == 1 and len(pid) == 15
    iae_ref, tv_ref = float(ref[0][3]), float(ref[0][4])
    assert float(pid[0][3]) < iae_ref  # the tuned defaults (first row)
    assert not [r for r in pid if float(r[3]) <= iae_ref and float(r[4]) <= tv_ref]


def test_pid_tv_pareto_asmc_trades_tv_for_speed_along_lambda_z(capsys):
    """``--asmc``: ASMC-bl's own depth gain buys speed with rudder TV, monotonically, and a
    narrower depth-loop saturation does not beat ASMC-bl; a slower pitch-reference filter
    (26) with a larger depth gain does, by a few per cent (docs/training.md)."""
    mod = _load("pid_tv_pareto")
    mod.asmc_front()
    rows = [[c.strip() for c in line.strip().strip("|").split("|")]
            for line in capsys.readouterr().out.splitlines()
            if line.startswith("| ") and not line.startswith("| lambda_z")]
    n_scaled, n_sat = len(mod.LAMBDA_Z), len(mod.SATURATED)
    scaled, saturated, filtered = (rows[:n_scaled], rows[n_scaled:n_scaled + n_sat],
                                   rows[n_scaled + n_sat:])
    assert len(filtered) == len(mod.OMEGA_SETS) and all("," in r[0] for r in saturated)
    assert sum("(ASMC-bl)" in r[0] for r in scaled) == 1
    iae, tv = [float(r[1]) for r in scaled], [float(r[2]) for r in scaled]
    # lambda_z ascending: IAE falls (to its floor) while TV rises
    assert all(b <= a + 1 for a, b in itertools.pairwise(iae)) and iae[-1] < iae[2] < iae[0]
    assert all(b > a for a, b in itertools.pairwise(tv))
    # docs/training.md's reading: no variant of the first two tables is at or below
    # ASMC-bl on both ...
    ref_iae, ref_tv = iae[2], tv[2]
    assert not [r for r in scaled + saturated if "(ASMC-bl)" not in r[0]
                and float(r[1]) <= ref_iae and float(r[2]) <= ref_tv]
    # ... the filter alone (lambda_z 0.05, omega_theta 0.4) trades speed for TV, and with
    # lambda_z 0.06 it is below ASMC-bl on both, by a few per cent only
    by = {r[0]: (float(r[1]), float(r[2])) for r in filtered}
    assert by["0.05, 0.4"][1] < ref_tv and by["0.05, 0.4"][0] > ref_iae
    lz06 = by["0.06, 0.4"]
    assert 0.85 * ref_iae < lz06[0] < ref_iae and 0.7 * ref_tv < lz06[1] < ref_tv


def test_pid_tv_pareto_open_loop_bound_lies_far_below_asmc_bl(capsys):
    """``--bound``: the L1-optimal open-loop rudder of the linearised plant, flown on the
    nonlinear plant, has both a lower TV and a far lower IAE than ASMC-bl on the same
    episode, also counting the first move from rest; the linear model predicts the
    nonlinear flight (small pitch), so the optimum is not an artefact of the model."""
    rows = _load("pid_tv_pareto").open_loop_bound(mus=(10000.0,))
    bound, ref = rows
    assert ref["mu"] is None and abs(ref["iae"] - 615) < 5  # the episode of the tables
    assert abs(bound["iae"] - bound["lin"]) < 0.02 * bound["lin"]
    assert bound["final"] < 0.05
    assert bound["tv"] < ref["tv"] and bound["tv_rest"] < ref["tv_rest"]
    assert bound["iae"] < 0.75 * ref["iae"]
    out = capsys.readouterr().out
    assert "| ASMC-bl (reference) |" in out and "| 10000 |" in out


@pytest.mark.slow
def test_pid_tv_pareto_goal_scenarios_of_the_retuned_asmc(capsys):
    """``--goal 0.06,0.4`` (docs/training.md): on the benchmark's episodes the retuned
    ASMC is below ASMC-bl on IAE and TV on the noise-free scenarios, and it reproduces the
    benchmark's ASMC-bl figures (paper: 653 m s, 1.20 deg)."""
    res = _load("pid_tv_pareto").goal_scenarios(0.06, 0.4)
    paper = res["paper"]
    assert abs(paper["iae_asmc_bl"] - 653) < 1 and abs(paper["tv_asmc_bl"] - 1.20) < 0.01
    for name in ("paper", "paper_uncertain"):
        r = res[name]
        assert r["iae_tuned"] < r["iae_asmc_bl"] and r["tv_tuned"] < r["tv_asmc_bl"]
    # the price: slower than ASMC-bl on the larger fault scenarios, and no better at
    # settling on cycles20_faults (a current, no integral action)
    assert res["chain5_faults"]["iae_tuned"] > res["chain5_faults"]["iae_asmc_bl"]
    assert res["cycles20_faults"]["success_tuned"] == 0.0


def _pareto_rows(out):
    rows = [[c.strip() for c in line.strip().strip("|").split("|")]
            for line in out.splitlines() if line.startswith("| ") and not line.startswith("| k_p")]
    return ([r for r in rows if r[0].startswith("ASMC-bl")],
            [r for r in rows if not r[0].startswith("ASMC-bl")])


@pytest.mark.slow
def test_pid_tv_pareto_decoupled_inner_gains_do_not_reach_asmc_bl_either(capsys):
    """The 100-set grid with k_theta and k_q chosen separately: its non-dominated sets
    still have no set at or below ASMC-bl on both IAE and TV (docs/training.md)."""
    _load("pid_tv_pareto").main(decoupled=True)
    ref, front = _pareto_rows(capsys.readouterr().out)
    assert len(ref) == 1 and len(front) >= 5
    iae_ref, tv_ref = float(ref[0][3]), float(ref[0][4])
    iae = [float(r[3]) for r in front]
    assert iae == sorted(iae) and iae[0] < iae_ref
    assert not [r for r in front if float(r[3]) <= iae_ref and float(r[4]) <= tv_ref]


def test_smooth_teacher_meets_both_noise_free_goals_without_messages(capsys):
    """benchmarks/smooth_teacher.py on ``paper`` (docs/training.md, "A teacher for it"):
    the prototype flies the fleet observation (no message channel) and its first set is
    below ASMC-bl's IAE and TV on the benchmark's episodes; the integral costs IAE there;
    the fast reference filter that ``cycles20_faults`` needs moves the rudder tens of
    times more than ASMC-bl's; the teacher's gain schedule (the last set) is below
    ASMC-bl on both, by a few per cent."""
    mod = _load("smooth_teacher")
    rows = mod.evaluate(["paper"])["paper"]
    by = dict(zip(mod.SETS, rows[1:]))
    ref, own, integral = rows[0], rows[1], rows[2]
    fast, nearest = by[(0.15, 2.0, 2.0, 0.001, 1.0)], rows[-1]  # the teacher's set
    assert len(mod.SETS[-1]) == 8  # a schedule
    assert abs(ref["iae"] - 653) < 1 and abs(ref["tv"] - 1.20) < 0.01  # the benchmark's
    assert own["iae"] < ref["iae"] and own["tv"] < ref["tv"] and own["success"] == 1.0
    assert own["iae"] < integral["iae"] < ref["iae"]
    assert fast["iae"] < 0.5 * ref["iae"] and fast["tv"] > 10 * ref["tv"]
    assert 0.9 * ref["iae"] < nearest["iae"] < ref["iae"]
    assert 0.8 * ref["tv"] < nearest["tv"] < ref["tv"]
    from baselines.smooth import TEACHER  # the last set is the DAgger teacher's

    depth, smc, smooth = TEACHER
    assert mod.SETS[-1] == (depth.lambda_z, depth.omega_theta, smc.boundary_layer, smooth.k_i,
                            smooth.integral_zone, smooth.fast_lambda_z,
                            smooth.fast_omega_theta, smooth.schedule_width)
    assert "| ASMC-bl (reference) | 653 |" in capsys.readouterr().out


@pytest.mark.slow
def test_smooth_teacher_needs_a_fast_reference_filter_on_cycles20(capsys):
    """The conflict docs/training.md names: on ``cycles20_faults`` no unscheduled set
    with the slow reference filter (omega_theta <= 0.5) settles, while the fast one (2
    rad/s) and the schedules do, faster than ASMC-bl; each chatters less than ASMC-bl."""
    mod = _load("smooth_teacher")
    rows = mod.evaluate(["cycles20_faults"])["cycles20_faults"]
    ref, by = rows[0], dict(zip(mod.SETS, rows[1:]))
    slow = [r for g, r in by.items() if len(g) == 5 and g[1] <= 0.5]
    settling = [r for g, r in by.items() if len(g) == 8 or g[1] >= 2.0]
    assert len(slow) == len(mod.SETS) - 4 and all(r["success"] <= 0.1 for r in slow)
    assert len(settling) == 4
    assert all(r["success"] >= 0.95 and r["iae"] < ref["iae"] for r in settling)
    assert all(r["tv"] < ref["tv"] for r in rows[1:])


def test_smooth_teacher_rejects_malformed_sets():
    mod = _load("smooth_teacher")
    with pytest.raises(Exception, match="LAMBDA_Z:OMEGA_THETA:PHI:K_I:ZONE"):
        mod._sets("0.06:0.4")
    with pytest.raises(Exception, match="MEMORYLESS"):
        mod._sets("0.055:0.33:2:0.002:1:0.1:1:1.2:2")
    assert mod._sets("0.055:0.33:2:0.002:1:0.1:1:1.2:1")[0][8] == 1.0


def test_smooth_teacher_memoryless_reference_loses_paper_uncertain(capsys):
    """The memoryless teacher (docs/training.md, "Why the clone's rudder is rough"):
    the same flight as the teacher on the nominal plant, but with +-20 % model error the
    reference filter's state is what keeps the pitch loop stiff: without it the episodes
    end (or miss the band)."""
    mod = _load("smooth_teacher")
    teacher = mod.SETS[-1]
    rows = mod.evaluate(["paper", "paper_uncertain"], [teacher, teacher + (1.0,)])
    paper, unc = rows["paper"], rows["paper_uncertain"]
    assert paper[2]["iae"] == pytest.approx(paper[1]["iae"], rel=1e-3)
    assert paper[2]["tv"] == pytest.approx(paper[1]["tv"], rel=1e-2)
    assert unc[1]["success"] == 1.0 and unc[1]["terminated"] == 0.0
    assert unc[2]["success"] < 0.5
    assert "memoryless" in capsys.readouterr().out


def test_dagger_oracle_feeds_the_teachers_filter_state(tmp_path, capsys):
    """benchmarks/dagger_oracle.py (docs/training.md, "Why the clone's rudder is rough"):
    the student's extra floats are the teacher's theta_d and rate before it acts, and the
    evaluation flies it beside the teacher on the benchmark's episodes."""
    pytest.importorskip("torch")
    pytest.importorskip("stable_baselines3")
    import numpy as np

    from auv_coord_env.envs.config import EnvConfig
    from auv_coord_env.envs.core import FleetCore
    from auv_coord_env.rl.dagger import DaggerSettings, train_dagger
    from baselines.smooth import make_teacher

    mod = _load("dagger_oracle")
    core = FleetCore(EnvConfig.from_kwargs(preset="paper", n_slots=3, message_dim=0,
                                           observation_memory="integral"), n_worlds=2)
    teacher = make_teacher(core)
    teacher.reset()
    res = core.reset(np.random.default_rng(0))
    assert np.all(mod.reference_state(teacher, res.obs) == 0.0)
    for _ in range(20):
        res = core.step(teacher(res.obs)[..., :1])
    st = teacher.batch_controller.state
    np.testing.assert_allclose(mod.reference_state(teacher, res.obs),
                               np.stack([st.theta_d, st.theta_d_rate], -1) * mod.FEATURE_SCALE)
    assert np.abs(st.theta_d).max() > 0
    tiny = DaggerSettings(iterations=1, configs_per_iter=1, worlds=2, episode_duration=2.0,
                          epochs=1, polish_epochs=0, subsample=4, randomise=False,
                          teacher="smooth")
    train_dagger(tiny, tmp_path / "run", features=mod.reference_state, extra_dim=2)
    table = mod.evaluate(str(tmp_path / "run"), ["paper"], episodes=1)
    row = table["paper"]
    assert set(row) == {"oracle_student", "teacher", "asmc_bl"}
    for r in row.values():
        assert set(r) == {"iae", "tv", "success", "terminated"} and r["iae"] > 0
    assert "goals" in capsys.readouterr().out
