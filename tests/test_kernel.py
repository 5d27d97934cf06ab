"""Tests for the compiled control step (``auv_coord_env.dynamics.kernel``).

The reference is :func:`auv_coord_env.dynamics.step` (numpy): the kernel repeats its
arithmetic operation for operation, so results must agree to 1e-12 (on x86-64/glibc
they are bit-identical; the tolerance leaves room for a platform whose numpy ``sin``
differs from libm by an ulp).  Tests that need numba skip without it; the numpy
backend and the validation are tested everywhere.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from auv_coord_env.dynamics import (
    PAPER_AUV,
    REMUS100,
    coefficients,
    level_flight_state,
    step,
)
from auv_coord_env.dynamics import kernel as K

DT = 0.1
TOL = {"rtol": 1e-12, "atol": 1e-12}


@pytest.fixture
def needs_numba():
    pytest.importorskip("numba")


def perturbed_state(batch_shape: tuple[int, ...], rng: np.random.Generator) -> np.ndarray:
    """Level flight at ~5 m/s, 10 m depth, with heave, pitch rate and pitch disturbed."""
    x = level_flight_state(batch_shape, 5.0, 10.0)
    x = x + rng.normal(0.0, [0.2, 0.1, 0.05, 1.0, 0.5, 0.05], size=x.shape)
    return x


def assert_same(got, want):
    np.testing.assert_allclose(got[0], want[0], **TOL)
    np.testing.assert_allclose(got[1], want[1], **TOL)
    assert got[0].shape == want[0].shape
    assert got[1].shape == np.shape(want[1])


def mixed_fleet(b: int) -> list[list]:
    """B x 3 vehicles, a different model per element (rotated per world)."""
    models = [PAPER_AUV, PAPER_AUV.scaled(M_uw=1.2), REMUS100]
    return [[models[(i + j) % 3] for j in range(3)] for i in range(b)]


# ------------------------------------------------------------------- numba vs numpy
def test_paper_vehicle_single_world(needs_numba):
    rng = np.random.default_rng(0)
    params = coefficients(PAPER_AUV)
    x = perturbed_state((1, 3), rng)
    rudder = np.zeros((1, 3))
    command = np.array([[0.1, -0.3, 0.9]])  # the last one saturates
    assert_same(
        K.fast_step(x, rudder, command, params, DT, 2, backend="numba"),
        step(x, rudder, command, params, DT, 2),
    )


def test_different_vehicle_per_element(needs_numba):
    rng = np.random.default_rng(1)
    params = coefficients(mixed_fleet(4))
    assert params.shape == (4, 3)
    x = perturbed_state((4, 3), rng)
    rudder = rng.uniform(-0.2, 0.2, (4, 3))
    command = rng.uniform(-0.6, 0.6, (4, 3))
    packed = K.pack(params, (4, 3))
    assert packed.table.shape == (12, len(K.COLUMNS))
    assert_same(
        K.fast_step(x, rudder, command, params, DT, 3, packed=packed, backend="numba"),
        step(x, rudder, command, params, DT, 3),
    )


def test_per_vehicle_params_broadcast_over_worlds(needs_numba):
    rng = np.random.default_rng(2)
    params = coefficients(mixed_fleet(1)[0])  # shape (3,), batch (5, 3)
    x = perturbed_state((5, 3), rng)
    rudder = np.zeros((5, 3))
    command = rng.uniform(-0.4, 0.4, (5, 3))
    assert_same(
        K.fast_step(x, rudder, command, params, DT, 2, backend="numba"),
        step(x, rudder, command, params, DT, 2),
    )


@pytest.mark.parametrize("mixed", [False, True], ids=["all-limited", "some-unlimited"])
def test_rudder_rate_limit(needs_numba, mixed):
    rng = np.random.default_rng(3)
    slow = PAPER_AUV.replace(rudder_rate_limit=0.5)  # 0.05 rad per control step
    fleet = [[slow, PAPER_AUV if mixed else slow, slow.scaled(M_uud=0.8)]] * 2
    params = coefficients(fleet)
    x = perturbed_state((2, 3), rng)
    rudder = rng.uniform(-0.1, 0.1, (2, 3))
    command = np.array([[0.5, -0.5, 0.01], [-0.9, 0.3, 0.0]])
    got = K.fast_step(x, rudder, command, params, DT, 4, backend="numba")
    want = step(x, rudder, command, params, DT, 4)
    assert_same(got, want)
    assert not np.allclose(got[1], np.clip(command, -PAPER_AUV.rudder_limit,
                                           PAPER_AUV.rudder_limit))  # the limit binds


def test_external_forces(needs_numba):
    rng = np.random.default_rng(4)
    params = coefficients(PAPER_AUV)
    x = perturbed_state((3, 3), rng)
    rudder = np.zeros((3, 3))
    command = rng.uniform(-0.3, 0.3, (3, 3))
    external = rng.normal(0.0, [50.0, 200.0, 500.0], (3, 3, 3))
    assert_same(
        K.fast_step(x, rudder, command, params, DT, 2, external=external, backend="numba"),
        step(x, rudder, command, params, DT, 2, external=external),
    )


@pytest.mark.parametrize("substeps", [1, 2, 7])
def test_substeps(needs_numba, substeps):
    rng = np.random.default_rng(5)
    params = coefficients(mixed_fleet(2))
    x = perturbed_state((2, 3), rng)
    rudder = np.zeros((2, 3))
    command = rng.uniform(-0.3, 0.3, (2, 3))
    assert_same(
        K.fast_step(x, rudder, command, params, 0.25, substeps, backend="numba"),
        step(x, rudder, command, params, 0.25, substeps),
    )


def test_200_steps_varying_command(needs_numba):
    rng = np.random.default_rng(6)
    params = coefficients(mixed_fleet(2))
    packed = K.pack(params, (2, 3))
    x_np = x_nb = perturbed_state((2, 3), rng)
    r_np = r_nb = np.zeros((2, 3))
    phase = rng.uniform(0.0, 2.0 * np.pi, (2, 3))
    external = rng.normal(0.0, 100.0, (2, 3, 3))
    worst = 0.0
    for k in range(200):
        command = 0.3 * np.sin(0.05 * k + phase)
        x_np, r_np = step(x_np, r_np, command, params, DT, 2, external=external)
        x_nb, r_nb = K.fast_step(x_nb, r_nb, command, params, DT, 2, external=external,
                                 packed=packed, backend="numba")
        worst = max(worst, float(np.max(np.abs(x_nb - x_np) / (1.0 + np.abs(x_np)))))
    assert np.all(np.isfinite(x_np))
    assert worst <= 1e-12
    assert_same((x_nb, r_nb), (x_np, r_np))


@pytest.mark.parametrize("rate_limit", [np.inf, 0.5], ids=["unlimited", "rate-limited"])
@pytest.mark.parametrize("parallel", [False, True], ids=["serial", "parallel"])
def test_chunked_one_model_path_equals_per_vehicle_path(needs_numba, rate_limit, parallel):
    """One model, still water, no external force: the chunked "structure of arrays"
    kernel (several full chunks and a partial one) gives exactly what the per-vehicle
    kernel gives (a table with one identical row per vehicle forces the latter), and
    what the numpy step gives."""
    rng = np.random.default_rng(11)
    params = coefficients(PAPER_AUV.replace(rudder_rate_limit=rate_limit))
    m = 2 * K.CHUNK + 37
    x = perturbed_state((m,), rng)
    rudder = rng.uniform(-0.1, 0.1, m)
    command = rng.uniform(-0.5, 0.5, m)
    packed = K.pack(params, (m,))
    assert packed.table.shape[0] == 1
    got = K.fast_step(x, rudder, command, params, DT, 3, packed=packed, backend="numba",
                      parallel=parallel)
    rows = np.ascontiguousarray(np.repeat(packed.table, m, axis=0))
    x_out, r_out = np.empty((m, 6)), np.empty(m)
    K._step_serial(x, rudder, command, rows, K._NO_EXTERNAL, False, K._NO_CURRENT, False,
                   packed.rate_limited, DT / 3, 3, x_out, r_out)
    np.testing.assert_array_equal(got[0], x_out)
    np.testing.assert_array_equal(got[1], r_out)
    assert_same(got, step(x, rudder, command, params, DT, 3))


def test_parallel_equals_serial(needs_numba):
    rng = np.random.default_rng(7)
    params = coefficients(mixed_fleet(20))
    x = perturbed_state((20, 3), rng)
    rudder = rng.uniform(-0.1, 0.1, (20, 3))
    command = rng.uniform(-0.5, 0.5, (20, 3))
    external = rng.normal(0.0, 100.0, (20, 3, 3))
    serial = K.fast_step(x, rudder, command, params, DT, 3, external=external,
                         backend="numba", parallel=False)
    parallel = K.fast_step(x, rudder, command, params, DT, 3, external=external,
                           backend="numba", parallel=True)
    np.testing.assert_array_equal(parallel[0], serial[0])
    np.testing.assert_array_equal(parallel[1], serial[1])


def test_inputs_not_modified_and_broadcast_inputs(needs_numba):
    params = coefficients(PAPER_AUV)
    x = level_flight_state((2, 3), 5.0, 10.0)
    x_copy = x.copy()
    rudder = np.zeros((2, 3))
    got = K.fast_step(x, rudder, 0.2, params, DT, 2, backend="numba")  # scalar command
    np.testing.assert_array_equal(x, x_copy)
    np.testing.assert_array_equal(rudder, 0.0)
    assert_same(got, step(x, rudder, 0.2, params, DT, 2))


def test_warmup_returns_seconds(needs_numba):
    seconds = K.warmup()
    assert isinstance(seconds, float) and seconds >= 0.0


def test_packed_must_match(needs_numba):
    params = coefficients(PAPER_AUV)
    x = level_flight_state((1, 3), 5.0, 10.0)
    rudder = np.zeros((1, 3))
    with pytest.raises(ValueError, match="packed"):
        K.fast_step(x, rudder, rudder, params, DT, 1, packed=K.pack(params, (2, 3)))
    with pytest.raises(ValueError, match="packed"):
        K.fast_step(x, rudder, rudder, params, DT, 1,
                    packed=K.pack(coefficients(PAPER_AUV), (1, 3)))
    with pytest.raises(ValueError, match="params"):
        K.pack(coefficients(mixed_fleet(2)), (3, 3))


# ------------------------------------------------------ numpy backend and validation
def test_numpy_backend_is_integrate_step():
    rng = np.random.default_rng(8)
    params = coefficients(mixed_fleet(2))
    x = perturbed_state((2, 3), rng)
    rudder = np.zeros((2, 3))
    command = rng.uniform(-0.5, 0.5, (2, 3))
    external = rng.normal(0.0, 100.0, (2, 3, 3))
    got = K.fast_step(x, rudder, command, params, DT, 2, external=external, backend="numpy")
    want = step(x, rudder, command, params, DT, 2, external=external)
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])


@pytest.mark.parametrize("backend", ["numpy", "numba"])
@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"dt": 0.0}, "dt"),
        ({"dt": -0.1}, "dt"),
        ({"dt": float("nan")}, "dt"),
        ({"dt": float("inf")}, "dt"),
        ({"substeps": 0}, "substeps"),
        ({"substeps": 1.5}, "substeps"),
        ({"substeps": 2.0}, "substeps"),
    ],
)
def test_bad_dt_substeps(backend, kwargs, name):
    if backend == "numba":
        pytest.importorskip("numba")
    args = {"dt": DT, "substeps": 2} | kwargs
    x = level_flight_state((1, 3), 5.0, 10.0)
    with pytest.raises(ValueError, match=f"^{name}:"):
        K.fast_step(x, np.zeros((1, 3)), np.zeros((1, 3)), coefficients(PAPER_AUV),
                    args["dt"], args["substeps"], backend=backend)


def test_bad_backend_and_unknown_keyword():
    x = level_flight_state((1, 3), 5.0, 10.0)
    params = coefficients(PAPER_AUV)
    with pytest.raises(ValueError, match="backend"):
        K.fast_step(x, 0.0, 0.0, params, DT, 1, backend="cuda")
    with pytest.raises(TypeError):
        K.fast_step(x, 0.0, 0.0, params, DT, 1, sub_steps=2)  # type: ignore[call-arg]


def test_without_numba(monkeypatch):
    monkeypatch.setattr(K, "NUMBA_AVAILABLE", False)
    x = level_flight_state((1, 3), 5.0, 10.0)
    params = coefficients(PAPER_AUV)
    with pytest.raises(ImportError, match="pip install numba"):
        K.fast_step(x, np.zeros((1, 3)), 0.1, params, DT, 2, backend="numba")
    with pytest.raises(ImportError, match="pip install numba"):
        K.warmup()
    got = K.fast_step(x, np.zeros((1, 3)), 0.1, params, DT, 2)  # auto -> numpy
    want = step(x, np.zeros((1, 3)), 0.1, params, DT, 2)
    np.testing.assert_array_equal(got[0], want[0])


def test_module_imports_without_numba():
    """With numba unimportable the module still loads and ``auto`` runs numpy."""
    code = (
        "import sys; sys.modules['numba'] = None\n"
        "import numpy as np\n"
        "from auv_coord_env.dynamics import PAPER_AUV, coefficients, level_flight_state, step\n"
        "from auv_coord_env.dynamics import kernel as K\n"
        "assert not K.NUMBA_AVAILABLE\n"
        "p = coefficients(PAPER_AUV); x = level_flight_state((1, 3), 5.0, 10.0)\n"
        "got = K.fast_step(x, np.zeros((1, 3)), 0.1, p, 0.1, 2)\n"
        "want = step(x, np.zeros((1, 3)), 0.1, p, 0.1, 2)\n"
        "assert np.array_equal(got[0], want[0])\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)


def test_current_on_the_compiled_path_equals_integrate_step(needs_numba):
    """The water current (relative-velocity form) on the kernel: one model and one per
    world and vehicle (model mismatch), with and without an external force."""
    rng = np.random.default_rng(12)
    cases = ((coefficients(PAPER_AUV), (2, 3)), (coefficients(mixed_fleet(4)), (4, 3)))
    for params, shape in cases:
        x = perturbed_state(shape, rng)
        current = np.stack((rng.uniform(-0.5, 0.5, shape), rng.uniform(-0.05, 0.05, shape)), -1)
        cmd = rng.uniform(-0.3, 0.3, shape)
        rudder = rng.uniform(-0.1, 0.1, shape)
        for external in (None, rng.normal(0.0, [50.0, 200.0, 500.0], shape + (3,))):
            got = K.fast_step(x, rudder, cmd, params, 0.05, 2, external=external,
                              current=current, backend="numba")
            assert_same(got, step(x, rudder, cmd, params, 0.05, 2, external=external,
                                  current=current))
            still = K.fast_step(x, rudder, cmd, params, 0.05, 2, external=external,
                                backend="numba")
            assert np.max(np.abs(got[0] - still[0])) > 1e-4  # the current acts


def test_current_200_steps_with_per_world_plants(needs_numba):
    """A depth-varying current re-evaluated every step, per-world plants, rate limits."""
    rng = np.random.default_rng(13)
    slow = PAPER_AUV.replace(rudder_rate_limit=0.3)
    fleet = [[slow.scaled(M_uw=rng.uniform(0.8, 1.2)) for _ in range(3)] for _ in range(3)]
    params = coefficients(fleet)
    x_np = x_nb = perturbed_state((3, 3), rng)
    r_np = r_nb = np.zeros((3, 3))
    worst = 0.0
    for k in range(200):
        command = 0.3 * np.sin(0.05 * k + np.arange(9).reshape(3, 3))
        cur = np.stack((-0.1 - 0.01 * x_np[..., 4], np.full((3, 3), 0.02)), axis=-1)
        x_np, r_np = step(x_np, r_np, command, params, 0.05, 2, current=cur)
        x_nb, r_nb = K.fast_step(x_nb, r_nb, command, params, 0.05, 2, current=cur,
                                 backend="numba")
        worst = max(worst, float(np.max(np.abs(x_nb - x_np) / (1.0 + np.abs(x_np)))))
    assert np.all(np.isfinite(x_np)) and worst <= 1e-12
    assert_same((x_nb, r_nb), (x_np, r_np))


# ------------------------------------------------- the fault path of FleetCore
@pytest.mark.parametrize("scenario", ["chain5_faults", "random_tree10_faults",
                                      "cycles20_faults"])
def test_fleet_core_fault_path_runs_the_kernel_and_equals_numpy(needs_numba, scenario,
                                                                monkeypatch):
    """A faulty config's plant step (delay, waves, current, per-world plants from the
    model mismatch) goes through the compiled kernel and gives the numpy path's
    trajectories (backend="numpy" keeps the reference)."""
    from auv_coord_env.envs.config import EnvConfig
    from auv_coord_env.envs.core import FleetCore

    cfg = EnvConfig.from_kwargs(scenario=scenario)
    ref = FleetCore(cfg, n_worlds=3, backend="numpy")
    fast = FleetCore(cfg, n_worlds=3)
    for core in (ref, fast):
        core.reset(np.random.default_rng(5))
    rng = np.random.default_rng(6)
    actions = rng.uniform(-0.5, 0.5, (40,) + ref._action_shape)

    def no_numpy(*args, **kwargs):
        raise AssertionError("the numpy plant step ran on the auto path")

    for a in actions:
        r = ref.step(a)
        with monkeypatch.context() as m:
            m.setattr(K, "_numpy_step", no_numpy)
            f = fast.step(a)
        np.testing.assert_allclose(fast.x, ref.x, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(f.obs, r.obs, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(f.reward, r.reward, rtol=1e-12, atol=1e-12)
    assert np.all(np.isfinite(ref.x))


def test_kernel_cache_stamp_covers_the_equations(needs_numba):
    """numba checks only the decorated function's file; the kernels inline
    dynamics/equations.py, whose source is folded into their cache stamp."""
    from auv_coord_env.dynamics import equations

    stamp = K._step_serial._cache._cache_file._source_stamp
    assert isinstance(stamp, tuple) and stamp[1] == K._source_digest(equations)
