"""Property-based fuzz suite (hypothesis) over config keys, graphs, fault specs, scenario
files and actions (issue 14).

The property, for every input:

* either a documented result - the config builds, the env resets and steps, and no
  observation or reward is NaN or infinite -
* or an exception of the documented type (exactly ``TypeError`` or ``ValueError``; a
  scenario path that does not exist: ``FileNotFoundError``) whose message names the key,
  the file or the agent, raised by this project's code, not from deep inside numpy (the
  raising frame is in ``auv_coord_env``; subclasses such as ``UnicodeDecodeError``,
  ``json.JSONDecodeError`` or numpy's ``AxisError`` fail the test).

Budget: the default suite runs a fixed, derandomised set of examples (the same every
run, well under 60 s in all); ``-m slow`` runs the same properties with many more random
examples.  ``docs/reliability.md`` lists the hand-picked bad inputs
(``tests/test_bad_inputs.py``).
"""

from __future__ import annotations

import json
import math
import tempfile
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from auv_coord_env.envs.config import EnvConfig
from auv_coord_env.envs.core import FleetCore
from auv_coord_env.envs.pettingzoo_env import parallel_env
from auv_coord_env.graph import CommGraph

_COMMON = {"deadline": None, "suppress_health_check": list(HealthCheck)}
FAST = {**_COMMON, "max_examples": 250, "derandomize": True}
SLOW = {**_COMMON, "max_examples": 3000}
BUDGETS = [pytest.param(FAST, id="fast"),
           pytest.param(SLOW, id="slow", marks=pytest.mark.slow)]

DOCUMENTED = (TypeError, ValueError)


def _outcome(fn: Callable[[], Any], names: Sequence[str],
             documented: tuple[type[Exception], ...] = DOCUMENTED) -> tuple[bool, Any]:
    """``(True, fn())``, or ``(False, exc)`` for an exception of exactly a documented type
    whose message names one of ``names`` and which was raised in this project's code.
    Anything else fails the test."""
    try:
        out = fn()
    except Exception as exc:
        msg = str(exc)
        event(f"{type(exc).__name__}: {msg.split(':')[0][:30]}")
        where = traceback.extract_tb(exc.__traceback__)[-1]
        assert type(exc) in documented, (
            f"undocumented {type(exc).__name__} ({where.filename}:{where.lineno}): {msg}")
        assert "auv_coord_env" in where.filename or "baselines" in where.filename, (
            f"{type(exc).__name__} raised inside {where.filename}:{where.lineno}: {msg}")
        assert any(n in msg for n in names), (
            f"{type(exc).__name__} names none of {list(names)}: {msg}")
        return False, exc
    event("accepted")
    return True, out


def _fly(cfg: EnvConfig, seed: int, actions: Sequence[float] = (0.0, 1.0, -1.0),
         n_worlds: int = 2) -> None:
    """Reset and step ``cfg`` a few times; every observation and reward must be finite."""
    core = FleetCore(cfg, n_worlds)
    # a model-mismatch draw that is no vehicle (documented) raises at reset
    ok, res = _outcome(lambda: core.reset(np.random.default_rng(seed)), ["model_mismatch"],
                       (ValueError,))
    if not ok:
        return
    assert np.isfinite(res.obs).all()
    for v in actions:
        a = np.full((n_worlds, core.n_vehicles, core.action_dim), v)
        with np.errstate(all="ignore"):
            res = core.step(a)
        assert np.isfinite(res.obs).all(), "NaN or inf in an observation"
        assert np.isfinite(res.reward).all(), "NaN or inf in a reward"
        done = res.terminated | res.truncated
        if done.any():
            core.reset_into(res, np.random.default_rng(seed + 1), done)
            assert np.isfinite(res.obs).all()


# --------------------------------------------------------------- strategies
_junk = st.one_of(st.none(), st.booleans(), st.text(max_size=4),
                  st.complex_numbers(max_magnitude=10, allow_nan=False),
                  st.lists(st.integers(-2, 2), max_size=3), st.dictionaries(
                      st.text(max_size=3), st.integers(), max_size=2))
_any_float = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                       st.sampled_from([0.0, -1.0, 1e-300, 1e300, math.nan, math.inf]))


def _num(good: st.SearchStrategy, bad: bool = True) -> st.SearchStrategy:
    """With ``bad``: mostly good values, some bad floats, some values of the wrong type;
    without: good values only (so that valid specs, whose faults really run, are common)."""
    return st.one_of(good, good, good, _any_float, _junk) if bad else good


_pos = st.floats(0.01, 50.0)
_prob = st.floats(0.0, 1.0)
_small_int = st.integers(0, 4)

