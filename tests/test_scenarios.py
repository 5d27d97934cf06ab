"""Scenario files: the shipped ones, validation of bad files, the env entry points, simulate."""

from __future__ import annotations

import json
import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

from auv_coord_env.cli import main
from auv_coord_env.dynamics import REMUS100
from auv_coord_env.envs.config import EnvConfig, load_scenario
from auv_coord_env.envs.pettingzoo_env import parallel_env
from auv_coord_env.experiments.reproduce import FIGURES, reproduce
from auv_coord_env.experiments.simulate import run_scenario
from auv_coord_env.files import list_scenarios, scenario_dir
from auv_coord_env.registration import register_envs
from baselines import make_policy

pytestmark = pytest.mark.filterwarnings(
    "ignore:.*(infinity|recommend|should|not able to test).*:UserWarning"
)

register_envs()
SHIPPED = sorted(scenario_dir().glob("*.yaml"))
REQUIRED = {"paper", "chain5", "random_tree10", "cycles20", "chain5_faults",
            "random_tree10_faults", "cycles20_faults"}


def _write(tmp_path: Path, data, name="s.yaml") -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(data) if name.endswith(".json") else yaml.safe_dump(data))
    return path


# ------------------------------------------------------------ shipped files
def test_the_required_scenarios_are_shipped():
    assert REQUIRED <= set(list_scenarios())
    for name in REQUIRED - {"paper"}:
        faulty = load_scenario(name).config.faults_enabled
        assert faulty == name.endswith("_faults"), name
    assert load_scenario("paper").config == EnvConfig.from_kwargs(preset="paper")
    assert load_scenario("chain5").config.n_vehicles == 5
    tree = load_scenario("random_tree10").config
    assert tree.n_vehicles == 10 and tree.comm_graph.is_acyclic and tree.graph_seed is not None
    cyc = load_scenario("cycles20").config
    assert cyc.n_vehicles == 20 and not cyc.comm_graph.is_acyclic
    for name in ("chain5_faults", "random_tree10_faults", "cycles20_faults"):
        cfg = load_scenario(name).config
        f, d = cfg.link_faults, cfg.disturbances
        assert f.delay_steps > 0 and f.loss_probability > 0, name  # delay, loss
        assert cfg.topology.enabled, name  # switching
        assert d.current.enabled and d.sensor_noise.enabled, name  # current, noise


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_every_shipped_scenario_loads_validates_and_runs_20_steps(path):
    sc = load_scenario(path)
    assert sc.path == path and sc.name and sc.config.scenario == str(path)
    e = parallel_env(scenario=path)
    assert e.config == sc.config and e.config.n_vehicles == len(e.possible_agents)
    policy = make_policy("smc", e)
    obs, _ = e.reset(seed=0)
    for _ in range(20):
        obs, rew, term, trunc, infos = e.step(policy.act(obs))
        assert not any(term.values()) and not any(trunc.values())
        assert all(np.isfinite(o).all() for o in obs.values())
        assert all(math.isfinite(r) for r in rew.values())
    assert ("disconnected" in infos["auv_1"]) == sc.config.network_enabled


def test_the_full_example_of_the_docs_loads_and_runs(tmp_path):
    text = (Path(__file__).resolve().parents[1] / "docs" / "scenarios.md").read_text()
    block = text.split("## Full example (every option)")[1].split("```yaml")[1].split("```")[0]
    path = tmp_path / "everything.yaml"
    path.write_text(block)
    sc = load_scenario(path)
    cfg = sc.config
    assert sc.seed == 42 and cfg.faults_enabled and cfg.network_enabled
    documented = set(yaml.safe_load(block))
    assert documented == set(EnvConfig.allowed_keys()) - {"preset", "scenario",
                                                           "initial_depths", "episode_steps"} \
        | {"name", "description", "seed", "autopilot_model"}
    traj, episode = run_scenario(sc, "smc", duration=2.0)
    assert episode["termination_reason"] is None and np.isfinite(traj.x).all()


