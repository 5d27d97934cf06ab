"""Regression tests of the defects of issue 14 (one test per defect, named after it).

Each test reproduced its defect on the tree before the fix (or, where an earlier
re-layering had fixed it already, checks that it stays fixed).
"""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest

import auv_coord_env  # noqa: F401  (registers the Gymnasium ids)
from auv_coord_env.envs.config import MAX_EPISODE_STEPS, EnvConfig
from auv_coord_env.envs.core import FleetCore
from auv_coord_env.envs.pettingzoo_env import env as aec_env
from auv_coord_env.envs.pettingzoo_env import parallel_env
from auv_coord_env.graph import CommGraph

STAR4 = {"n_vehicles": 4, "graph": "star", "initial_depths": [10.0, 12.0, 14.0, 16.0]}


def _run(config: dict, backend: str = "numpy", n_worlds: int = 2, steps: int = 5):
    core = FleetCore(EnvConfig.from_kwargs(**config), n_worlds, backend=backend)
    core.reset(np.random.default_rng(0))
    res = None
    for _ in range(steps):
        res = core.step(np.zeros((n_worlds, core.n_vehicles, core.action_dim)))
    assert res is not None
    assert np.isfinite(res.obs).all() and np.isfinite(res.reward).all()
    return res


# ------------------------------------------------------------------ defect 1
@pytest.mark.parametrize("config", [
    {"preset": "single", "link_faults": {"loss_probability": 0.2}},
    {"preset": "single", "link_faults": {"leader_faults": True, "loss_probability": 0.1}},
    {"preset": "single", "link_faults": {"leader_faults": True, "delay_steps": 2,
                                       "initial_handshake": True}},
    {"preset": "single", "link_faults": {"delay_steps": 2}},
    {"preset": "single", "topology": {"p_fail": 0.2, "p_recover": 0.5, "include_leader": True}},
    dict(STAR4, link_faults={"loss_probability": 0.3, "leader_faults": True}),
    dict(STAR4, topology={"p_fail": 0.2, "p_recover": 0.5, "include_leader": True},
         link_faults={"leader_faults": True}),
], ids=["single-loss", "single-leader-loss", "single-leader-delay-handshake", "single-delay",
        "single-markov-leader", "star-leader-loss", "star-markov-leader"])
def test_link_faults_with_no_vehicle_to_vehicle_link(config):
    """Defect 1: K = 0 (nobody hears another vehicle) with leader link faults crashed in
    ``Network._arrivals`` (the leader links were told apart by ``offset == 0``)."""
    res = _run(config)
    assert res.obs.shape[-1] == 9  # no slot


def test_link_faults_with_no_vehicle_to_vehicle_link_gymnasium():
    """Defect 1 as reported: ``DepthControl-v0`` with leader faults."""
    e = gymnasium.make("auv_coord_env/DepthControl-v0",
                       link_faults={"leader_faults": True, "loss_probability": 0.5})
    obs, _ = e.reset(seed=0)
    for _ in range(5):
        obs, r, *_ = e.step(np.zeros(1))
    assert np.isfinite(obs).all() and np.isfinite(r)


# ------------------------------------------------------------------ defect 2
def test_adjacency_row_sum_overflow_is_an_error():
    """Defect 2: weights of 1e308 overflowed the row sum, so the vehicle silently heard
    nobody (a row of zeros after normalisation)."""
    adj = np.zeros((3, 3))
    adj[1, 0] = 1.0
    adj[2, 0] = adj[2, 1] = 1e308
    with pytest.raises(ValueError, match=r"adjacency: the row sums .* rows \[2\]"):
        CommGraph(adj)
    with pytest.raises(ValueError, match="graph: .*overflow"):
        EnvConfig(n_vehicles=2, graph=adj, initial_depths=(1.0, 2.0))
    # large but summable weights normalise as the binary graph does
    adj[2, 0] = adj[2, 1] = 1e300
    assert np.allclose(CommGraph(adj).normalized_adjacency[2], [0.5, 0.5, 0.0])


@pytest.mark.parametrize("adj", [
    [["0", "0", "0"], ["1", "0", "0"], ["0", "1", "0"]],
    [[0, 0, 0], [1, 0, 0], [0, "1", 0]],
    np.array([["0", "0", "0"], ["1", "0", "0"], ["0", "1", "0"]]),
    np.array([[0, 0, 0], [1, 0, 0], [0, None, 0]], dtype=object),
], ids=["str-list", "one-str", "str-array", "object-None"])
def test_adjacency_string_entries_rejected(adj):
    """Defect 2: string entries were parsed as numbers (``np.asarray(..., float)``)."""
    with pytest.raises(ValueError, match="adjacency: entries must be real numbers"):
        CommGraph(adj)
    with pytest.raises(ValueError, match="graph:.*real numbers"):
        EnvConfig(n_vehicles=2, graph=adj, initial_depths=(1.0, 2.0))