_GRAPH_NAMES = st.sampled_from(["chain", "star", "complete", "leader_ring", "figure1",
                                "paper", "random_tree", "bogus", " Chain "])


@st.composite
def adjacency(draw: Any) -> Any:
    """Square-ish matrices of mostly valid, sometimes bad entries (lists or arrays)."""
    n = draw(st.integers(0, 5))
    m = draw(st.sampled_from([n, n, n, n + 1]))
    entry = st.one_of(st.sampled_from([0.0, 0.0, 1.0, 1.0, 0.5, 2, True]),
                      st.floats(0, 1e308), _any_float, st.just("1"), st.none(),
                      st.just(1 + 1j))
    good = draw(st.booleans())
    rows = []
    for i in range(n):
        row = []
        for j in range(m):
            if good:  # a valid pattern: row 0 and the diagonal zero, a path from v0
                v = 1.0 if (i > 0 and j == i - 1) else draw(st.sampled_from([0.0, 0.0, 1.0,
                                                                             0.3]))
                v = 0.0 if (i == 0 or i == j) else v
            else:
                v = draw(entry)
            row.append(v)
        rows.append(row)
    return np.array(rows, dtype=object) if draw(st.booleans()) and rows else rows


@st.composite
def graph_spec(draw: Any, n: int) -> Any:
    kind = draw(st.sampled_from(["name", "name", "edges", "preset-dict", "matrix", "junk"]))
    if kind == "name":
        return draw(_GRAPH_NAMES)
    if kind == "edges":
        edge = st.lists(st.one_of(st.integers(-1, n + 1), _junk), min_size=1, max_size=4)
        edges = draw(st.lists(edge, max_size=2 * n + 1))
        if draw(st.booleans()):  # a valid chain
            edges = [[i, i - 1] for i in range(1, n + 1)]
        return {"edges": edges}
    if kind == "preset-dict":
        d = {"preset": draw(_GRAPH_NAMES)}
        for key, val in (("seed", _num(st.integers(0, 9))),
                         ("extra_edges", _num(st.integers(0, 3))),
                         ("leader_links", _num(st.integers(1, 3))),
                         ("bogus", st.integers())):
            if draw(st.booleans()):
                d[key] = draw(val)
        return d
    if kind == "matrix":
        return draw(adjacency())
    return draw(_junk)


def _fault_dict(draw: Any, fields: dict[str, st.SearchStrategy], bad: bool) -> Any:
    if bad and draw(st.integers(0, 9)) == 0:
        return draw(_junk)
    names = [*fields, "bogus"] if bad else list(fields)
    keys = draw(st.lists(st.sampled_from(names), min_size=0 if bad else 1, max_size=4,
                         unique=True))
    return {k: draw(fields.get(k, st.integers())) for k in keys}


@st.composite
def link_faults(draw: Any, bad: bool | None = None) -> Any:
    bad = draw(st.booleans()) if bad is None else bad
    ge = st.fixed_dictionaries({"p_good_to_bad": _num(_prob, bad),
                                "p_bad_to_good": _num(_prob, bad)},
                               optional={"loss_in_bad": _num(_prob, bad)})
    return _fault_dict(draw, {
        "delay_steps": _num(_small_int, bad), "delay_jitter_steps": _num(_small_int, bad),
        "loss_probability": _num(_prob, bad),
        "gilbert_elliott": st.one_of(ge, _junk) if bad else ge,
        "message_period_steps": _num(st.integers(1, 4), bad),
        "staggered_phases": _num(st.booleans(), bad), "leader_faults": _num(st.booleans(), bad),
        "initial_handshake": _num(st.booleans(), bad), "max_age": _num(_pos, bad),
        "isolation": st.sampled_from(["hold", "zero", "bogus", 3][:4 if bad else 2]),
    }, bad)


@st.composite
def topology(draw: Any, n: int, bad: bool | None = None) -> Any:
    bad = draw(st.booleans()) if bad is None else bad
    graphs = graph_spec(n) if bad else st.sampled_from(["chain", "star", "complete"])
    sched = st.lists(st.tuples(_num(st.floats(0.0, 5.0), bad), graphs).map(list),
                     max_size=2)
    return _fault_dict(draw, {"schedule": st.one_of(sched, _junk) if bad else sched,
                              "p_fail": _num(_prob, bad), "p_recover": _num(_prob, bad),
                              "include_leader": _num(st.booleans(), bad)}, bad)


