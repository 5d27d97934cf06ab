"""The table of bad inputs of ``docs/reliability.md``, and the test that each gets what the
table says (issue 14).

:data:`BAD_INPUTS` is the one source: :func:`test_bad_input` runs every row, and
:func:`test_the_doc_table_is_this_table` checks that the table between the markers in
``docs/reliability.md`` is :func:`render_table` of it.  After editing the rows, rewrite
the doc with ``python tests/test_bad_inputs.py --write``.
"""

from __future__ import annotations

import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

DOC = Path(__file__).resolve().parent.parent / "docs" / "reliability.md"
START, END = "<!-- bad-inputs:start (generated) -->", "<!-- bad-inputs:end -->"


@dataclass(frozen=True)
class BadInput:
    """One row: where, the input (as the user would write it), the call, and what it gets:
    an exception type whose message contains ``names``, or (``error=None``) a documented
    result that ``check`` accepts."""

    area: str
    given: str
    call: Callable[[], Any]
    error: type[Exception] | None
    names: str
    check: Callable[[Any], bool] | None = None
    result: str = ""


# ------------------------------------------------------------------ helpers
def _cfg(**kw: Any) -> Any:
    from auv_coord_env.envs.config import EnvConfig

    return EnvConfig.from_kwargs(**kw)


def _par(**kw: Any) -> Any:
    from auv_coord_env.envs.pettingzoo_env import parallel_env

    e = parallel_env(**kw)
    e.reset(seed=0)
    return e


def _par_step(actions: Callable[[Any], Any], **kw: Any) -> Any:
    e = _par(**kw)
    return e.step(actions(e))


def _good(e: Any, **override: Any) -> dict[str, Any]:
    return {**{a: np.zeros(3) for a in e.agents}, **override}


def _gym(env_id: str = "auv_coord_env/DepthControl-v0") -> Any:
    import gymnasium

    import auv_coord_env  # noqa: F401  (registers the ids)

    g = gymnasium.make(env_id)
    g.reset(seed=0)
    return g


def _vec() -> Any:
    import gymnasium

    import auv_coord_env  # noqa: F401

    v = gymnasium.make_vec("auv_coord_env/FleetDepthControl-v0", num_envs=2,
                           vectorization_mode="vector_entry_point")
    v.reset(seed=0)
    return v


def _aec_retry() -> Any:
    """A NaN action in the AEC env, then a full round of good actions."""
    from auv_coord_env.envs.pettingzoo_env import env as aec_env

    e = aec_env()
    e.reset(seed=0)
    try:
        e.step(np.full(3, np.nan))
    except ValueError:
        pass
    for _ in e.possible_agents:
        e.step(np.zeros(3))
    return e.unwrapped.core.steps[0]


def _scenario(name: str, content: bytes) -> Any:
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / name
        p.write_bytes(content)
        return _cfg(scenario=str(p))


def _graph(adj: Any) -> Any:
    from auv_coord_env.graph import CommGraph

    return CommGraph(adj)


def _core_nan() -> Any:
    from auv_coord_env.envs.config import EnvConfig
    from auv_coord_env.envs.core import FleetCore

    core = FleetCore(EnvConfig(), 1)
    core.reset(np.random.default_rng(0))
    a = np.zeros((1, core.n_vehicles, core.action_dim))
    a[0, 0, 0] = np.nan
    return core.step(a)


def _overflow() -> np.ndarray:
    adj = np.zeros((3, 3))
    adj[1, 0] = 1.0
    adj[2, 0] = adj[2, 1] = 1e308
    return adj


def _pid_remus() -> Any:
    from auv_coord_env.envs.pettingzoo_env import parallel_env
    from baselines import make_policy

    return make_policy("pid", parallel_env(vehicle="remus100"))


def _leader_faults_single() -> Any:
    e = _gym_with(link_faults={"leader_faults": True, "loss_probability": 0.5})
    return e.step(np.zeros(1))


def _gym_with(**kw: Any) -> Any:
    import gymnasium

    import auv_coord_env  # noqa: F401

    g = gymnasium.make("auv_coord_env/DepthControl-v0", **kw)
    g.reset(seed=0)
    return g


