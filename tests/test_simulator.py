import numpy as np
import pytest

from auvctl.model import AUVModel, initial_state
from auvctl.sim import (
    STATUS_BAD_INPUT,
    STATUS_NONFINITE,
    STATUS_OK,
    STATUS_RUNAWAY,
    BatchStepper,
    Simulator,
    codegen,
)


def _random_batch(n, seed=0):
    rng = np.random.default_rng(seed)
    x = np.tile(initial_state(u0=1.5), (n, 1))
    x[:, 0:3] += rng.normal(0, 10, (n, 3))
    x[:, 3:6] += rng.normal(0, 0.3, (n, 3))
    x[:, 6:12] += rng.normal(0, 0.1, (n, 6))
    u = np.column_stack(
        [rng.uniform(0, 9, n), rng.uniform(-0.3, 0.3, n), rng.uniform(-0.3, 0.3, n)]
    )
    up = np.column_stack(
        [rng.uniform(0, 9, n), rng.uniform(-0.2, 0.2, n), rng.uniform(-0.2, 0.2, n)]
    )
    vc = rng.normal(0, 0.3, (n, 3))
    return x, u, up, vc


needs_cc = pytest.mark.skipif(
    codegen.find_compiler() is None, reason="needs a C compiler (the compiled back end)"
)


@needs_cc
def test_compiled_step_agrees_with_symbolic(model):
    x, u, up, vc = _random_batch(37)
    stepper = BatchStepper(model, backend="c")
    xo, uo, st = stepper(x, u, up, vc, 0.1)
    ref_x, ref_u = model.sim_step.map(37)(x.T, u.T, up.T, vc.T, 0.1)
    assert np.abs(xo - np.asarray(ref_x).T).max() < 1e-9
    assert np.abs(uo - np.asarray(ref_u).T).max() < 1e-12
    assert np.all(st == STATUS_OK)


@needs_cc
@pytest.mark.parametrize("variant", ["simd", "scalar"])
def test_both_codegen_variants_agree_with_symbolic(model, variant):
    lib, built = codegen.compile_library(model.sim_step, variant=variant)
    assert built == variant
    fn, _ = codegen.load_batch_function(lib)
    x, u, up, vc = _random_batch(9, seed=3)
    xo, uo, st = np.empty((9, 12)), np.empty((9, 3)), np.empty(9, dtype=np.int32)
    p = lambda a: a.ctypes.data  # noqa: E731
    fn(9, p(x), p(u), p(up), p(vc), 3, 0.1, p(xo), p(uo), p(st), 10.0, 10.0, 1.48)
    ref_x = np.asarray(model.sim_step.map(9)(x.T, u.T, up.T, vc.T, 0.1)[0]).T
    assert np.abs(xo - ref_x).max() < 1e-9


@needs_cc
def test_casadi_backend_agrees_with_compiled(model):
    x, u, up, vc = _random_batch(5)
    a = BatchStepper(model, backend="c")(x, u, up, vc, 0.1)
    b = BatchStepper(model, backend="casadi")(x, u, up, vc, 0.1)
    assert np.abs(a[0] - b[0]).max() < 1e-9
    assert np.array_equal(a[2], b[2])


def test_batched_equals_single_bitwise(model):
    x, u, up, vc = _random_batch(11, seed=5)
    batch = Simulator(model, n=11)
    batch.reset(x, up)
    singles = [Simulator(model, n=1) for _ in range(11)]
    for i, s in enumerate(singles):
        s.reset(x[i], up[i])
    for _ in range(50):
        batch.step(u, vc)
        for i, s in enumerate(singles):
            s.step(u[i], vc[i])
    for i, s in enumerate(singles):
        assert np.array_equal(batch.x[i], s.x[0])


def test_broadcast_current_equals_per_vehicle_current(model):
    x, u, up, _ = _random_batch(6)
    vc = np.array([0.2, -0.1, 0.0])
    a = BatchStepper(model)(x, u, up, vc, 0.1)[0]
    b = BatchStepper(model)(x, u, up, np.tile(vc, (6, 1)), 0.1)[0]
    assert np.array_equal(a, b)


def test_nan_input_is_a_status_not_a_crash(model):
    sim = Simulator(model, n=3)
    sim.reset(initial_state(u0=1.5))
    u = np.array([[3.86, 0, 0], [np.nan, 0, 0], [3.86, 0, 0]])
    x, st = sim.step(u)
    assert st[1] == STATUS_BAD_INPUT and st[0] == STATUS_OK == st[2]
    frozen = x[1].copy()
    assert np.all(np.isfinite(frozen))
    for _ in range(5):
        x, st = sim.step(np.tile([3.86, 0, 0], (3, 1)))
    assert st[1] == STATUS_BAD_INPUT and np.array_equal(x[1], frozen)  # stays failed, frozen
    sim.reset(initial_state(u0=1.5), mask=np.array([False, True, False]))
    x, st = sim.step(np.tile([3.86, 0, 0], (3, 1)))
    assert np.all(st == STATUS_OK)


@pytest.mark.parametrize("backend", [pytest.param("c", marks=needs_cc), "casadi"])
def test_nan_current_is_flagged(model, backend):
    sim = Simulator(model, n=2, backend=backend)
    sim.reset(initial_state(u0=1.5))
    _, st = sim.step(np.tile([3.86, 0, 0], (2, 1)), np.array([[0, 0, 0], [np.inf, 0, 0]]))
    assert st.tolist() == [STATUS_OK, STATUS_BAD_INPUT]


def test_runaway_state_is_flagged(model):
    sim = Simulator(model)
    x0 = initial_state(u0=50.0)
    sim.reset(x0)
    _, st = sim.step(np.zeros(3))
    assert st[0] in (STATUS_RUNAWAY, STATUS_NONFINITE)


def test_falls_back_to_casadi_without_compiler(model, monkeypatch, fresh_cache, caplog):
    import auvctl.sim.simulator as simulator_module

    monkeypatch.setattr(codegen, "find_compiler", lambda: None)
    monkeypatch.setattr(simulator_module, "_WARNED", set())
    sim = Simulator(model)
    assert sim.backend == "casadi"
    assert "falling back" in caplog.text
    sim.reset(initial_state(u0=1.5))
    x, st = sim.step(np.array([3.86, 0.0, 0.0]))
    assert st[0] == STATUS_OK and x[0, 0] > 0.1


@needs_cc
def test_compiled_library_is_cached_by_content(model, fresh_cache):
    lib1, _ = codegen.compile_library(model.sim_step, variant="scalar")
    mtime = lib1.stat().st_mtime_ns
    lib2, _ = codegen.compile_library(model.sim_step, variant="scalar")
    assert lib1 == lib2 and lib2.stat().st_mtime_ns == mtime
    from auvctl.model import remus100_parameters

    other = AUVModel(remus100_parameters(B=299.0))
    lib3, _ = codegen.compile_library(other.sim_step, variant="scalar")
    assert lib3 != lib1


def test_bad_arguments():
    with pytest.raises(ValueError):
        Simulator(n=0)
    with pytest.raises(ValueError):
        Simulator(dt=0.0)
    with pytest.raises(ValueError):
        BatchStepper(AUVModel(), backend="gpu")
