"""Packaging checks that need no wheel build (issue 13): the package list of
pyproject.toml, the shipped-data lookup, the ``baselines`` name guard."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from auv_coord_env import files

tomllib = pytest.importorskip("tomllib", reason="tomllib is Python >= 3.11")
ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_every_package_folder_is_listed() -> None:
    listed = set(PYPROJECT["tool"]["setuptools"]["packages"])
    found = {
        ".".join(p.parent.relative_to(ROOT).parts)
        for top in ("auv_coord_env", "baselines") for p in (ROOT / top).rglob("__init__.py")
    }
    assert found <= listed, f"add to [tool.setuptools] packages: {sorted(found - listed)}"
    data = listed - found
    mapping = PYPROJECT["tool"]["setuptools"]["package-dir"]
    for pkg in data:  # the data packages: mapped to a checkout folder, or below one
        base = next(k for k in mapping if pkg == k or pkg.startswith(k + "."))
        folder = ROOT / mapping[base] / Path(*pkg[len(base):].split(".")[1:])
        assert folder.is_dir(), (pkg, folder)


def test_shipped_paths_in_the_checkout() -> None:
    assert files.shipped_path("configs", "ppo.yaml") == ROOT / "configs" / "ppo.yaml"
    assert files.scenario_dir() == ROOT / "configs" / "scenarios"
    assert files.shipped_model("ppo_paper") == ROOT / "baselines" / "models" / "ppo_paper"
    assert {"ppo_paper", "ppo_paper_faults"} <= set(files.list_models())
    with pytest.raises(FileNotFoundError, match="no shipped model 'nope'; shipped: "):
        files.shipped_model("nope")
    with pytest.raises(ValueError, match="kind: expected one of"):
        files.shipped_path("data")


def test_default_config_paths_are_shipped() -> None:
    from auv_coord_env.rl.config import default_config_path
    from auv_coord_env.rl.rllib.config import default_config_path as rllib_path

    assert default_config_path("ppo") == files.shipped_path("configs", "ppo.yaml")
    assert rllib_path("ppo") == files.shipped_path("configs", "rllib_ppo.yaml")
    assert default_config_path("sac").is_file() and rllib_path("ppo").is_file()


def test_a_foreign_baselines_is_refused(tmp_path: Path) -> None:
    """Another distribution's top-level ``baselines`` first on the path: a clear error,
    not ``cannot import name 'make_policy'``."""
    (tmp_path / "baselines").mkdir()
    (tmp_path / "baselines" / "__init__.py").write_text("# OpenAI Baselines, say\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path), str(ROOT)]))
    proc = subprocess.run(
        [sys.executable, "-c", "from auv_coord_env._baselines import load; load()"],
        env=env, cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert proc.returncode != 0
    assert "is not auv-coord-env's scripted policies" in proc.stderr
    assert "shadows it" in proc.stderr


def test_our_baselines_is_accepted() -> None:
    from auv_coord_env._baselines import load

    mod = load()
    assert mod.__distribution__ == "auv-coord-env"
    assert Path(mod.__file__).parent == ROOT / "baselines"


def test_another_owner_of_baselines_is_named(tmp_path: Path, monkeypatch) -> None:
    """The import-time check names a distribution that claims ``baselines`` through its
    top_level.txt or (without one) its RECORD, and not this project or others."""
    import baselines

    def dist(name: str, **files: str) -> None:
        info = tmp_path / f"{name}-1.0.dist-info"
        info.mkdir()
        for fname, text in files.items():
            (info / fname.replace("_txt", ".txt")).write_text(text)

    dist("openai_baselines", top_level_txt="baselines\n")
    dist("other", RECORD="baselines/__init__.py,,\nbaselines/run.py,,\n")
    dist("auv_coord_env", top_level_txt="auv_coord_env\nbaselines\n")
    dist("unrelated", top_level_txt="unrelated\n")
    dist("unrelated2", RECORD="unrelated2/__init__.py,,\nbaselines_extra/x.py,,\n")
    monkeypatch.setattr(sys, "path", [str(tmp_path), str(tmp_path / "missing")])
    assert baselines._other_owners() == ["openai-baselines", "other"]
    monkeypatch.setattr(sys, "path", [str(tmp_path / "missing")])
    assert baselines._other_owners() == []