@st.composite
def disturbances(draw: Any, bad: bool | None = None) -> Any:
    bad = draw(st.booleans()) if bad is None else bad
    comp = {
        "current": st.fixed_dictionaries({}, optional={
            "north": _num(st.floats(-1, 1), bad), "down": _num(st.floats(-0.2, 0.2), bad)}),
        "pitch_moment": st.fixed_dictionaries({}, optional={
            "mean": _num(st.floats(-50, 50), bad), "spread": _num(st.floats(0, 20), bad),
            "sigma": _num(st.floats(0, 20), bad), "tau": _num(_pos, bad)}),
        "sensor_noise": st.fixed_dictionaries({}, optional={
            "depth_std": _num(st.floats(0, 0.5), bad),
            "pitch_std": _num(st.floats(0, 0.05), bad),
            "pitch_bias_max": _num(st.floats(0, 0.01), bad)}),
        "actuator_delay": st.fixed_dictionaries({}, optional={"steps": _num(_small_int, bad)}),
        "waves": st.fixed_dictionaries({}, optional={
            "heave_amplitude": _num(st.floats(-500, 500), bad),
            "pitch_amplitude": _num(st.floats(-500, 500), bad), "period": _num(_pos, bad),
            "direction": st.sampled_from([1, -1, 0, 2.0] if bad else [1, -1])}),
    }
    return _fault_dict(draw, {k: st.one_of(v, _junk) if bad else v for k, v in comp.items()},
                       bad)


@st.composite
def model_mismatch(draw: Any, bad: bool | None = None) -> Any:
    bad = draw(st.booleans()) if bad is None else bad
    rel = st.dictionaries(st.sampled_from(["mass", "M_uw", "M_uq", "Z_uw"]
                                          + (["bogus"] if bad else [])),
                          _num(st.floats(0, 0.5), bad), max_size=2)
    return _fault_dict(draw, {"uniform": _num(st.floats(0, 0.3), bad), "relative": rel,
                              "z_g": _num(st.floats(0, 0.01), bad),
                              "x_g": _num(st.floats(0, 0.01), bad),
                              "buoyancy": _num(st.floats(0, 50), bad)}, bad)


@st.composite
def config_kwargs(draw: Any) -> dict[str, Any]:
    """A few config keys, each mostly valid, sometimes out of range or of the wrong type."""
    n = draw(st.integers(1, 5))
    bad = draw(st.booleans())  # clean examples (all values valid) are half of them
    junk = _junk if bad else st.nothing()
    depths = st.lists(_num(st.floats(0.5, 40.0), bad), min_size=max(n - 1, 0), max_size=n + 1)
    schedule = st.lists(st.tuples(_num(st.floats(0, 100), bad),
                                  _num(st.floats(0, 50), bad)).map(list), min_size=1, max_size=3)
    pool: dict[str, st.SearchStrategy] = {
        "n_vehicles": _num(st.just(n), bad),
        "graph": graph_spec(n) if bad else st.sampled_from(["chain", "star", "complete"]),
        "graph_seed": _num(st.integers(0, 9), bad),
        "vehicle": st.one_of(st.sampled_from(["paper", "remus100", "nope"][:3 if bad else 2]),
                             junk,
                             st.fixed_dictionaries({"preset": st.sampled_from(
                                 ["paper", "x"][:2 if bad else 1])},
                                                   optional={"scale": st.dictionaries(
                                                       st.sampled_from(["M_uw", "mass", "q"]
                                                                       [:3 if bad else 2]),
                                                       _num(st.floats(0.5, 1.5), bad),
                                                       max_size=2)})),
        "initial_depths": st.one_of(depths, junk),
        "initial_depth_range": st.one_of(st.lists(_num(st.floats(0.5, 40), bad), min_size=1,
                                                  max_size=3), junk),
        "initial_speed": st.one_of(st.none(), _num(st.floats(0.1, 5), bad)),
        "desired_depth": st.one_of(_num(st.floats(0, 60), bad), schedule),
        "control_dt": _num(st.floats(0.01, 0.5), bad),
        "substeps": _num(st.integers(1, 3), bad),
        "episode_steps": st.one_of(_num(st.integers(1, 40), bad),
                                   st.just(10**13) if bad else st.nothing()),
        "episode_duration": _num(st.floats(0.5, 20), bad),
        "max_depth": _num(st.floats(1, 200), bad),
        "max_pitch": _num(st.floats(0.1, 3.2), bad),
        "depth_error_scale": _num(_pos, bad),
        "pitch_error_scale": _num(_pos, bad),
        "team_reward": _num(_prob, bad),
        "along_track_spacing": _num(_pos, bad),
        "message_dim": st.one_of(_num(_small_int, bad),
                                 st.just(10**9) if bad else st.nothing()),
        "n_slots": st.one_of(st.none(), _num(st.integers(0, 6), bad)),
        "reward_weights": st.one_of(st.dictionaries(
            st.sampled_from(["depth", "pitch", "effort", "termination", "bogus"]
                            [:5 if bad else 4]),
            _num(st.floats(0, 10), bad), max_size=3), junk),
        "render_mode": st.sampled_from([None, "rgb_array", "bogus"][:3 if bad else 2]),
        "link_faults": link_faults(bad=bad),
        "topology": topology(n, bad=bad),
        "disturbances": disturbances(bad=bad),
        "model_mismatch": model_mismatch(bad=bad),
        "preset": st.sampled_from(["paper", "single", "chain5", "bogus"][:4 if bad else 3]),
    }
    if bad:
        pool["bogus_key"] = st.integers()
    keys = draw(st.lists(st.sampled_from(sorted(pool)), min_size=1, max_size=6, unique=True))
    kw = {k: draw(pool[k]) for k in keys}
    if "n_vehicles" in kw and "initial_depths" not in kw and "initial_depth_range" not in kw:
        kw["initial_depth_range"] = [5.0, 15.0]
    if "episode_steps" in kw and "episode_duration" not in kw:
        kw.setdefault("episode_duration", None)
    elif "episode_steps" not in kw:
        kw["episode_steps"] = 20  # keep the episodes short
        kw["episode_duration"] = None
    return kw