# ------------------------------------------------------------------ defect 3
def test_derived_sizes_validated_naming_the_key():
    """Defect 3: ``control_dt=1e-300`` gave numpy's "Maximum allowed dimension
    exceeded", ``episode_steps=10**13`` a MemoryError."""
    with pytest.raises(ValueError, match="control_dt"):
        parallel_env(control_dt=1e-300)
    with pytest.raises(ValueError, match="episode_steps"):
        parallel_env(episode_steps=10**13)
    with pytest.raises(ValueError, match="episode_duration"):
        parallel_env(episode_duration=1e300)
    with pytest.raises(ValueError, match="n_vehicles"):
        EnvConfig.from_kwargs(n_vehicles=10**9, graph="chain", initial_depth_range=[1, 2])
    with pytest.raises(ValueError, match="substeps"):
        parallel_env(substeps=10**9)
    with pytest.raises(ValueError, match="message_dim"):
        parallel_env(message_dim=10**9)
    # the limit itself is allowed (nothing is allocated by the config)
    assert EnvConfig.from_kwargs(episode_steps=MAX_EPISODE_STEPS).n_steps == MAX_EPISODE_STEPS


# ------------------------------------------------------------------ defect 4
def _gym_envs():
    return [gymnasium.make("auv_coord_env/DepthControl-v0"),
            gymnasium.make("auv_coord_env/FleetDepthControl-v0")]


@pytest.mark.parametrize("bad", [["0.5", "0", "0"], np.array(["0.5", "0", "0"]),
                                 np.array([0.5 + 1j, 0, 0]), [True, False, False],
                                 [None, 0, 0]],
                         ids=["str-list", "str-array", "complex", "bool", "None-entry"])
def test_non_real_actions_rejected_naming_the_agent(bad):
    """Defect 4: strings were parsed silently; complex numbers only warned (their
    imaginary part dropped)."""
    e = parallel_env()
    e.reset(seed=0)
    good = {a: np.zeros(3) for a in e.agents}
    with pytest.raises(ValueError, match="action of agent 'auv_2'"):
        e.step({**good, "auv_2": bad})
    assert e.core.steps[0] == 0  # nothing applied
    for g in _gym_envs():
        g.reset(seed=0)
        n = g.action_space.shape[0]
        with pytest.raises(ValueError, match="^action: "):
            g.step(bad[:n] if n < 3 else bad)
    vec = gymnasium.make_vec("auv_coord_env/FleetDepthControl-v0", num_envs=2,
                             vectorization_mode="vector_entry_point")
    vec.reset(seed=0)
    with pytest.raises(ValueError, match="^actions"):
        vec.step(np.array([bad, bad]))


@pytest.mark.parametrize("bad", [None, [0.0, 0.0, 0.0], np.zeros((3, 3)), 0.5, "auv_1"],
                         ids=["None", "list", "ndarray", "float", "str"])
def test_non_dict_actions_rejected(bad):
    """Defect 4: ``None``, a list, an array or a float gave opaque errors (``argument of
    type 'NoneType' is not iterable``, ``truth value of an array is ambiguous``)."""
    e = parallel_env()
    e.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions: expected a dict \{agent: action\}"):
        e.step(bad)


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_core_step_nan_action_gives_finite_rewards(backend):
    """Defect 4: the public ``FleetCore.step`` with a NaN action returned NaN rewards
    (the observations were cleaned, the effort term was not)."""
    pytest.importorskip("numba") if backend == "numba" else None
    core = FleetCore(EnvConfig(), 2, backend=backend)
    core.reset(np.random.default_rng(0))
    a = np.zeros((2, core.n_vehicles, core.action_dim))
    a[0, 1, 0] = np.nan
    res = core.step(a)
    assert np.isfinite(res.reward).all() and np.isfinite(res.obs).all()
    assert res.terminated.tolist() == [True, False]
    # the diverged world pays the largest effort cost, 1 per unit weight
    effort = res.terms["effort"]
    assert effort[0, 1] == -core.task.weights.effort


