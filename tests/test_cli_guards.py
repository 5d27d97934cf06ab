"""CLI rough edges of issue 13 (point 5): --version, one-line errors for malformed values,
nothing written before validation, the train summary, overwrite guards, whole rollouts and
a batch size that follows the rollout."""

from __future__ import annotations

import pytest

from auv_coord_env import __version__
from auv_coord_env.cli import main
from auv_coord_env.rl.config import parse_key_values, resolve_config

DEPTH = "auv_coord_env/DepthControl-v1"


def test_version(capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"auv-coord {__version__}"


def test_malformed_yaml_is_one_named_line(tmp_path, capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(ValueError, match=r"--env-kwargs: initial_depth_range: value "
                                         r"'\[5, 30' is not valid YAML"):
        parse_key_values(["initial_depth_range=[5, 30"])
    out = tmp_path / "run"
    rc = main(["train", "--algo", "ppo", "--env", DEPTH, "--out", str(out),
               "--env-kwargs", "initial_depth_range=[5, 30"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("auv-coord train: error: --env-kwargs: initial_depth_range")
    assert not out.exists()
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [1, 2\n")
    rc = main(["train", "--algo", "ppo", "--env", DEPTH, "--out", str(out),
               "--env-config", str(bad)])
    err = capsys.readouterr().err
    assert rc == 2 and "is not valid YAML" in err and err.count("\n") == 1
    assert not out.exists()


def test_nothing_is_written_before_validation(tmp_path, capsys: pytest.CaptureFixture) -> None:
    pytest.importorskip("stable_baselines3")
    out = tmp_path / "run"
    rc = main(["train", "--algo", "ppo", "--env", DEPTH, "--out", str(out),
               "--env-kwargs", "control_dt=-1", "--no-tensorboard", "--no-progress-bar"])
    assert rc == 2 and "control_dt" in capsys.readouterr().err
    assert not out.exists()  # no config.yaml, no folder


def test_batch_size_follows_the_rollout() -> None:
    pytest.importorskip("stable_baselines3")  # resolve_config reads SB3's signatures
    base = resolve_config("ppo", DEPTH.replace("-v1", "-v0"))
    assert base.n_envs == 8 and base.hyperparams["n_steps"] == 512
    assert base.hyperparams["batch_size"] == 1024  # 4 minibatches of a 4096-sample rollout
    one = resolve_config("ppo", DEPTH.replace("-v1", "-v0"), n_envs=1)
    assert one.hyperparams["batch_size"] == 128  # still 4 minibatches of 512
    assert resolve_config("ppo", DEPTH.replace("-v1", "-v0"), n_envs=16
                          ).hyperparams["batch_size"] == 2048
    given = resolve_config("ppo", DEPTH.replace("-v1", "-v0"), n_envs=1,
                           hyperparams={"batch_size": 64})
    assert given.hyperparams["batch_size"] == 64  # an explicit value is kept


def test_train_runs_whole_rollouts_and_reports_the_episode(tmp_path, capsys) -> None:
    """The summary states how long the paper episode flew and how it ended; the step count
    is the requested one rounded up to whole rollouts (what the progress bar counts to)."""
    pytest.importorskip("stable_baselines3")
    import yaml

    out = tmp_path / "ma"
    rc = main(["train", "--algo", "ppo", "--env", "auv_coord_v0", "--timesteps", "200",
               "--n-envs", "1", "--hyperparams", "n_steps=64", "batch_size=64",
               "--no-tensorboard", "--no-progress-bar", "--out", str(out)])
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert rc == 0
    # 3 agents x 1 world x 64 steps = 192 samples per rollout: 200 -> 384
    assert "384 steps" in line
    assert yaml.safe_load((out / "run.yaml").read_text())["num_timesteps"] == 384
    assert "paper episode flown" in line
    assert ("not terminated" in line) != ("TERMINATED:" in line)


def test_benchmark_and_robustness_refuse_to_overwrite(tmp_path, capsys) -> None:
    out = tmp_path / "bench"
    args = ["benchmark", "--policies", "smc", "--scenarios", "paper", "--episodes", "1",
            "--duration", "1", "--quiet", "--out", str(out)]
    assert main(args) == 0
    before = (out / "results.csv").read_text()
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "results.csv' exists; pass --overwrite" in err
    assert (out / "results.csv").read_text() == before
    assert main([*args, "--overwrite"]) == 0
    rob = tmp_path / "rob"
    rob.mkdir()
    (rob / "robustness.csv").write_text("earlier\n")
    assert main(["robustness", "--policies", "smc", "--episodes", "1", "--out", str(rob)]) == 2
    assert "robustness.csv' exists" in capsys.readouterr().err
    assert (rob / "robustness.csv").read_text() == "earlier\n"


def test_benchmark_sets_the_torch_threads_of_learned_policies(tmp_path, capsys) -> None:
    """--threads (default 1) is applied when a learned policy flies; a scripted-only run
    leaves torch alone (it need not even be installed)."""
    torch = pytest.importorskip("torch")
    pytest.importorskip("stable_baselines3")
    before = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        rc = main(["benchmark", "--policies", "pid", "--episodes", "1", "--duration", "0.5",
                   "--quiet", "--out", str(tmp_path / "a"), "--threads", "1"])
        assert rc == 0 and torch.get_num_threads() == 2
        rc = main(["benchmark", "--policies", "ppo:ppo_fleet", "--episodes", "1",
                   "--duration", "0.5", "--quiet", "--out", str(tmp_path / "b")])
        assert rc == 0 and torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(before)
    capsys.readouterr()


def test_the_program_entry_flushes_runs_atexit_and_keeps_the_exit_code(tmp_path) -> None:
    """``auv-coord`` / ``python -m auv_coord_env`` (``cli.run``): after the main-job
    commands the process skips the interpreter's teardown (``os._exit``); the piped
    output, the atexit handlers and the exit status must survive that."""
    import subprocess
    import sys

    prog = ("import atexit, sys; atexit.register(lambda: print('atexit ran', flush=True)); "
            "from auv_coord_env.cli import run; sys.argv[0] = 'auv-coord'; run()")
    out = tmp_path / "repro"
    ok = subprocess.run([sys.executable, "-c", prog, "reproduce", "--duration", "2",
                         "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert ok.returncode == 0, ok.stderr
    assert "wrote" in ok.stdout and "metrics.json" in ok.stdout, ok.stdout
    assert ok.stdout.rstrip().endswith("atexit ran"), ok.stdout
    assert (out / "metrics.json").is_file() and len(list(out.glob("fig*.png"))) == 6
    bad = subprocess.run([sys.executable, "-m", "auv_coord_env", "benchmark", "--scenarios",
                          "no_such_scenario", "--episodes", "1", "--out", str(tmp_path / "b")],
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "no_such_scenario" in bad.stderr, bad.stderr