def _names(kw: dict[str, Any]) -> list[str]:
    """What an error about ``kw`` may name: its keys (a fault key also by its fields)."""
    return [*kw, "initial_depths", "initial_depth_range", "episode_steps", "episode_duration"]


# ------------------------------------------------------------------ properties
@pytest.mark.parametrize("budget", BUDGETS)
def test_fuzz_config_keys(budget):
    """Any mix of config keys: a config whose env resets and steps with finite
    observations and rewards, or TypeError/ValueError naming a key."""

    @settings(**budget)
    @given(kw=config_kwargs(), seed=st.integers(0, 2**16))
    def check(kw, seed):
        ok, cfg = _outcome(lambda: EnvConfig.from_kwargs(**kw), _names(kw))
        if ok:
            _fly(cfg, seed)

    check()


@pytest.mark.parametrize("budget", BUDGETS)
def test_fuzz_graphs(budget):
    """Any adjacency: a CommGraph in which every vehicle's normalised row sums to 1 (it
    hears someone) with a finite L^-1, or ValueError naming ``adjacency``; through the
    config, any graph spec: a config, or TypeError/ValueError naming ``graph``."""

    @settings(**budget)
    @given(adj=adjacency(), n=st.integers(1, 4), data=st.data())
    def check(adj, n, data):
        ok, g = _outcome(lambda: CommGraph(adj), ["adjacency"], (ValueError,))
        if ok:
            rows = g.normalized_adjacency[1:].sum(axis=1)
            assert np.allclose(rows, 1.0), rows
            assert np.isfinite(g.normalized_laplacian_inverse).all()
        spec = data.draw(graph_spec(n))
        kw = {"n_vehicles": n, "graph": spec, "initial_depth_range": [5.0, 15.0],
              "episode_steps": 5, "episode_duration": None}
        ok, cfg = _outcome(lambda: EnvConfig.from_kwargs(**kw), ["graph", "n_vehicles"])
        if ok:
            _fly(cfg, 0, actions=(0.3,))

    check()


@pytest.mark.parametrize("budget", BUDGETS)
def test_fuzz_fault_specs(budget):
    """Any fault spec, on the paper, single-vehicle and star setups: an env that steps
    with finite observations and rewards, or TypeError/ValueError naming the fault key."""

    @settings(**budget)
    @given(base=st.sampled_from([{}, {"preset": "single"},
                                 {"n_vehicles": 4, "graph": "star",
                                  "initial_depth_range": [5.0, 15.0]}]),
           lf=st.one_of(st.none(), link_faults()), topo=st.one_of(st.none(), topology(3)),
           dist=st.one_of(st.none(), disturbances()),
           mm=st.one_of(st.none(), model_mismatch()), seed=st.integers(0, 2**16))
    def check(base, lf, topo, dist, mm, seed):
        kw = {**base, "episode_steps": 10, "episode_duration": None}
        for key, spec in (("link_faults", lf), ("topology", topo), ("disturbances", dist),
                          ("model_mismatch", mm)):
            if spec is not None:
                kw[key] = spec
        ok, cfg = _outcome(lambda: EnvConfig.from_kwargs(**kw), _names(kw))
        if ok:
            _fly(cfg, seed, actions=(0.5, -0.5, 1.0, np.nan))

    check()