def test_aec_env_drops_a_rejected_action():
    """Defect 4: after a rejected action the AEC env kept it buffered and every later
    step raised until ``reset``."""
    e = aec_env()
    e.reset(seed=0)
    first = e.agent_selection
    shape = e.action_space(first).shape
    with pytest.raises(ValueError, match=f"action of agent '{first}': must be finite"):
        e.step(np.full(shape, np.nan))
    assert e.agent_selection == first  # the same agent acts again
    with pytest.raises(ValueError, match=f"action of agent '{first}'"):
        e.step("left")
    for _ in e.possible_agents:  # one full round of good actions now steps the env
        e.step(np.zeros(shape))
    assert e.unwrapped.core.steps[0] == 1


# ------------------------------------------------------------------ defect 5
def _no_peeking_pairs(config: EnvConfig, backend: str, seed: int) -> int:
    """Step two copies that differ only in vehicle j's action; every vehicle that does
    not hear j must see bytes-identical observations.  Returns how many were checked."""
    checked = 0
    adj = config.comm_graph.adjacency
    for j in range(config.n_vehicles):
        blind = [i for i in range(config.n_vehicles) if i != j and adj[i + 1, j + 1] == 0.0]
        if not blind:
            continue
        cores = [FleetCore(config, 1, backend=backend) for _ in range(2)]
        rng = np.random.default_rng(seed)
        for c in cores:
            c.reset(np.random.default_rng(seed))
        for _ in range(3):
            a = rng.uniform(-1, 1, (1, config.n_vehicles, cores[0].action_dim))
            b = a.copy()
            # vehicle j: opposite signs, and -0.0 / +0.0 (only the sign bit differs)
            a[0, j] = -np.abs(a[0, j])
            b[0, j] = np.abs(b[0, j])
            a[0, j, 1:] = -0.0
            b[0, j, 1:] = 0.0
            # the pitch of j differs in sign, its rudder too
            ra, rb = cores[0].step(a), cores[1].step(b)
            for i in blind:
                assert ra.obs[0, i].tobytes() == rb.obs[0, i].tobytes(), (i, j)
                checked += 1
            ca, cb = cores
            ca.x[0, j, 2] = -abs(ca.x[0, j, 2]) - 1e-3  # q of j < 0 in one copy
            cb.x[0, j, 2] = abs(cb.x[0, j, 2]) + 1e-3
    return checked


@pytest.mark.parametrize("backend", ["numpy", "numba"])
@pytest.mark.parametrize("preset", ["paper", "chain5", "random_tree10"])
def test_padding_does_not_peek_bit_for_bit(backend, preset):
    """Defect 5: padding zeros carried the sign bit of another vehicle's pitch, pitch
    rate and messages (-0.0 vs 0.0); an agent must learn nothing, down to the bit, about
    a vehicle it does not hear."""
    if backend == "numba":
        pytest.importorskip("numba")
    cfg = EnvConfig.from_kwargs(preset=preset)
    assert _no_peeking_pairs(cfg, backend, seed=3) > 0
    # and no padding slot holds a -0.0
    core = FleetCore(cfg, 2, backend=backend)
    core.reset(np.random.default_rng(0))
    lay = core.layout
    a = -np.ones((2, core.n_vehicles, core.action_dim)) * 0.7
    for _ in range(4):
        obs = core.step(a).obs
        for k in range(lay.n_slots):
            s = obs[..., lay.slot(k)]
            pad = s[s[..., lay.SLOT_VALID] == 0.0]
            assert not np.signbit(pad).any() and not pad.any()


def test_padding_does_not_peek_bit_for_bit_with_faults():
    """Defect 5 on the fault network (numpy path): lost and failed links pad with +0.0."""
    cfg = EnvConfig.from_kwargs(preset="chain5", link_faults={"loss_probability": 0.5},
                                topology={"p_fail": 0.3, "p_recover": 0.3})
    assert _no_peeking_pairs(cfg, "numpy", seed=5) > 0


# ------------------------------------------------------------------ defect 6
def test_non_utf8_scenario_names_the_file(tmp_path):
    """Defect 6: a scenario that is not UTF-8 raised a bare UnicodeDecodeError."""
    for suffix in (".yaml", ".json"):
        p = tmp_path / f"bad{suffix}"
        p.write_bytes(b"n_vehicles: 2\n# \xff\xfe\n" if suffix == ".yaml"
                      else b'{"n_vehicles": "\xff"}')
        with pytest.raises(ValueError, match=f"{p.name}: not valid UTF-8"):
            parallel_env(scenario=str(p))