def _clipped(value: float) -> bool:
    """Stepping with ``value`` gives the same observations as stepping with its clip."""
    a = _par_step(lambda e: _good(e, auv_1=np.array([value, 0, 0])))
    b = _par_step(lambda e: _good(e, auv_1=np.array([np.clip(value, -1, 1), 0, 0])))
    return _finite_step(a) and all(np.array_equal(a[0][k], b[0][k]) for k in a[0])


def _finite_step(out: Any) -> bool:
    obs, rew = out[0], out[1]
    if isinstance(obs, dict):
        return all(np.isfinite(o).all() for o in obs.values()) and all(
            np.isfinite(r) for r in rew.values())
    return bool(np.isfinite(obs).all() and np.isfinite(rew))


# ------------------------------------------------------------------ the table
BAD_INPUTS: list[BadInput] = [
    # config keys
    BadInput("config", "bogus_key=1", lambda: _cfg(bogus_key=1), TypeError, "bogus_key"),
    BadInput("config", "n_vehicles=0", lambda: _cfg(n_vehicles=0), ValueError, "n_vehicles"),
    BadInput("config", "n_vehicles=2.5", lambda: _cfg(n_vehicles=2.5), TypeError, "n_vehicles"),
    BadInput("config", "n_vehicles=10**9", lambda: _cfg(n_vehicles=10**9, graph="chain",
                                                        initial_depth_range=[1, 2]),
             ValueError, "n_vehicles"),
    BadInput("config", "control_dt=1e-300", lambda: _cfg(control_dt=1e-300), ValueError,
             "control_dt"),
    BadInput("config", "control_dt=nan", lambda: _cfg(control_dt=float("nan")), ValueError,
             "control_dt"),
    BadInput("config", "control_dt='0.05'", lambda: _cfg(control_dt="0.05"), TypeError,
             "control_dt"),
    BadInput("config", "episode_steps=10**13", lambda: _cfg(episode_steps=10**13),
             ValueError, "episode_steps"),
    BadInput("config", "episode_duration=1e300", lambda: _cfg(episode_duration=1e300),
             ValueError, "episode_duration"),
    BadInput("config", "substeps=10**9", lambda: _cfg(substeps=10**9), ValueError,
             "substeps"),
    BadInput("config", "message_dim=10**9", lambda: _cfg(message_dim=10**9), ValueError,
             "message_dim"),
    BadInput("config", "max_pitch=4.0 (> pi)", lambda: _cfg(max_pitch=4.0), ValueError,
             "max_pitch"),
    BadInput("config", "team_reward=True", lambda: _cfg(team_reward=True), TypeError,
             "team_reward"),
    BadInput("config", "initial_depths=[1, 2] for 3 vehicles",
             lambda: _cfg(initial_depths=[1.0, 2.0]), ValueError, "initial_depths"),
    BadInput("config", "initial_depths='abc'", lambda: _cfg(initial_depths="abc"), TypeError,
             "initial_depths"),
    BadInput("config", "desired_depth=-5", lambda: _cfg(desired_depth=-5.0), ValueError,
             "desired_depth"),
    BadInput("config", "reward_weights={'depth': -1}",
             lambda: _cfg(reward_weights={"depth": -1}), ValueError, "reward_weights"),
    BadInput("config", "vehicle='nope'", lambda: _cfg(vehicle="nope"), ValueError, "vehicle"),
    BadInput("config", "preset='nope'", lambda: _cfg(preset="nope"), ValueError, "preset"),
    # graphs
    BadInput("graph", "adjacency weights 1e308 (row sum overflows)", lambda: _graph(_overflow()),
             ValueError, "overflow"),
    BadInput("graph", "adjacency entries '0' / '1' (strings)",
             lambda: _graph([["0", "0"], ["1", "0"]]), ValueError, "real numbers"),
    BadInput("graph", "adjacency with NaN", lambda: _graph([[0, 0], [float("nan"), 0]]),
             ValueError, "finite"),
    BadInput("graph", "adjacency with a self-loop", lambda: _graph([[0, 0], [1, 1]]),
             ValueError, "diagonal"),
    BadInput("graph", "a vehicle with no path from v0",
             lambda: _graph([[0, 0, 0], [1, 0, 0], [0, 0, 0]]), ValueError, "no path"),
    BadInput("graph", "graph='random_tree' without graph_seed",
             lambda: _cfg(graph="random_tree"), ValueError, "graph"),
    BadInput("graph", "graph={'edges': [[1, 0, 'a']]}",
             lambda: _cfg(n_vehicles=1, graph={"edges": [[1, 0, "a"]]}, initial_depths=[5.0]),
             TypeError, "graph.edges[0]"),
    # faults
    BadInput("faults", "link_faults={'loss_probability': 2}",
             lambda: _cfg(link_faults={"loss_probability": 2}), ValueError,
             "link_faults.loss_probability"),
    BadInput("faults", "link_faults={'bogus': 1}", lambda: _cfg(link_faults={"bogus": 1}),
             TypeError, "link_faults"),
    BadInput("faults", "topology={'p_fail': -1}", lambda: _cfg(topology={"p_fail": -1}),
             ValueError, "topology.p_fail"),
    BadInput("faults", "disturbances={'waves': 5}", lambda: _cfg(disturbances={"waves": 5}),
             TypeError, "disturbances.waves"),
    BadInput("faults", "model_mismatch={'relative': {'mass': 2}}",
             lambda: _cfg(model_mismatch={"relative": {"mass": 2}}), ValueError,
             "model_mismatch.relative"),
    BadInput("faults", "leader link faults with no vehicle-to-vehicle link (DepthControl-v0)",
             _leader_faults_single, None, "", _finite_step, "steps, finite"),
    # scenario files
    BadInput("scenario file", "not UTF-8 (byte 0xff)",
             lambda: _scenario("bad.yaml", b"n_vehicles: 2\n# \xff\n"), ValueError,
             "not valid UTF-8"),
    BadInput("scenario file", "a duplicate YAML key",
             lambda: _scenario("dup.yaml", b"n_vehicles: 2\nn_vehicles: 3\n"), ValueError,
             "duplicate key 'n_vehicles'"),
    BadInput("scenario file", "a duplicate JSON key",
             lambda: _scenario("dup.json", b'{"n_vehicles": 2, "n_vehicles": 3}'),
             ValueError, "n_vehicles"),
    BadInput("scenario file", "invalid JSON", lambda: _scenario("bad.json", b"{n_vehicles"),
             ValueError, "bad.json"),
    BadInput("scenario file", "a list at the top level",
             lambda: _scenario("list.yaml", b"[1, 2]\n"), TypeError, "list.yaml"),
    BadInput("scenario file", "an unknown key", lambda: _scenario("k.yaml", b"bogus: 1\n"),
             TypeError, "bogus"),
    BadInput("scenario file", "scenario='/no/such.yaml'",
             lambda: _cfg(scenario="/no/such.yaml"), FileNotFoundError, "scenario"),
    # actions
    BadInput("actions (parallel)", "{'auv_2': ['0.5', '0', '0']} (strings)",
             lambda: _par_step(lambda e: _good(e, auv_2=["0.5", "0", "0"])), ValueError,
             "agent 'auv_2'"),
    BadInput("actions (parallel)", "{'auv_1': [0.5+1j, 0, 0]} (complex)",
             lambda: _par_step(lambda e: _good(e, auv_1=np.array([0.5 + 1j, 0, 0]))),
             ValueError, "agent 'auv_1'"),
    BadInput("actions (parallel)", "None (not a dict)", lambda: _par_step(lambda e: None),
             ValueError, "expected a dict"),
    BadInput("actions (parallel)", "an ndarray (not a dict)",
             lambda: _par_step(lambda e: np.zeros((3, 3))), ValueError, "expected a dict"),
    BadInput("actions (parallel)", "a missing agent",
             lambda: _par_step(lambda e: {"auv_1": np.zeros(3)}), ValueError, "auv_2"),
    BadInput("actions (parallel)", "an unknown agent 'auv_9'",
             lambda: _par_step(lambda e: _good(e, auv_9=np.zeros(3))), ValueError, "auv_9"),
    BadInput("actions (parallel)", "a wrong shape", lambda: _par_step(
        lambda e: _good(e, auv_2=np.zeros(2))), ValueError, "agent 'auv_2'"),
    BadInput("actions (parallel)", "NaN", lambda: _par_step(
        lambda e: _good(e, auv_3=np.array([0.0, np.nan, 0.0]))), ValueError,
             "agent 'auv_3': must be finite"),
    BadInput("actions (parallel)", "5.0 (out of range)", lambda: _clipped(5.0), None, "",
             lambda same: same, "clipped to [-1, 1] (the same step as 1.0)"),
    BadInput("actions (AEC)", "NaN, then a round of good actions", _aec_retry, None, "",
             lambda steps: steps == 1, "the bad action is dropped; the env steps"),
    BadInput("actions (Gymnasium)", "['0.5'] (a string)", lambda: _gym().step(["0.5"]),
             ValueError, "action:"),
    BadInput("actions (Gymnasium)", "[inf]", lambda: _gym().step([np.inf]), ValueError,
             "must be finite"),
    BadInput("actions (vector)", "[[1+1j, 0, 0], ...] (complex)",
             lambda: _vec().step(np.full((2, 3), 1 + 1j)), ValueError, "actions"),
    BadInput("actions (core)", "FleetCore.step with a NaN action", _core_nan, None, "",
             lambda r: bool(np.isfinite(r.reward).all() and r.terminated[0]),
             "world terminated (non_finite), rewards finite"),
    # seeds
    BadInput("seed", "reset(seed=-1) (parallel)", lambda: _par().reset(seed=-1), ValueError,
             "seed"),
    BadInput("seed", "reset(seed=1.5) (parallel)", lambda: _par().reset(seed=1.5), TypeError,
             "seed"),
    BadInput("seed", "reset(seed='a') (Gymnasium)", lambda: _gym().reset(seed="a"), TypeError,
             "seed"),
    # scripted policies
    BadInput("policy", "default PID on vehicle='remus100'", _pid_remus, None, "",
             lambda p: True, "`EnvelopeWarning` (documented: max_pitch at step 45)"),
]