@st.composite
def scenario_bytes(draw: Any) -> tuple[str, bytes]:
    """(suffix, content) of a scenario file: YAML or JSON of fuzzed keys, or garbage."""
    suffix = draw(st.sampled_from([".yaml", ".yml", ".json"]))
    kind = draw(st.sampled_from(["keys", "keys", "keys", "text", "bytes", "list", "dup"]))
    if kind == "keys":
        kw = draw(config_kwargs())
        kw = json.loads(json.dumps(kw, default=lambda o: None if isinstance(o, complex)
                                   else (o.tolist() if isinstance(o, np.ndarray) else str(o)),
                                   allow_nan=True))
        text = json.dumps(kw) if suffix == ".json" else yaml.safe_dump(kw)
        return suffix, text.encode()
    if kind == "text":
        return suffix, draw(st.text(max_size=40)).encode()
    if kind == "list":
        return suffix, b"[1, 2, 3]\n"
    if kind == "dup":
        return suffix, (b'{"n_vehicles": 2, "n_vehicles": 3}' if suffix == ".json"
                        else b"n_vehicles: 2\nn_vehicles: 3\n")
    return suffix, draw(st.binary(max_size=40))


@pytest.mark.parametrize("budget", BUDGETS)
def test_fuzz_scenario_files(budget):
    """Any scenario file: a config that steps, or TypeError/ValueError naming the file or
    a key (never a bare UnicodeDecodeError or JSONDecodeError)."""

    @settings(**budget)
    @given(content=scenario_bytes())
    def check(content):
        suffix, data = content
        with tempfile.TemporaryDirectory() as d:
            path = Path(d) / f"fuzzed{suffix}"
            path.write_bytes(data)
            keys = []
            try:
                loaded = yaml.safe_load(data) if suffix != ".json" else json.loads(data)
                keys = [str(k) for k in loaded] if isinstance(loaded, dict) else []
            except Exception:
                pass
            ok, cfg = _outcome(lambda: EnvConfig.from_kwargs(scenario=str(path)),
                               [path.name, "scenario", *keys, *_names({})])
            if ok:
                _fly(cfg.replace(episode_steps=5, episode_duration=None), 0, actions=(0.2,))

    check()


_action_value = st.one_of(
    st.lists(st.floats(-3, 3), min_size=3, max_size=3).map(np.array),
    st.lists(_any_float, min_size=3, max_size=3).map(np.array),
    st.lists(st.floats(-1, 1), min_size=0, max_size=4),
    st.lists(st.one_of(st.floats(-1, 1), st.text(max_size=2), st.none()), min_size=3,
             max_size=3),
    st.lists(st.complex_numbers(max_magnitude=2), min_size=3, max_size=3).map(np.array),
    _junk, _any_float,
)


@pytest.mark.parametrize("budget", BUDGETS)
def test_fuzz_actions(budget):
    """Any actions, in the parallel env, the AEC env and the Gymnasium envs: a step with
    finite observations and rewards, or ValueError naming the agent (or ``actions``)."""
    import gymnasium

    import auv_coord_env  # noqa: F401  (registers the ids)
    from auv_coord_env.envs.pettingzoo_env import env as aec_env

    par, aec = parallel_env(), aec_env()
    gym = gymnasium.make("auv_coord_env/DepthControl-v0").unwrapped
    agents = par.possible_agents

    @settings(**budget)
    @given(actions=st.one_of(
        st.dictionaries(st.sampled_from([*agents, "auv_9", 3]), _action_value, max_size=4),
        st.fixed_dictionaries(dict.fromkeys(agents, _action_value)), _junk, _action_value),
        one=_action_value)
    def check(actions, one):
        par.reset(seed=0)
        ok, out = _outcome(lambda: par.step(actions), ["auv_", "actions"], (ValueError,))
        if ok:
            obs, rew, *_ = out
            assert all(np.isfinite(o).all() for o in obs.values())
            assert all(math.isfinite(r) for r in rew.values())
        aec.reset(seed=0)
        agent = aec.agent_selection
        ok, _ = _outcome(lambda: aec.step(one), [agent], (ValueError,))
        if not ok:  # a rejected action is dropped: the agent may act again
            assert aec.agent_selection == agent
            aec.step(np.zeros(3))
        gym.reset(seed=0)
        ok, out = _outcome(lambda: gym.step(one[:1] if isinstance(one, (list, np.ndarray))
                                            else one), ["action"], (ValueError,))
        if ok:
            assert np.isfinite(out[0]).all() and math.isfinite(out[1])

    check()
