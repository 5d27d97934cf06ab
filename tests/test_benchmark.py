"""Benchmark and robustness sweep: files, seeding, aggregation, names (docs/benchmark.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv_coord_env import metrics
from auv_coord_env.cli import main
from auv_coord_env.envs.config import EnvConfig
from auv_coord_env.experiments import benchmark as bm
from auv_coord_env.experiments import robustness as rb

POLICIES = ["smc", "smc-bl", "asmc-bl", "pid"]
SCENARIOS = ["paper", "chain5"]
K = 3
DURATION = 8.0  # s: 160 control steps, enough for every code path


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    result = bm.run_benchmark(POLICIES, SCENARIOS, episodes=K, seed=7, out=out,
                              duration=DURATION, plot_episodes=2)
    return out, result


def test_a_row_for_every_policy_scenario_and_episode(run):
    out, result = run
    rows = bm.read_results(out / "results.csv")
    keys = [(r["policy"], r["scenario"], r["episode"]) for r in rows]
    assert sorted(keys) == sorted((p, s, e) for p in POLICIES for s in SCENARIOS
                                  for e in range(K))
    assert list(rows[0]) == list(bm.CSV_COLUMNS)
    for r in rows:
        assert r["steps"] == round(DURATION / 0.05) and r["duration_s"] == DURATION
        assert r["success"] in (0, 1) and r["settled"] in (0, 1) and r["terminated"] in (0, 1)
    for name in ("summary.md", "summary.json", "depth_paper.png", "depth_chain5.png",
                 "depth_overlay_paper.png", "depth_overlay_chain5.png",
                 *(f"bar_{m.column}.png" for m in bm.METRICS)):
        assert (out / name).stat().st_size > 0, name
    md = (out / "summary.md").read_text()
    assert all(f"`{p}`" in md for p in POLICIES) and "## chain5" in md
    assert len(result.logs[("paper", "pid")]) == 2  # plot_episodes


def test_same_seed_gives_the_identical_csv(run, tmp_path):
    out, _ = run
    bm.run_benchmark(POLICIES, SCENARIOS, episodes=K, seed=7, out=tmp_path, duration=DURATION)
    assert (tmp_path / "results.csv").read_bytes() == (out / "results.csv").read_bytes()
    other = bm.run_benchmark(["pid"], ["paper"], episodes=K, seed=8, duration=DURATION)
    mine = [r for r in run[1].rows if r["policy"] == "pid" and r["scenario"] == "paper"]
    assert [r["seed"] for r in other.rows] != [r["seed"] for r in mine]
    assert [r["initial_depths_m"] for r in other.rows] != [r["initial_depths_m"] for r in mine]


def test_every_policy_sees_the_same_initial_depths(run):
    _, result = run
    by_episode: dict = {}
    for r in result.rows:
        by_episode.setdefault((r["scenario"], r["episode"]), set()).add(
            (r["seed"], r["initial_depths_m"]))
    assert all(len(v) == 1 for v in by_episode.values())
    for sc in SCENARIOS:  # and the episodes differ (depths drawn from a range)
        assert len({next(iter(by_episode[(sc, e)])) for e in range(K)}) == K
    z0 = [float(v) for v in next(iter(by_episode[("paper", 0)]))[1].split(";")]
    assert all(5.0 <= z < 15.0 for z in z0)


def test_episode_seed_replays_the_env_episode():
    pytest.importorskip("pettingzoo")
    from auv_coord_env import parallel_env

    logs = bm.run_episodes("pid", "paper", 2, seed=3)
    for e, log in enumerate(logs):
        assert log.seed == bm.episode_seed(3, "paper", e)
        env = parallel_env(preset="paper", initial_depth_range=[5.0, 15.0], dtype="float64")
        obs, _ = env.reset(seed=log.seed)
        np.testing.assert_array_equal([o[0] for o in obs.values()], log.initial_depths)


@pytest.mark.parametrize(("scenario", "policy", "duration"), [
    ("paper", "asmc-bl", 5.0),
    ("paper_faults", "pid", 20.0),      # delay, loss, outage, current, noise
    ("paper_uncertain", "smc-bl", 5.0),
    ("chain5_faults", "asmc-bl", 20.0),  # + Gilbert-Elliott, mismatch, switching
])
def test_batched_and_one_world_runs_agree(scenario, policy, duration):
    """The batched run (K worlds, one generator per world) flies the one-at-a-time
    episodes: the same initial depths and fault draws, every metric to 1e-9."""
    sc = bm.resolve_scenario(scenario).with_duration(duration)
    a = bm.run_episodes(policy, sc, 3, seed=1, batch=True)
    b = bm.run_episodes(policy, sc, 3, seed=1, batch=False)
    assert len(a) == len(b) == 3
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.initial_depths, y.initial_depths)
        assert x.termination_reason == y.termination_reason and x.steps == y.steps
        np.testing.assert_allclose(x.depth, y.depth, rtol=0, atol=1e-9)
        np.testing.assert_allclose(x.rudder, y.rudder, rtol=0, atol=1e-12)
        limit = min(v.rudder_limit for v in sc.config.vehicles)
        ma, mb = bm.episode_metrics(x, limit), bm.episode_metrics(y, limit)
        assert ma.keys() == mb.keys() and len(ma) > 5
        for key, va in ma.items():
            if isinstance(va, float):
                assert va == pytest.approx(mb[key], rel=0, abs=1e-9), key
            else:
                assert va == mb[key], key
    # the episodes differ from each other (each world really has its own draws)
    assert not np.allclose(a[0].depth, a[1].depth)


def test_scenario_depths_keep_the_paper_depths():
    sc = bm.resolve_scenario("paper", initial_depth_range=None)
    (log,) = bm.run_episodes("pid", sc.with_duration(1.0), 1)
    np.testing.assert_array_equal(log.initial_depths, [10.0, 12.0, 8.0])
    sc = bm.resolve_scenario("paper_uncertain")
    assert sc.model is not None and sc.config.vehicles[0] != sc.model


def test_summary_interval_is_mean_ci_of_the_csv_column(run):
    out, _ = run
    rows = bm.read_results(out / "results.csv")
    import json

    summary = json.loads((out / "summary.json").read_text())["summary"]
    assert bm.PROPORTION_COLUMNS == ("success", "settled", "terminated")
    for sc in SCENARIOS:
        for pol in POLICIES:
            mine = [r for r in rows if r["scenario"] == sc and r["policy"] == pol]
            for m in bm.METRICS:
                values = [r[m.column] for r in mine]
                stat = summary[sc][pol][m.column]
                if all(v is None for v in values):
                    assert stat["n"] == 0
                    continue
                if m.proportion:  # the 0/1 columns: Wilson bounds, no symmetric half-width
                    pc = metrics.proportion_ci(values)
                    assert stat == {"mean": pc.mean, "half_width": None, "low": pc.low,
                                    "high": pc.high, "n": pc.n, "k": pc.k,
                                    "interval": "wilson"}
                    continue
                assert set(stat) == {"mean", "half_width", "n"}  # unchanged for old readers
                ci = metrics.mean_ci(values)
                assert stat["mean"] == ci.mean and stat["n"] == ci.n
                assert stat["half_width"] == ci.half_width or (
                    (math.isnan(ci.half_width) and stat["half_width"] is None)
                    or math.isnan(stat["half_width"]))


def test_summary_md_shows_rates_with_wilson_bounds(run):
    out, result = run
    md = (out / "summary.md").read_text()
    assert "95 % Wilson score interval" in md and "`100 % [72, 100]`" in md  # caption
    rates = [m.column for m in bm.METRICS if m.proportion]
    sections = {part.splitlines()[0]: part for part in md.split("\n## ")[1:]}
    for sc in SCENARIOS:
        for pol in POLICIES:
            row = next(line for line in sections[sc].splitlines()
                       if line.startswith(f"| `{pol}` |"))
            cells = [c.strip() for c in row.strip("|").split("|")][1:]  # after the policy
            by_col = dict(zip((m.column for m in bm.METRICS), cells))
            for col in rates:
                st = result.summary[sc][pol][col]
                assert by_col[col] == (f"{100 * st['mean']:.0f} % [{100 * st['low']:.0f}, "
                                       f"{100 * st['high']:.0f}]")
                assert "±" not in by_col[col]


def _log(depth, rudder, reason=None, dt=1.0):
    depth = np.asarray(depth, dtype=float)
    t = np.arange(depth.shape[0]) * dt
    zeros = np.zeros_like(depth)
    return bm.Episode(t=t, depth=depth, pitch=zeros, rudder=np.asarray(rudder, dtype=float),
                      command=zeros, z_tilde=zeros, pitch_error=zeros,
                      desired_depth=np.full(t.shape, 20.0), termination_reason=reason,
                      seed=0, initial_depths=depth[0], steps=depth.shape[0] - 1)


def test_metrics_and_aggregation_on_synthetic_trajectories():
    limit = math.radians(15.0)
    good = _log([[10, 20], [15, 20], [19.9, 20], [20.1, 20], [20.05, 20]],
                [[0.1, 0], [-0.1, 0], [0.1, 0], [0, 0], [0, 0]])
    m = bm.episode_metrics(good, limit)
    assert m["depth_iae_m_s"] == pytest.approx(7.5 + 2.55 + 0.1 + 0.075)
    assert m["depth_settling_time_s"] == 2.0
    assert m["overshoot_m"] == pytest.approx(0.1)
    assert m["final_depth_error_m"] == pytest.approx(0.05)
    assert m["rudder_effort_rad2_s"] == pytest.approx(0.025)
    assert m["rudder_total_variation_deg"] == pytest.approx(math.degrees(0.5))
    assert m["rudder_sign_changes"] == 2
    assert (m["success"], m["settled"], m["terminated"]) == (1, 1, 0)
    assert m["steps"] == 4 and m["duration_s"] == 4.0

    # inside the band at the end, but terminated early: neither success nor settled
    crashed = _log([[19.95, 20.0], [20.0, 20.0], [20.0, 20.1]], np.zeros((3, 2)), "max_pitch")
    c = bm.episode_metrics(crashed, limit)
    assert (c["success"], c["settled"], c["terminated"]) == (0, 0, 1)
    assert c["depth_settling_time_s"] is None and c["termination_reason"] == "max_pitch"
    # flown to the end but 1 m off: not a success, never settled
    off = _log([[15.0], [18.0], [19.0]], np.zeros((3, 1)))
    o = bm.episode_metrics(off, limit)
    assert (o["success"], o["settled"], o["terminated"]) == (0, 0, 0)

    rows = [dict(m, policy="p", scenario="s", episode=e) for e, m in enumerate((m, c, o))]
    s = bm.summarize(rows)["s"]["p"]
    assert s["episodes"] == 3
    assert s["success"]["mean"] == pytest.approx(1 / 3)
    assert s["settled"]["mean"] == pytest.approx(1 / 3)
    assert s["terminated"]["mean"] == pytest.approx(1 / 3)
    assert s["termination_reasons"] == {"max_pitch": 1}
    assert s["depth_settling_time_s"] == {"mean": 2.0, "half_width": s["depth_settling_time_s"]
                                          ["half_width"], "n": 1}
    # 1 of 3 at 95 %: Wilson bounds from the closed form
    # (2k + z^2 -+ z sqrt(z^2 + 4k(n-k)/n)) / (2(n + z^2)), z = 1.959963984540054
    z = 1.959963984540054
    root = z * math.sqrt(z * z + 4 * 1 * 2 / 3)
    low, high = (2 + z * z - root) / (2 * (3 + z * z)), (2 + z * z + root) / (2 * (3 + z * z))
    for col in ("success", "settled", "terminated"):
        assert s[col]["low"] == pytest.approx(low, rel=1e-12) == pytest.approx(0.0614919, abs=1e-7)
        assert s[col]["high"] == pytest.approx(high, rel=1e-12)
        assert (s[col]["n"], s[col]["k"], s[col]["half_width"]) == (3, 1, None)
    # all episodes agree: the interval still has width, and stays inside [0, 1]
    s = bm.summarize([dict(m, policy="p", scenario="s", episode=e) for e in range(10)])["s"]["p"]
    assert (s["success"]["mean"], s["success"]["high"]) == (1.0, 1.0)
    assert s["success"]["low"] == pytest.approx(0.7224672, abs=1e-7)
    assert (s["terminated"]["mean"], s["terminated"]["low"]) == (0.0, 0.0)
    assert s["terminated"]["high"] == pytest.approx(0.2775328, abs=1e-7)
    assert bm._fmt_ci(s["success"], "{:.2f}") == "100 % [72, 100]"
    assert bm._fmt_ci(s["terminated"], "{:.2f}") == "0 % [0, 28]"
    # an all-None 0/1 column (never produced by episode_metrics, but readable)
    empty = bm.summarize([{"policy": "p", "scenario": "s", "termination_reason": None,
                           **{m.column: None for m in bm.METRICS}}])["s"]["p"]["success"]
    assert (empty["mean"], empty["low"], empty["high"], empty["n"]) == (None, None, None, 0)
    assert bm._fmt_ci(empty, "{:.2f}") == "-"


def test_a_terminated_world_is_logged_until_its_end():
    cfg = EnvConfig.from_kwargs(preset="paper", initial_depths=[0.5, 1.0, 1.0],
                                desired_depth=0.0, episode_duration=20.0)
    sc = bm.BenchmarkScenario("shallow", cfg)
    (log,) = bm.run_episodes("pid", sc, 1)
    m = bm.episode_metrics(log, math.radians(15))
    assert log.termination_reason == "surface" and m["terminated"] == 1 and m["success"] == 0
    assert log.t.shape[0] == log.steps + 1 < round(20.0 / 0.05) + 1
    assert (log.depth[-1] < 0).any()


def test_a_policy_that_cannot_act_is_skipped_and_listed():
    cfg = EnvConfig.from_kwargs(preset="paper", message_dim=0, episode_duration=1.0)
    result = bm.run_benchmark(["smc", "pid"], [bm.BenchmarkScenario("nomsg", cfg)], episodes=1)
    assert {r["policy"] for r in result.rows} == {"pid"}
    assert [s[:2] for s in result.skipped] == [("smc", "nomsg")]
    assert "message_dim" in result.skipped[0][2]


def test_bad_names_raise_errors_naming_them(capsys):
    with pytest.raises(ValueError, match="'smcx'"):
        bm.run_benchmark(["smc", "smcx"], ["paper"], episodes=1)
    with pytest.raises(ValueError, match="'ppo'"):
        bm.resolve_policy("ppo")
    with pytest.raises(FileNotFoundError, match="no/such/run"):
        bm.resolve_policy("ppo:no/such/run")
    with pytest.raises(ValueError, match="'atlantis'"):
        bm.run_benchmark(["smc"], ["paper", "atlantis"], episodes=1)
    with pytest.raises(ValueError, match="duplicate"):
        bm.run_benchmark(["pid", "pid"], ["paper"], episodes=1)
    with pytest.raises(ValueError, match="episodes"):
        bm.run_benchmark(["pid"], ["paper"], episodes=0)
    with pytest.raises(TypeError):
        bm.run_benchmark(["pid"], ["paper"], episodes=1, n_episodes=2)  # unknown keyword
    assert main(["benchmark", "--policies", "pid,bogus", "--out", "unused"]) == 2
    assert "'bogus'" in capsys.readouterr().err
    assert main(["benchmark", "--scenarios", "atlantis", "--out", "unused"]) == 2
    assert "'atlantis'" in capsys.readouterr().err


def test_cli_help_and_run(tmp_path, capsys):
    for cmd in ("benchmark", "robustness"):
        with pytest.raises(SystemExit) as exc:
            main([cmd, "--help"])
        assert exc.value.code == 0
        assert "--policies" in capsys.readouterr().out
    assert main(["benchmark", "--policies", "pid", "--episodes", "2", "--duration", "2",
                 "--out", str(tmp_path), "--quiet"]) == 0
    rows = bm.read_results(tmp_path / "results.csv")
    assert len(rows) == 2
    assert "auv-coord benchmark --policies pid" in (tmp_path / "summary.md").read_text()


def test_learned_policy_by_path(tmp_path):
    pytest.importorskip("stable_baselines3")
    from auv_coord_env.rl import train

    run_dir = tmp_path / "tiny"
    train("ppo", "auv_coord_v0", timesteps=64, seed=0, out=run_dir, n_envs=1,
          hyperparams={"n_steps": 64, "batch_size": 64, "n_epochs": 1},
          env_kwargs={"episode_duration": 2.0}, tensorboard=False, final_eval=False,
          progress_bar=False)
    spec = f"ppo:{run_dir}"
    result = bm.run_benchmark([spec, "pid"], ["paper", "chain5"], episodes=2, duration=2.0)
    assert {(r["policy"], r["scenario"]) for r in result.rows} == {
        (spec, "paper"), ("pid", "paper"), ("pid", "chain5")}
    assert result.skipped[0][:2] == (spec, "chain5")  # trained on the paper graph
    same = [r["initial_depths_m"] for r in result.rows if r["scenario"] == "paper"]
    assert same[:2] == same[2:]
    with pytest.raises(ValueError, match="trained with 'ppo'"):
        bm.resolve_policy(f"sac:{run_dir}")


def test_robustness_sweep(tmp_path):
    levels = {"loss_levels": (0.0, 0.5), "delay_levels_s": (0.0, 1.0),
              "availability": (1.0, 0.5)}
    cfg = bm.resolve_scenario("paper").config
    conds = rb.conditions(cfg, **levels)
    assert [c.label for c in conds] == ["none", "loss=0.5", "delay=1s", "markov up=0.5",
                                        "schedule", "isolation"]
    (t0, cut), (t1, back) = conds[5].keys["topology"]["schedule"]
    assert (t0, t1) == (10.0, 60.0) and not any(cut[2]) and back[2][1] == 1.0
    assert [g for _, g in conds[4].keys["topology"]["schedule"]][:2] == ["chain", "star"]
    assert conds[2].keys["link_faults"] == {"delay_steps": 20}
    p_rec = conds[3].keys["topology"]["p_recover"]
    p_fail = conds[3].keys["topology"]["p_fail"]
    assert p_rec / (p_rec + p_fail) == pytest.approx(0.5)  # long-run availability

    result = rb.run_robustness(["smc-bl", "pid"], ["paper"], episodes=2, duration=6.0,
                               out=tmp_path, **levels)
    assert len(result.rows) == 2 * len(conds) * 2
    csv_rows = rb.read_robustness(tmp_path / "robustness.csv")  # one row per policy x level x ep
    assert sorted((r["policy"], r["condition"], r["episode"]) for r in csv_rows) == sorted(
        (p, c.label, e) for p in ("smc-bl", "pid") for c in conds for e in range(2))
    # the summary is mean_ci of the CSV column, per (condition, policy); proportion_ci
    # (Wilson bounds, no symmetric half-width) of the 0/1 columns
    for s in result.summary:
        mine = [r for r in csv_rows
                if r["condition"] == s["condition"] and r["policy"] == s["policy"]]
        assert s["n"] == 2 and s["depth_iae_m_s_mean"] == pytest.approx(
            metrics.mean_ci([r["depth_iae_m_s"] for r in mine]).mean, rel=1e-12)
        for col in ("success", "settled", "terminated"):
            pc = metrics.proportion_ci([r[col] for r in mine])
            assert (s[f"{col}_mean"], s[f"{col}_low"], s[f"{col}_high"], s[f"{col}_hw"]) == (
                pc.mean, pc.low, pc.high, None)
    import csv

    with (tmp_path / "robustness_summary.csv").open() as fh:
        header = next(csv.reader(fh))
    assert tuple(header) == rb.SUMMARY_COLUMNS
    assert header[:18] == ["base_scenario", "sweep", "level", "condition", "policy", "n",
                           *(f"{m}_{k}" for m in rb.SUMMARY_METRICS for k in ("mean", "hw"))]
    assert header[18:] == ["success_low", "success_high", "settled_low", "settled_high",
                           "terminated_low", "terminated_high"]
    md = (tmp_path / "robustness.md").read_text()
    assert "### loss: success rate [%, 95 % Wilson]" in md and "Wilson score interval" in md
    # the faults are applied: a 1 s delay changes the followers' trajectories
    iae = {(r["policy"], r["condition"], r["episode"]): r["depth_iae_m_s"] for r in csv_rows}
    for (pol, cond, e), v in iae.items():  # the paired ratio, by hand
        assert next(r for r in csv_rows if (r["policy"], r["condition"], r["episode"]) ==
                    (pol, cond, e))["depth_iae_ratio"] == pytest.approx(
            v / iae[(pol, "none", e)], rel=1e-12)
    rows = [{"base_scenario": "b", "policy": "p", "episode": 0, "sweep": sw, "condition": c,
             "depth_iae_m_s": v, "terminated": t}
            for sw, c, v, t in (("none", "none", 10.0, 0), ("loss", "a", 15.0, 0),
                                ("loss", "b", 5.0, 1))]
    rb.add_iae_ratio(rows)  # a terminated episode's IAE is partial: no ratio
    assert [r["depth_iae_ratio"] for r in rows] == [1.0, 1.5, None]
    for cond in ("delay=1s", "isolation"):
        assert iae[("smc-bl", cond, 0)] != pytest.approx(iae[("smc-bl", "none", 0)], rel=1e-9)
    depths = {}
    for r in result.rows:
        depths.setdefault(r["episode"], set()).add(r["initial_depths_m"])
    assert all(len(v) == 1 for v in depths.values())  # same start at every level
    for name in ("robustness.csv", "robustness_summary.csv", "robustness.md",
                 "robustness_loss_paper.png", "robustness_delay_paper.png",
                 "robustness_switching_paper.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    assert len(result.summary) == 2 * len(conds)
    assert "### delay: depth IAE" in (tmp_path / "robustness.md").read_text()


def test_paper_faults_scenario():
    sc = bm.resolve_scenario("paper_faults")
    cfg = sc.config
    assert cfg.n_vehicles == 3 and list(cfg.initial_depth_range) == [5.0, 15.0]
    assert cfg.link_faults.delay_steps == 10 and cfg.link_faults.loss_probability == 0.05
    assert cfg.link_faults.gilbert_elliott is not None and not cfg.link_faults.leader_faults
    (t1, g1), (t2, g2) = cfg.topology.switches
    assert (t1, t2) == (60.0, 90.0)
    assert g1[2][1] == 0.0 and sum(g1[2]) == 0.0  # vehicle 2 hears nobody from 60 s
    np.testing.assert_array_equal(g2, cfg.comm_graph.adjacency)
    base = bm.resolve_scenario("paper")  # same seed key scheme: differs by name only
    assert sc.config.replace(link_faults=None, topology=None, disturbances=None) == \
        base.config
    # flies, with the faults changing the episode relative to 'paper'
    a = bm.run_episodes("pid", sc.with_duration(3.0), 1)[0]
    b = bm.run_episodes("pid", bm.BenchmarkScenario("paper_faults", base.config)
                        .with_duration(3.0), 1)[0]
    np.testing.assert_array_equal(a.initial_depths, b.initial_depths)
    assert not np.allclose(a.depth, b.depth, rtol=0, atol=1e-9)


def test_robustness_rows_do_not_depend_on_the_other_policies():
    # common random numbers across runs: a policy's rows are the same whichever policies
    # fly beside it (so runs of disjoint policy sets can be merged)
    levels = {"loss_levels": (0.3,), "delay_levels_s": (), "availability": (0.5,),
              "schedule": False}
    both = rb.run_robustness(["pid", "smc-bl"], ["paper"], episodes=2, duration=3.0, **levels)
    alone = rb.run_robustness(["smc-bl"], ["paper"], episodes=2, duration=3.0, **levels)
    mine = [r for r in both.rows if r["policy"] == "smc-bl"]
    assert len(mine) == len(alone.rows) == 3 * 2
    assert mine == alone.rows


# ------------------------------------------------ policies flown together (issue 15)
def _assert_same_episodes(a, b, limit):
    assert len(a) == len(b) > 0
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.initial_depths, y.initial_depths)
        assert x.termination_reason == y.termination_reason and x.steps == y.steps
        np.testing.assert_allclose(x.depth, y.depth, rtol=0, atol=1e-9)
        np.testing.assert_allclose(x.rudder, y.rudder, rtol=0, atol=1e-12)
        ma, mb = bm.episode_metrics(x, limit), bm.episode_metrics(y, limit)
        assert ma.keys() == mb.keys() and len(ma) > 5
        for key, va in ma.items():
            if isinstance(va, float):
                assert va == pytest.approx(mb[key], rel=0, abs=1e-9, nan_ok=True), key
            else:
                assert va == mb[key], key


@pytest.mark.parametrize(("scenario", "duration"), [
    ("paper_faults", 20.0),    # delay, loss, outage, current, noise
    ("chain5_faults", 15.0),   # + Gilbert-Elliott, mismatch, switching
    ("paper_uncertain", 5.0),
])
def test_policies_flown_together_fly_their_own_episodes(scenario, duration):
    """Every scripted policy in one core (the SMC family as one grouped controller) gives
    each policy the episodes of its own batch, every metric to 1e-9."""
    sc = bm.resolve_scenario(scenario, bm.PAPER_DEPTH_RANGE).with_duration(duration)
    names = list(bm.scripted_policies())
    together = bm.fly_together(names, sc, 3, seed=2)
    limit = min(v.rudder_limit for v in sc.config.vehicles)
    for name, eps in zip(names, together):
        assert not isinstance(eps, str), eps
        _assert_same_episodes(eps, bm.run_episodes(name, sc, 3, seed=2), limit)
    # the policies really differ (each block of worlds has its own controller)
    assert not np.allclose(together[0][0].rudder, together[-1][0].rudder)


def test_fly_together_reports_a_policy_that_cannot_act():
    base = bm.resolve_scenario("paper").with_duration(2.0)
    sc = bm.BenchmarkScenario("paper_no_messages", base.config.replace(message_dim=0))
    smc, pid = bm.fly_together(["smc", "pid"], sc, 2)
    assert isinstance(smc, str) and "smc" in smc
    limit = min(v.rudder_limit for v in sc.config.vehicles)
    _assert_same_episodes(pid, bm.run_episodes("pid", sc, 2, batch=False), limit)


def test_grouped_and_per_policy_benchmarks_write_the_same_rows(tmp_path):
    kw = {"episodes": 2, "seed": 3, "duration": 4.0, "plot_episodes": 0}
    grouped = bm.run_benchmark(POLICIES, ["paper_faults"], out=tmp_path / "g", **kw)
    alone = bm.run_benchmark(POLICIES, ["paper_faults"], group=False, out=tmp_path / "a", **kw)
    assert grouped.rows == alone.rows and len(grouped.rows) == len(POLICIES) * 2
    assert (tmp_path / "g" / "results.csv").read_bytes() == \
        (tmp_path / "a" / "results.csv").read_bytes()
    assert grouped.settings["group"] and not alone.settings["group"]
    # two units per scenario would mean no grouping happened
    units = bm.plan_units([bm.resolve_policy(p) for p in POLICIES],
                          [bm.resolve_scenario("paper")], 2, 0)
    assert len(units) == 1 and len(units[0].policies) == len(POLICIES)
    assert len(bm.plan_units([bm.resolve_policy(p) for p in POLICIES],
                             [bm.resolve_scenario("paper")], 2, 0, group=False)) == len(POLICIES)


def test_benchmark_in_two_worker_processes_writes_the_same_files(tmp_path):
    kw = {"episodes": 2, "seed": 5, "duration": 3.0, "group": False}
    here = bm.run_benchmark(["pid", "smc-bl"], ["chain5"], out=tmp_path / "1", **kw)
    pool = bm.run_benchmark(["pid", "smc-bl"], ["chain5"], out=tmp_path / "2", workers=2, **kw)
    assert pool.rows == here.rows
    for name in ("results.csv", "depth_chain5.png", "depth_overlay_chain5.png",
                 "bar_depth_iae_m_s.png"):
        assert (tmp_path / "2" / name).read_bytes() == (tmp_path / "1" / name).read_bytes()


def test_two_workers_draw_every_figure_of_two_scenarios_in_the_same_order(tmp_path):
    """The pool path queues each scenario's trajectory figures when its units are in
    (drawn into a staging folder, moved into DIR at the end) and splits the bars: the
    same files, in the same order, byte for byte, and no staging folder left."""
    kw = {"episodes": 2, "seed": 2, "duration": 3.0}
    here = bm.run_benchmark(["pid", "smc-bl"], ["paper", "chain5"], out=tmp_path / "1", **kw)
    pool = bm.run_benchmark(["pid", "smc-bl"], ["paper", "chain5"], out=tmp_path / "2",
                            workers=2, **kw)
    assert [p.name for p in pool.files] == [p.name for p in here.files]
    assert all(p.parent == tmp_path / "2" and p.is_file() for p in pool.files)
    for a, b in zip(here.files, pool.files):
        assert a.read_bytes() == b.read_bytes(), b.name
    assert sorted(p.name for p in (tmp_path / "2").iterdir()) == sorted(p.name for p in pool.files)


def test_a_run_that_fails_amid_its_pool_raises_and_writes_nothing(tmp_path):
    """A failure while the pool still has work (here: the staging folder is blocked by a
    file when the first scenario's figures are queued) cancels the queued tasks, raises
    here without hanging, and leaves no results or figures in DIR."""
    out = tmp_path / "b"
    out.mkdir()
    (out / ".drawing").write_text("in the way")
    with pytest.raises(FileExistsError):
        bm.run_benchmark(["pid"], ["paper", "chain5"], episodes=1, duration=2.0, out=out,
                         workers=2)
    assert sorted(p.name for p in out.iterdir()) == [".drawing"]


def test_robustness_grouped_and_per_policy_rows_agree():
    levels = {"loss_levels": (0.3,), "delay_levels_s": (0.5,), "availability": (),
              "schedule": False}
    kw = {"episodes": 2, "duration": 3.0, **levels}
    grouped = rb.run_robustness(["pid", "smc-bl", "asmc"], ["paper"], **kw)
    alone = rb.run_robustness(["pid", "smc-bl", "asmc"], ["paper"], group=False, **kw)
    assert grouped.rows == alone.rows and len(grouped.rows) == 3 * 3 * 2


def test_a_centralised_learned_policy_acts_on_its_own_block_of_worlds():
    """A model trained on the whole fleet's observation (FleetDepthControl) flown among
    other policies gets only its block of worlds: it must not assume the core's B."""
    from auv_coord_env.envs.core import FleetCore

    core = FleetCore(bm.resolve_scenario("paper").config, n_worlds=6)
    n, od, ad = core.n_vehicles, core.obs_dim, core.action_dim

    class Central:  # the LearnedPolicy interface that _bind_learned reads
        obs_dim, act_dim = n * od, n * ad

        def __call__(self, obs):
            assert obs.shape[1:] == (n * od,)
            return np.tile(obs[:, :1], (1, n * ad))

        def reset(self):
            pass

    spec = bm.PolicySpec("ppo:central", "ppo", None, Central())
    bound = spec.bind(core, bm.resolve_scenario("paper"))
    obs = np.random.default_rng(0).standard_normal((2, n, od))
    out = bound(obs)
    assert out.shape == (2, n, ad)
    np.testing.assert_array_equal(out[:, 0, 0], obs[:, 0, 0])