# ------------------------------------------------------------- bad files
@pytest.mark.parametrize(
    ("data", "exc", "pattern"),
    [
        ({"n_vehicle": 3}, TypeError, r"unknown key\(s\) \['n_vehicle'\]; allowed: \["),
        ({"n_vehicles": "three"}, TypeError, r"n_vehicles: expected an integer >= 1, got 'three'"),
        ({"control_dt": -0.05}, ValueError,
         r"control_dt: must be a finite number > 0 s, got -0.05"),
        ({"initial_depths": [1.0, 2.0, 500.0]}, ValueError,
         r"initial_depths\[2\]: must be a finite number in \[0, 100\] m, got 500.0"),
        ({"link_faults": {"loss_probability": 2.0}}, ValueError,
         r"link_faults.loss_probability: .*\[0, 1\], got 2.0"),
        ({"link_faults": {"delay": 3}}, TypeError, r"link_faults: unknown key\(s\) \['delay'\]"),
        ({"disturbances": {"sensor_noise": {"depth_std": -1.0}}}, ValueError,
         r"disturbances.sensor_noise.depth_std: must be finite and in \[0, 1000\], got -1.0"),
        ({"topology": {"schedule": [[10.0, "circle"]]}}, ValueError,
         r"topology.schedule\[0\]: .*'circle'"),
        ({"vehicle": {"preset": "remus100", "replace": {"rudder_limit": 3.0}}}, ValueError,
         r"vehicle.rudder_limit: must be in \(0, pi/2\] rad, got 3.0"),
        ({"vehicle": {"preset": "remus100", "replace": {"fin_area": 1.0}}}, TypeError,
         r"vehicle.replace: unknown key\(s\) \['fin_area'\]; allowed: \['name'"),
        ({"graph": {"preset": "random_tree", "seed": 1, "extra_edges": -1}}, ValueError,
         r"graph: .*extra_edges"),
        ({"seed": -3}, ValueError, r"seed: must be an integer >= 0"),
        ({"preset": "paper"}, TypeError, r"key 'preset' is not allowed in a scenario file"),
        (["n_vehicles", 3], TypeError, r"a scenario file must hold a mapping"),
    ],
)
def test_a_bad_file_raises_an_error_naming_the_file_and_the_key(tmp_path, data, exc, pattern):
    path = _write(tmp_path, data)
    with pytest.raises(exc, match=pattern) as info:
        load_scenario(path)
    assert str(info.value).startswith(f"{path}: ")
    with pytest.raises(exc, match=pattern):  # the env entry points give the same error
        parallel_env(scenario=path)


