"""Ray: RLlib training with 2 env runners, a two-node cluster, ``--ray`` sweeps.

Every test starts its own Ray (2 CPUs, no dashboard, 127.0.0.1) and shuts it down;
``_no_ray_left`` checks that no Ray process of this test run survives.  Needs the
``distributed`` extra; skipped with a note without it.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest
import yaml

os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
ray = pytest.importorskip("ray", reason="the distributed extra (ray[rllib]) is not installed: "
                          "make distributed (or pip install -e '.[distributed]')")
pytest.importorskip("ray.rllib")
pytest.importorskip("torch")

from auv_coord_env.cli import main as cli_main
from auv_coord_env.distributed import _loopback_only, ray_session, run_tasks
from auv_coord_env.experiments.benchmark import run_benchmark
from auv_coord_env.experiments.robustness import run_robustness
from auv_coord_env.rl.rllib import config as rconf
from auv_coord_env.rl.rllib.policy import RLlibPolicy
from auv_coord_env.rl.rllib.training import (
    build_algorithm,
    env_runner_nodes,
    train_rllib,
)

#: a tiny PPO: 2 env runners x 2 worlds x 25 steps = one 100-step batch per iteration
TINY = {"rollout_fragment_length": 25, "train_batch_size_per_learner": 100,
        "minibatch_size": 50, "num_epochs": 1}
SHORT_ENV = {"episode_duration": 2.0}


def _ray_pids() -> set[int]:
    out = subprocess.run(["ps", "-eo", "pid=,args="], capture_output=True, text=True,
                         check=True).stdout
    return {int(line.split(None, 1)[0]) for line in out.splitlines()
            if "raylet" in line or "gcs_server" in line or "ray::" in line}


@pytest.fixture(autouse=True)
def _no_ray_left():
    before = _ray_pids()
    yield
    if ray.is_initialized():
        ray.shutdown()
    import time

    for _ in range(50):  # processes take a moment to exit after shutdown
        left = _ray_pids() - before
        if not left:
            break
        time.sleep(0.2)
    assert not left, f"Ray processes left running: {sorted(left)}"


def test_run_tasks_local_map_needs_no_ray():
    # (a library function: the workers import fn by reference, and tests/ is no package)
    items = [[i] * i for i in range(6)]
    seen: list[tuple[int, str]] = []
    out = run_tasks(json.dumps, items, on_result=lambda i, r: seen.append((i, r)))
    assert out == [json.dumps(x) for x in items] and seen == list(enumerate(out))
    assert not ray.is_initialized()


POLICIES = "smc-bl,rllib:{run}"
SWEEP = {"loss_levels": (0.0, 0.3), "delay_levels_s": (), "availability": (1.0,),
         "schedule": False}
FLY = {"episodes": 2, "seed": 3, "duration": 5.0}


@pytest.fixture(scope="module")
def local_ray(tmp_path_factory):
    """One local Ray (2 CPUs) for: training 2 iterations with 2 remote env runners (one
    module per agent class, the centralised critic), then the benchmark and the robustness
    sweep as Ray tasks (the trained policy among them, pickled to the workers), and
    run_tasks on the running session.  Ray is down when the tests read the results."""
    root = tmp_path_factory.mktemp("rllib")
    out: dict = {"root": root}
    with ray_session("local", num_cpus=2):
        out["nodes"] = [n["NodeManagerAddress"] for n in ray.nodes()]
        out["trained"] = train_rllib(
            "ppo", "auv_coord_v0", timesteps=200, seed=0, out=root / "run", num_env_runners=2,
            n_envs=2, env_kwargs=SHORT_ENV, checkpoint_freq=100, tensorboard=False,
            hyperparams={**TINY, "policies": "by_class", "central_critic": True})
        out["still_up"] = ray.is_initialized()  # train_rllib used the running session
        pols = POLICIES.format(run=root / "run")
        run_benchmark(pols, "paper,paper_faults", out=root / "ray_b", ray="auto", **FLY)
        run_robustness("smc-bl", "paper", out=root / "ray_r", ray="auto", **SWEEP, **FLY)
        out["tasks"] = run_tasks(json.dumps, [[1], [2, 2]], "local")  # the running session
    out["down"] = not ray.is_initialized()
    return out


def test_local_ray_listens_on_loopback_and_shuts_down(local_ray):
    assert local_ray["nodes"] == ["127.0.0.1"]
    assert local_ray["still_up"] and local_ray["down"]
    assert local_ray["tasks"] == ["[1]", "[2, 2]"]


def test_two_env_runners_train_two_iterations_and_checkpoint(local_ray):
    trained = local_ray["trained"]
    assert trained.iterations == 2 and trained.num_env_steps == 200
    assert trained.num_agent_steps == 600  # 3 agents
    assert len(trained.env_runner_nodes) == 2
    # both remote runners sampled on arrays (one module per class, the central critic)
    assert trained.env_runner_sampling == ["arrays", "arrays"]
    run = yaml.safe_load((trained.out / "run.yaml").read_text())
    assert run["engine"] == "rllib" and run["iterations"] == 2 and run["seed"] == 0
    assert run["env_runner_sampling"] == ["arrays", "arrays"]
    assert run["versions"]["ray"] == ray.__version__
    cfg = rconf.RLlibTrainConfig.from_dict(yaml.safe_load((trained.out / "config.yaml")
                                                          .read_text()))
    assert cfg.policies == "by_class" and cfg.central_critic
    lines = (trained.out / "progress.jsonl").read_text().splitlines()
    assert len(lines) == 2
    assert (trained.out / "checkpoints" / "steps_100").is_dir()  # periodic
    modules = trained.checkpoint / "learner_group" / "learner" / "rl_module"
    assert sorted(p.name for p in modules.iterdir() if p.is_dir()) == ["follower",
                                                                       "leader_aware"]


def test_checkpoint_flies_in_the_benchmark_without_ray(local_ray, tmp_path):
    trained = local_ray["trained"]
    assert not ray.is_initialized()
    pol = RLlibPolicy.load(trained.out)
    assert sorted(pol.modules) == ["follower", "leader_aware"] and pol.config.central_critic
    # a periodic checkpoint loads too (its config.yaml is in the run directory above)
    assert RLlibPolicy.load(trained.out / "checkpoints" / "steps_100").config is not None
    spec = f"rllib:{trained.out}"
    code = cli_main(["benchmark", "--policies", POLICIES.format(run=trained.out),
                     "--scenarios", "paper,paper_faults", "--episodes", "2", "--seed", "3",
                     "--duration", "5", "--out", str(tmp_path), "--quiet"])
    assert code == 0 and not ray.is_initialized()
    rows = (tmp_path / "results.csv").read_text().splitlines()
    assert len(rows) == 1 + 8 and sum(r.startswith(spec + ",") for r in rows) == 4
    # the distributed benchmark (Ray tasks, in the fixture) wrote the same CSV, byte for byte
    assert (local_ray["root"] / "ray_b" / "results.csv").read_text() == \
        (tmp_path / "results.csv").read_text()


def test_distributed_robustness_csv_equals_the_local_run(local_ray, tmp_path):
    run_robustness("smc-bl", "paper", out=tmp_path, **SWEEP, **FLY)
    for name in ("robustness.csv", "robustness_summary.csv"):
        assert (local_ray["root"] / "ray_r" / name).read_text() == \
            (tmp_path / name).read_text(), name
    assert len((tmp_path / "robustness.csv").read_text().splitlines()) == 1 + 4


def test_two_node_cluster_places_env_runners_on_the_worker_node():
    """A head (1 CPU: driver and learner) and a worker node (2 CPUs and the custom resource
    the env runners ask for): both env runners run, and sample, on the worker node."""
    from ray.cluster_utils import Cluster

    node = {"node_ip_address": "127.0.0.1", "include_dashboard": False}
    with _loopback_only(ray):  # both nodes on 127.0.0.1
        cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, **node})
    try:
        with _loopback_only(ray):
            worker = cluster.add_node(num_cpus=2, resources={"auv_worker": 2}, **node)
            cluster.wait_for_nodes()
            ray.init(address=cluster.address)
        assert {n["NodeManagerAddress"] for n in ray.nodes()} == {"127.0.0.1"}
        assert len(ray.nodes()) == 2
        head_id = cluster.head_node.node_id
        cfg = rconf.resolve_rllib_config("ppo", "auv_coord_v0", timesteps=100, n_envs=2,
                                         num_env_runners=2, env_kwargs=SHORT_ENV,
                                         hyperparams=TINY)
        algo = build_algorithm(cfg, seed=0, env_runner_resources={"auv_worker": 1})
        try:
            assert env_runner_nodes(algo) == [worker.node_id, worker.node_id]
            result = algo.train()
            sampled = algo.env_runner_group.foreach_env_runner(
                lambda r: (ray.get_runtime_context().get_node_id(),
                           r.num_env_steps_sampled_lifetime), local_env_runner=False)
        finally:
            algo.stop()
        assert [n for n, _ in sampled] == [worker.node_id, worker.node_id] != [head_id] * 2
        assert all(steps >= 50 for _, steps in sampled), sampled  # both sampled
        assert result["env_runners"]["num_env_steps_sampled_lifetime"] >= 100
    finally:
        ray.shutdown()
        cluster.shutdown()


def test_rllib_train_cli_rejects_what_it_does_not_support(tmp_path, capsys):
    code = cli_main(["train", "--engine", "rllib", "--algo", "ppo", "--env", "auv_coord_v0",
                     "--resume", str(tmp_path), "--out", str(tmp_path / "x")])
    assert code == 2 and "--resume" in capsys.readouterr().err
    code = cli_main(["train", "--engine", "rllib", "--algo", "sac", "--env", "auv_coord_v0",
                     "--out", str(tmp_path / "x")])
    assert code == 2 and "supports ['ppo']" in capsys.readouterr().err
    assert not Path(tmp_path / "x" / "checkpoint").exists()


def test_ray_flag_of_benchmark_and_robustness():
    from auv_coord_env.cli import build_parser

    parse = build_parser().parse_args
    base = ["--policies", "pid", "--out", "x"]
    assert parse(["benchmark", *base]).ray is None  # local, no Ray
    assert parse(["benchmark", *base, "--ray"]).ray == "local"
    assert parse(["robustness", *base, "--ray", "auto"]).ray == "auto"
    assert parse(["robustness", *base, "--ray", "127.0.0.1:6379"]).ray == "127.0.0.1:6379"
    args = parse(["train", "--engine", "rllib", "--algo", "ppo", "--env", "auv_coord_v0",
                  "--num-env-runners", "4", "--address", "auto", "--out", "x"])
    assert (args.engine, args.num_env_runners, args.address) == ("rllib", 4, "auto")