def render_table() -> str:
    """The markdown table of :data:`BAD_INPUTS`."""
    lines = ["| area | input | result | the message names |", "|---|---|---|---|"]
    for row in BAD_INPUTS:
        result = f"`{row.error.__name__}`" if row.error else (row.result or "accepted")
        names = f"`{row.names}`" if row.names else ""
        given = row.given.replace("|", "\\|")
        lines.append(f"| {row.area} | {given} | {result} | {names} |")
    return "\n".join(lines)


@pytest.mark.parametrize("row", BAD_INPUTS, ids=[f"{r.area}: {r.given}" for r in BAD_INPUTS])
def test_bad_input(row: BadInput, recwarn):
    if row.error is None:
        out = row.call()
        assert row.check is not None and row.check(out), row.given
        return
    with pytest.raises(row.error) as info:
        row.call()
    assert type(info.value) is row.error  # exactly (UnicodeDecodeError is a ValueError)
    assert row.names in str(info.value), str(info.value)


def test_policy_row_warns():
    from baselines import EnvelopeWarning

    with pytest.warns(EnvelopeWarning):
        _pid_remus()


def test_the_doc_table_is_this_table():
    text = DOC.read_text()
    assert START in text and END in text, f"{DOC}: markers missing"
    block = text.split(START, 1)[1].split(END, 1)[0].strip()
    assert block == render_table(), ("docs/reliability.md is out of step with "
                                     "tests/test_bad_inputs.py; run "
                                     "`python tests/test_bad_inputs.py --write`")


def _write_doc() -> None:
    text = DOC.read_text()
    head, rest = text.split(START, 1)
    tail = rest.split(END, 1)[1]
    DOC.write_text(f"{head}{START}\n{render_table()}\n{END}{tail}")


if __name__ == "__main__":
    if sys.argv[1:] == ["--write"]:
        _write_doc()
    else:
        print(render_table())