def test_unreadable_and_missing_files(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("n_vehicles: [3\n")
    with pytest.raises(ValueError, match=rf"{bad}: not valid YAML"):
        load_scenario(bad)
    with pytest.raises(FileNotFoundError):
        load_scenario(tmp_path / "missing.yaml")
    with pytest.raises(FileNotFoundError, match="no shipped scenario"):
        load_scenario("no_such_scenario")


# --------------------------------------------------------- entry points
def test_parallel_env_and_gymnasium_make_accept_a_file_kwargs_override(tmp_path):
    data = {
        "name": "mine", "description": "a test", "seed": 3,
        "n_vehicles": 4, "graph": {"edges": [[1, 0], [2, 1], [3, 1], [4, 3], [4, 2]]},
        "vehicle": {"preset": "remus100", "replace": {"rudder_rate_limit": 0.5}},
        "initial_depth_range": [5.0, 15.0], "desired_depth": [[0, 10], [60, 20]],
        "episode_duration": 60.0, "control_dt": 0.1, "substeps": 4,
        "link_faults": {"delay_steps": 2}, "disturbances": {"current": {"north": -0.1}},
    }
    for name in ("mine.yaml", "mine.json"):
        path = _write(tmp_path, data, name)
        sc = load_scenario(path)
        assert (sc.name, sc.description, sc.seed) == ("mine", "a test", 3)
        cfg = sc.config
        assert cfg.n_vehicles == 4 and cfg.comm_graph.adjacency[4, 2] == 1.0
        assert cfg.vehicles[0] == REMUS100.replace(rudder_rate_limit=0.5,
                                                   name=cfg.vehicles[0].name)
        assert cfg.n_steps == 600 and cfg.link_faults.delay_steps == 2
        e = parallel_env(scenario=path, episode_steps=5)  # explicit keys override the file
        assert e.config.n_steps == 5 and e.config.n_vehicles == 4
        assert e.config.initial_depths is None and e.config.control_dt == 0.1
        e.reset(seed=0)
        g = gym.make("auv_coord_env/FleetDepthControl-v0", scenario=path, episode_steps=5)
        assert g.action_space.shape == (4,) and g.unwrapped.config.message_dim == 0
        assert g.unwrapped.config.link_faults.delay_steps == 2
        g.reset(seed=0)
        for _ in range(5):
            _, _, term, trunc, _ = g.step(np.zeros(4))
        assert trunc and not term
    # the config round-trips without the file; replace(scenario=) applies a file too
    assert EnvConfig.from_kwargs(**cfg.to_dict()) == cfg
    assert "scenario" not in cfg.to_dict()
    again = EnvConfig().replace(scenario=path)
    assert again == cfg and again.scenario == str(path)
    single = tmp_path / "one.yaml"
    single.write_text("n_vehicles: 1\ngraph: star\nmessage_dim: 0\ninitial_depths: [12.0]\n")
    d = gym.make("auv_coord_env/DepthControl-v0", scenario=single)
    assert d.reset(seed=0)[0][0] == 12.0
    vec = gym.make_vec("auv_coord_env/FleetDepthControl-v0", num_envs=2,
                       vectorization_mode="vector_entry_point", scenario="chain5_faults",
                       episode_steps=4)
    vec.reset(seed=0)
    for _ in range(6):  # through an autoreset
        vec.step(np.zeros((2, 5)))


def test_run_scenario_is_reproducible_and_logs_a_trajectory():
    t1, ep1 = run_scenario("chain5_faults", "smc", duration=2.0, seed=4)
    t2, ep2 = run_scenario("chain5_faults", "smc", duration=2.0, seed=4)
    np.testing.assert_array_equal(t1.x, t2.x)
    assert ep1 == ep2 and ep1["steps"] == 40 and ep1["seed"] == 4
    assert t1.x.shape == (41, 5, 6) and t1.extras["surface"].shape == (41, 5)
    assert np.isfinite(t1.extras["theta_d"]).all() and np.abs(t1.extras["surface"]).max() > 0
    assert len(ep1["disconnected_fraction"]) == 5


# ------------------------------------------------------------- simulate
def test_simulate_cli_writes_the_figures_and_metrics_of_reproduce(tmp_path, capsys):
    out = tmp_path / "sim"
    paper = scenario_dir() / "paper.yaml"
    assert main(["simulate", "--scenario", str(paper), "--controller", "smc", "--out", str(out),
                 "--duration", "2", "--seed", "1", "--quiet"]) == 0
    rep = reproduce(tmp_path / "rep", duration=1.0, quiet=True)
    doc = json.loads((out / "metrics.json").read_text())
    assert set(doc) >= {"smc", "variants", "setup", "episode"}
    assert set(doc["smc"]) == set(rep["smc"])  # the metrics of reproduce
    assert doc["smc"]["finite"] is True
    assert doc["setup"]["duration_s"] == pytest.approx(2.0)
    assert doc["episode"]["seed"] == 1 and doc["episode"]["steps"] == 40
    for fname, *_ in FIGURES:
        assert (out / f"{fname}.png").stat().st_size > 0
        assert (tmp_path / "rep" / f"{fname}.png").exists()
    # the PID (no sliding-mode figure grid in reproduce) and a shipped name
    out2 = tmp_path / "pid"
    assert main(["simulate", "--scenario", "cycles20_faults", "--controller", "pid", "--out",
                 str(out2), "--duration", "1"]) == 0
    assert "final|dz| m" in capsys.readouterr().out
    doc2 = json.loads((out2 / "metrics.json").read_text())
    assert set(doc2["pid"]) == set(rep["smc"]) and doc2["setup"]["n_vehicles"] == 20
    assert doc2["setup"]["faults_on"]["topology"] is True
    assert all((out2 / f"{f}.png").exists() for f, *_ in FIGURES)
    with pytest.raises(SystemExit):
        main(["simulate", "--scenario", str(paper), "--controller", "lqr", "--out", str(out)])


def test_simulate_boundary_layer_controller_and_one_line_errors(tmp_path, capsys):
    from auv_coord_env.cli import main

    out = tmp_path / "bl"
    assert main(["simulate", "--scenario", "paper", "--controller", "asmc-bl", "--out",
                 str(out), "--duration", "2", "--quiet"]) == 0
    doc = json.loads((out / "metrics.json").read_text())
    assert "asmc-bl" in doc and doc["asmc-bl"]["max_abs_rudder_deg"] <= 15.0 + 1e-9
    capsys.readouterr()
    # a missing file, a directory and a bad key: exit 2 and one line naming the problem
    for scen, pattern in ((str(tmp_path / "nope.yaml"), "scenario: no file"),
                          (str(tmp_path), "is a directory")):
        assert main(["simulate", "--scenario", scen, "--controller", "smc", "--out",
                     str(out)]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("auv-coord simulate: error: ") and pattern in err
        assert len(err.splitlines()) == 1
    bad = tmp_path / "bad.yaml"
    bad.write_text("control_dt: -1\n")
    assert main(["simulate", "--scenario", str(bad), "--controller", "smc", "--out",
                 str(out)]) == 2
    assert "control_dt" in capsys.readouterr().err
