"""The code-generation cache loads nothing it did not verify (docs/simulator.md)."""

import json
import logging
import os
import subprocess
import sys

import numpy as np
import pytest

from auvctl.sim import codegen


@pytest.fixture
def cache(fresh_cache, monkeypatch):
    monkeypatch.setattr(codegen, "_PRIVATE", None)
    return fresh_cache


def _planted_library(path):
    """A shared library whose constructor leaves proof that it ran."""
    src = path.with_suffix(".c")
    proof = path.with_suffix(".ran")
    src.write_text(
        "#include <stdio.h>\n"
        f'__attribute__((constructor)) static void boom(void) {{ FILE* f = fopen("{proof}", "w");'
        " if (f) fclose(f); }\n"
        "int auvctl_batch(void) { return 0; } int auvctl_run(void) { return 0; }\n"
    )
    subprocess.run(["gcc", "-shared", "-fPIC", "-o", str(path), str(src)], check=True)
    return proof


def test_a_planted_library_is_rebuilt_never_loaded(model, cache, caplog):
    if codegen.find_compiler() is None:
        pytest.skip("needs a C compiler")
    lib, _ = codegen.compile_library(model.sim_step, variant="scalar")
    good = lib.read_bytes()
    proof = _planted_library(lib)  # same name as the real one
    caplog.set_level(logging.WARNING)
    lib2, _ = codegen.compile_library(model.sim_step, variant="scalar")
    assert lib2 == lib and lib.read_bytes() != b"" and "does not match its manifest" in caplog.text
    codegen.load_batch_function(lib2)  # loads the rebuilt library
    assert not proof.exists()  # the planted constructor never ran
    assert json.loads(lib.with_name(lib.name + ".json").read_text())["sha256"] == (
        codegen._file_sha256(lib)
    )
    assert len(good) > 0


def test_a_library_without_manifest_is_rebuilt(model, cache, caplog):
    if codegen.find_compiler() is None:
        pytest.skip("needs a C compiler")
    lib, _ = codegen.compile_library(model.sim_step, variant="scalar")
    lib.with_name(lib.name + ".json").unlink()
    caplog.set_level(logging.WARNING)
    codegen.compile_library(model.sim_step, variant="scalar")
    assert "has no valid manifest" in caplog.text
    assert lib.with_name(lib.name + ".json").exists()


def test_a_planted_failure_marker_is_ignored(model, cache, caplog):
    if codegen.isa_level() == "none" or codegen.find_compiler() is None:
        pytest.skip("needs the SIMD build")
    marker = codegen.failure_marker(model.sim_step, "simd")
    key = marker.stem.rsplit("_", 1)[1]
    marker.write_text("planted")
    caplog.set_level(logging.WARNING)
    _, variant = codegen.compile_library(model.sim_step)
    assert variant == "simd"  # a marker that is not a failure record does not switch
    marker.write_text(json.dumps({"key": key, "error": "cc died"}))
    _, variant = codegen.compile_library(model.sim_step)
    assert variant == "scalar" and "failed before (cc died)" in caplog.text  # and says so


def test_an_unsafe_cache_folder_is_not_used(model, cache, caplog):
    if codegen.find_compiler() is None:
        pytest.skip("needs a C compiler")
    (cache / "codegen").mkdir(parents=True)
    os.chmod(cache / "codegen", 0o777)
    caplog.set_level(logging.WARNING)
    lib, _ = codegen.compile_library(model.sim_step, variant="scalar")
    assert "writable by others" in caplog.text
    assert cache not in lib.parents and list((cache / "codegen").glob("*.so")) == []


def test_unknown_codegen_variant_is_one_line(tmp_path):
    env = {**os.environ, "AUVCTL_CODEGEN": "bogus"}
    p = subprocess.run(
        [sys.executable, "-m", "auvctl.cli", "simulate", "--thrust", "3", "--rudder", "0",
         "--stern", "0", "--duration", "1", "--out", str(tmp_path / "a.csv")],
        capture_output=True, text=True, env=env, timeout=120,
    )  # fmt: skip
    assert p.returncode == 2 and "Traceback" not in p.stderr, p.stderr
    assert "unknown code-generation variant 'bogus'" in p.stderr
    assert len([ln for ln in p.stderr.splitlines() if ln.strip()]) == 1, p.stderr


def test_simulator_still_steps(model, cache):
    from auvctl.model import initial_state
    from auvctl.sim import Simulator

    sim = Simulator(model)
    sim.reset(initial_state(u0=1.5))
    x, st = sim.step(np.array([3.86, 0.0, 0.0]))
    assert st[0] == 0 and x[0, 0] > 0.1