def test_duplicate_yaml_keys_name_the_key(tmp_path):
    """Defect 6: a duplicate YAML key silently kept the last value."""
    p = tmp_path / "dup.yaml"
    p.write_text("n_vehicles: 2\nn_vehicles: 3\n")
    with pytest.raises(ValueError, match="duplicate key 'n_vehicles'"):
        parallel_env(scenario=str(p))
    p = tmp_path / "dup.json"
    p.write_text('{"n_vehicles": 2, "n_vehicles": 3}')
    with pytest.raises(ValueError, match="n_vehicles"):
        parallel_env(scenario=str(p))


@pytest.mark.parametrize("seed, exc", [(-1, ValueError), (1.5, TypeError), ("a", TypeError),
                                       (True, TypeError), ([1, 2], TypeError)])
def test_reset_seed_validated(seed, exc):
    """Defect 6: ``reset(seed=-1 | 1.5 | "a")`` gave raw numpy errors."""
    with pytest.raises(exc, match="^seed: "):
        parallel_env().reset(seed=seed)
    with pytest.raises(exc, match="^seed: "):
        aec_env().reset(seed=seed)
    for g in _gym_envs():
        with pytest.raises(exc, match="^seed: "):
            g.reset(seed=seed)
    vec = gymnasium.make_vec("auv_coord_env/FleetDepthControl-v0", num_envs=2,
                             vectorization_mode="vector_entry_point")
    if isinstance(seed, list):
        vec.reset(seed=seed)  # a vector env takes one seed per world, as Gymnasium's do
        for bad in ([1, -2], [1, 1.5], [1], ["a", 2]):
            with pytest.raises(ValueError, match="^seed: "):
                vec.reset(seed=bad)
    else:
        with pytest.raises(exc, match="^seed: "):
            vec.reset(seed=seed)
    # numpy ints are seeds
    parallel_env().reset(seed=np.int64(3))


# ------------------------------------------------------------------ defect 7
def _first_exit(policy_name: str, steps: int, **config) -> int | None:
    """The step at which the default ``policy_name`` ends an episode early (None: never
    within ``steps``)."""
    from baselines import make_policy

    e = parallel_env(**config)
    obs, _ = e.reset(seed=0)
    with warnings.catch_warnings():  # the warnings are checked in the test
        warnings.simplefilter("ignore")
        policy = make_policy(policy_name, e)
    for k in range(1, steps + 1):
        obs, _, term, _, _ = e.step(policy.act(obs))
        if any(term.values()):
            return k
    return None


def test_default_gains_envelope():
    """Defect 7: the default PID on nominal REMUS 100 hit max_pitch at step 45; we chose
    to document which vehicles the defaults suit and to warn (``EnvelopeWarning``)
    otherwise (docs/baselines.md, "Where the default gains hold")."""
    from auv_coord_env.control.pid import PIDGains
    from baselines import EnvelopeWarning, PIDPolicy, make_policy

    # the measured exit that motivates the warning, and the paper vehicle that holds
    assert _first_exit("pid", 60, vehicle="remus100") == 45
    assert _first_exit("pid", 60) is None
    with pytest.warns(EnvelopeWarning, match="Table 1 vehicle"):
        make_policy("pid", parallel_env(vehicle="remus100"))
    with pytest.warns(EnvelopeWarning, match="Table 1 vehicle"):
        make_policy("asmc-bl", parallel_env(vehicle="remus100"))
    with pytest.warns(EnvelopeWarning, match="directed cycle"):
        make_policy("asmc", parallel_env(n_vehicles=5, graph="leader_ring",
                                         initial_depth_range=[5.0, 35.0]))
    with warnings.catch_warnings():
        warnings.simplefilter("error", EnvelopeWarning)
        for name in ("smc", "asmc", "smc-bl", "asmc-bl", "pid"):  # the tuned setup: silent
            make_policy(name, parallel_env())
        make_policy("asmc-bl", parallel_env(n_vehicles=5, graph="leader_ring",
                                            initial_depth_range=[5.0, 35.0]))
        # explicit gains say the user chose them
        PIDPolicy.from_env(parallel_env(vehicle="remus100"), pid=PIDGains(k_p=0.1))


