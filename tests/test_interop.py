"""Other libraries on the env (issue 13, point 3; docs/interop.md).

Each test skips, saying what to install, when its library is missing: ``make interop``
installs them (the CPU torch first, then torchrl, tensordict, supersuit and BenchMARL
with torch pinned).  They run in the default suite where installed.
"""

from __future__ import annotations

import numpy as np
import pytest

HOW = "make interop (pip install torch==2.13.0, then -e '.[interop]' and benchmarl)"


def _need(module: str):
    return pytest.importorskip(module, reason=f"{module} is not installed: {HOW}")


def test_torchrl_pettingzoo_wrapper_specs_and_rollout() -> None:
    _need("torchrl")
    import torch
    from torchrl.envs.utils import check_env_specs

    from auv_coord_env.interop import torchrl_env

    env = torchrl_env(seed=0, episode_steps=30, link_faults={"loss_probability": 0.1})
    check_env_specs(env)  # specs vs. what reset/step return, infos included
    td = env.rollout(40, break_when_any_done=False)  # through one truncation and reset
    assert td["auv", "observation"].shape == (40, 3, 27)
    assert td["auv", "observation"].dtype == torch.float32
    info = td["next", "auv", "info"]
    assert {"reward_depth", "termination_code", "isolated"} <= set(info.keys())
    assert td["next", "truncated"][29].all() and not td["next", "truncated"][28].any()
    assert torch.isfinite(td["next", "auv", "reward"]).all()


def test_benchmarl_mappo_runs_a_few_hundred_frames() -> None:
    """The docs' BenchMARL snippet: MAPPO for 300 frames (one iteration)."""
    _need("benchmarl")
    ns = _run_snippet("benchmarl")
    assert ns["exp"].total_frames == 300 and ns["exp"].n_iters_performed == 1


def test_supersuit_sb3_with_seed_is_reproducible_and_keeps_truncation() -> None:
    """The docs' SuperSuit snippet: PPO(..., seed=0) runs, twice alike; truncation is
    reported as SB3 expects."""
    _need("supersuit")
    _need("stable_baselines3")
    from auv_coord_env.interop import supersuit_vec_env

    runs = [_run_snippet("supersuit-sb3")["model"] for _ in range(2)]
    w = [m.policy.state_dict()["action_net.weight"].numpy() for m in runs]
    np.testing.assert_array_equal(w[0], w[1])  # seed=0 works and fixes the run
    venv = supersuit_vec_env(2, episode_steps=3)
    venv.seed(5)
    venv.reset()
    for _ in range(3):
        venv.step_async(np.zeros((6, 3), dtype=np.float32))
        _, _, dones, infos = venv.step_wait()
    assert dones.all()
    assert all(i["TimeLimit.truncated"] and "terminal_observation" in i for i in infos)


# ----------------------------------------------------------- docs/interop.md snippets
def _snippets() -> list[tuple[str, list[str], str]]:
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "interop.md").read_text()
    out = []
    for block in re.findall(r"```python\n(.*?)```", text, re.S):
        m = re.match(r"# snippet: (\S+) \(needs: ([^)]*)\)\n", block)
        assert m, f"a python block of docs/interop.md has no '# snippet:' line:\n{block}"
        out.append((m.group(1), [n.strip() for n in m.group(2).split(",")], block))
    return out


SNIPPETS = _snippets()


def test_every_library_of_the_issue_has_a_snippet() -> None:
    names = {name for name, _, _ in SNIPPETS}
    assert {"rllib", "torchrl", "benchmarl", "supersuit-sb3", "cleanrl-loop",
            "gymnasium-module-id"} <= names


def _run_snippet(name: str) -> dict:
    """Run the snippet ``name`` of docs/interop.md; its namespace."""
    (code,) = [c for n, _, c in SNIPPETS if n == name]
    ns: dict = {"__name__": f"snippet_{name}"}
    exec(compile(code, f"docs/interop.md:{name}", "exec"), ns)
    return ns


#: Snippets with a test of their own above (run there once, with more checks).
_OWN_TEST = {"benchmarl", "supersuit-sb3"}


@pytest.mark.parametrize(("name", "needs"), [(n, d) for n, d, _ in SNIPPETS
                                             if n not in _OWN_TEST],
                         ids=[n for n, _, _ in SNIPPETS if n not in _OWN_TEST])
def test_docs_snippet(name: str, needs: list[str]) -> None:
    for module in needs:
        _need(module)
    _run_snippet(name)
