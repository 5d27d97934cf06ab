"""The wheel, installed non-editable, outside the checkout (issue 13, point 1).

Builds the wheel from a copy of the checkout's files (``pip wheel --no-deps
--no-build-isolation``: the running interpreter's setuptools, no download), installs it
with ``--no-deps`` into a fresh virtual environment, then makes the running
interpreter's site-packages visible to it with a ``.pth`` line (numpy, gymnasium,
torch, stable-baselines3 come from there; a plain folder on ``sys.path``, so the editable
install of the checkout that may live there is not activated).  From an empty folder it
then opens a shipped scenario by name, trains a few hundred steps with the default
config (``auv-coord train``) and flies a shipped model in a one-episode benchmark.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: what the wheel must not be built from: build outputs and local environments
IGNORE = shutil.ignore_patterns(".git", ".venv*", "build", "dist", "*.egg-info",
                                "__pycache__", ".pytest_cache", ".ruff_cache", ".mypy_cache",
                                ".hypothesis", "out", "runs", "notebooks")


def _setuptools_ok() -> bool:
    try:
        import setuptools
    except ImportError:
        return False
    return int(setuptools.__version__.split(".")[0]) >= 77


def _run(cmd: list[str], cwd: Path, env: dict[str, str], timeout: float = 300
         ) -> subprocess.CompletedProcess:
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout)
    assert proc.returncode == 0, f"{cmd} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return proc


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> dict:
    if not _setuptools_ok():
        pytest.skip("building the wheel needs setuptools>=77 in the running interpreter")
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    shutil.copytree(ROOT, src, ignore=IGNORE)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    wheels = tmp / "wheels"
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
          "-w", str(wheels), str(src)], tmp, env)
    (wheel,) = wheels.glob("auv_coord_env-*.whl")
    target = tmp / "venv"
    venv.create(target, with_pip=False)
    py = target / "bin" / "python"
    site = Path(subprocess.check_output(
        [str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        text=True).strip())
    # the running pip installs into the fresh venv (--python, pip >= 22.3): no pip there,
    # no dependencies, not editable
    _run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "-q",
          str(wheel)], tmp, env)
    # the dependencies: this interpreter's site-packages as a plain path (after the venv's)
    (site / "zz_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    work = tmp / "elsewhere"
    work.mkdir()
    return {"py": py, "bin": target / "bin", "site": site, "work": work, "env": env,
            "wheel": wheel}


def test_wheel_holds_the_shipped_data(installed: dict) -> None:
    import zipfile

    names = set(zipfile.ZipFile(installed["wheel"]).namelist())
    for rel in ("configs/ppo.yaml", "configs/sac.yaml", "configs/rllib_ppo.yaml",
                "configs/scenarios/chain5_faults.yaml", "models/ppo_paper/model.zip",
                "models/ppo_paper/vecnormalize.pkl", "models/ppo_paper_faults/model.zip"):
        assert f"auv_coord_env/_data/{rel}" in names, rel
    assert "baselines/__init__.py" in names
    assert not any(n.startswith(("configs/", "tests/")) for n in names)


def test_installed_package_opens_a_shipped_scenario(installed: dict) -> None:
    code = (
        "import auv_coord_env, baselines\n"
        "from auv_coord_env.files import list_models, scenario_dir\n"
        "print(auv_coord_env.__file__); print(baselines.__file__); print(scenario_dir())\n"
        "env = auv_coord_env.parallel_env(scenario='chain5_faults')\n"
        "obs, _ = env.reset(seed=0)\n"
        "print(len(obs), list_models())\n"
    )
    out = _run([str(installed["py"]), "-c", code], installed["work"],
               installed["env"]).stdout.splitlines()
    site = str(installed["site"])
    assert out[0].startswith(site) and out[1].startswith(site), out
    assert out[2] == os.path.join(site, "auv_coord_env", "_data", "configs", "scenarios")
    n_agents, models = out[3].split(" ", 1)
    assert n_agents == "5"  # chain5_faults
    # every model folder of the checkout is installed (more may be added later)
    from auv_coord_env.files import list_models

    assert models == str(list_models()) and "'ppo_paper'" in models


def test_installed_cli_trains_and_benchmarks(installed: dict) -> None:
    pytest.importorskip("stable_baselines3")
    cli = str(installed["bin"] / "auv-coord")
    work, env = installed["work"], installed["env"]
    out = _run([cli, "train", "--algo", "ppo", "--env", "auv_coord_env/DepthControl-v1",
                "--timesteps", "512", "--n-envs", "1", "--no-tensorboard", "--no-progress-bar",
                "--out", "run"], work, env)
    assert (work / "run" / "model.zip").is_file(), out.stdout
    bench = _run([cli, "benchmark", "--policies", "smc,ppo:ppo_paper", "--scenarios", "paper",
                  "--episodes", "1", "--duration", "20", "--quiet", "--out", "bench"],
                 work, env)
    rows = (work / "bench" / "results.csv").read_text().splitlines()
    assert len(rows) == 3, bench.stdout  # header, smc, ppo:ppo_paper
    assert [r.split(",")[0] for r in rows[1:]] == ["smc", "ppo:ppo_paper"], rows