# ------------------------------------------------------------ crash safety
def test_atomic_write_failure_mid_write_leaves_no_partial_file(tmp_path):
    """A failure while writing leaves the old content (or no file), never a partial one,
    and no temporary file behind."""
    from auv_coord_env.files import atomic_write, atomic_write_text

    target = tmp_path / "results.csv"
    with pytest.raises(RuntimeError, match="boom"):
        with atomic_write(target) as fh:
            fh.write("a,b\n1,2\n")
            raise RuntimeError("boom")
    assert not target.exists() and list(tmp_path.iterdir()) == []
    atomic_write_text(target, "old\n")
    with pytest.raises(RuntimeError):
        with atomic_write(target) as fh:
            fh.write("new, half")
            raise RuntimeError("boom")
    assert target.read_text() == "old\n" and [p.name for p in tmp_path.iterdir()] == [target.name]
    with pytest.raises(ValueError, match="mode"):
        with atomic_write(target, "a"):
            pass


def test_benchmark_and_robustness_writers_are_atomic(tmp_path):
    """``write_results`` (the benchmark's results.csv) and the robustness CSV writer fail
    mid-way without leaving a file that looks complete."""
    from auv_coord_env.experiments import robustness
    from auv_coord_env.experiments.benchmark import CSV_COLUMNS, write_results

    class _Boom(dict):
        def get(self, *a):
            raise RuntimeError("killed mid-write")

    rows = [dict.fromkeys(CSV_COLUMNS, 1.0)] * 50 + [_Boom()]
    with pytest.raises(RuntimeError):
        write_results(rows, tmp_path / "results.csv")
    with pytest.raises(RuntimeError):
        robustness._write_csv(rows, list(CSV_COLUMNS), tmp_path / "robustness.csv")
    assert list(tmp_path.iterdir()) == []
    write_results(rows[:50], tmp_path / "results.csv")
    assert len((tmp_path / "results.csv").read_text().splitlines()) == 51


_KILLED_RUN = r"""
import sys, time
from pathlib import Path
from auv_coord_env import rl
from auv_coord_env.files import atomic_write
from auv_coord_env.rl import training

def save_model(model, path):  # the 192-step checkpoint: killed while its zip is written
    if path.name == "model_192_steps.zip":
        with atomic_write(path, "wb") as fh:
            fh.write(b"PK\x03\x04 half a zip")
            fh.flush()
            print("SAVING", flush=True)
            time.sleep(600)
    with atomic_write(path, "wb") as fh:
        model.save(fh)

training._save_model = save_model
rl.train("ppo", "auv_coord_env/DepthControl-v0", 640, 3, sys.argv[1], n_envs=2,
         hyperparams={"n_steps": 32, "batch_size": 64, "n_epochs": 1},
         env_kwargs={"episode_steps": 60}, checkpoint_freq=64, final_eval=False,
         progress_bar=False, tensorboard=False)
"""


def test_training_killed_with_sigkill_resumes_to_the_requested_total(tmp_path):
    """A small PPO run, SIGKILLed while it writes a checkpoint, resumes from its newest
    complete checkpoint (``resume=OUT``) and reaches the requested total."""
    pytest.importorskip("stable_baselines3")
    import os
    import signal
    import subprocess
    import sys

    import yaml

    from auv_coord_env import rl
    from auv_coord_env.rl.training import latest_checkpoint

    out = tmp_path / "run"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    child = subprocess.Popen([sys.executable, "-c", _KILLED_RUN, str(out)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        line = child.stdout.readline()  # blocks until the child is mid-save
        assert line.strip() == "SAVING", child.stderr.read()
        child.send_signal(signal.SIGKILL)
        assert child.wait(timeout=30) == -signal.SIGKILL
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    ckpts = out / "checkpoints"
    assert not (out / "model.zip").exists()
    assert not (ckpts / "model_192_steps.zip").exists()  # no torn zip under the real name
    assert latest_checkpoint(out) == ckpts / "model_128_steps.zip"

    res = rl.train("ppo", "auv_coord_env/DepthControl-v0", 640, 3, out, n_envs=2,
                   hyperparams={"n_steps": 32, "batch_size": 64, "n_epochs": 1},
                   env_kwargs={"episode_steps": 60}, checkpoint_freq=64, final_eval=False,
                   progress_bar=False, tensorboard=False, resume=out)
    run = yaml.safe_load((out / "run.yaml").read_text())
    assert res.num_timesteps == run["num_timesteps"] == 640
    assert run["resumed_from"] == str(ckpts / "model_128_steps.zip")
    assert run["segment_start_timesteps"] == 128
    assert latest_checkpoint(out) == ckpts / "model_640_steps.zip"
    leftovers = [p.name for p in ckpts.iterdir() if p.name.startswith(".")]
    assert len(leftovers) <= 1  # at most the killed save's hidden temporary file
