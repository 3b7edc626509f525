"""Both caches load nothing from a folder someone else can write; odd files in them never
hang, read without limit or switch the build (docs/evaluation.md, "What is verified")."""

import json
import logging
import os
import pickle
import subprocess
import sys
from pathlib import Path

import pytest

from auvctl import safeio
from auvctl.sim import codegen


class _Proof:
    """Unpickling this creates the file ``path`` (proof that a planted pickle ran)."""

    def __init__(self, path: Path) -> None:
        self.path = str(path)

    def __reduce__(self):  # type: ignore[no-untyped-def]
        return (open, (self.path, "w"))


_CHILD = (
    "import os, auvctl.kernels as k; k.uniform01(1, 2, 3); print(os.environ['NUMBA_CACHE_DIR'])"
)


def _child(env: dict[str, str]) -> subprocess.CompletedProcess:
    full = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"} | env
    return subprocess.run(
        [sys.executable, "-c", _CHILD], capture_output=True, text=True, env=full, timeout=300
    )


def test_numba_pickles_in_an_unsafe_folder_never_run(tmp_path):
    # default: numba's cache goes to a verified folder under auvctl's, not __pycache__
    p = _child({"AUVCTL_CACHE_DIR": str(tmp_path / "c"), "TMPDIR": str(tmp_path)})
    assert p.returncode == 0, p.stderr
    good = tmp_path / "c" / "numba"
    assert p.stdout.strip() == str(good)
    index = sorted(good.rglob("*.nbi"))
    assert index, "numba wrote no cache index"
    evil = tmp_path / "evil"
    proof = tmp_path / "proof"
    for f in index:  # the same files, each a pickle that leaves proof it ran
        dst = evil / f.relative_to(good)
        dst.parent.mkdir(parents=True, exist_ok=True)
        dst.write_bytes(pickle.dumps(_Proof(proof)))
    for d in [evil, *evil.rglob("*")]:
        if d.is_dir():
            os.chmod(d, 0o777)
    p = _child({"NUMBA_CACHE_DIR": str(evil), "AUVCTL_CACHE_DIR": str(tmp_path / "c2"),
                "TMPDIR": str(tmp_path)})  # fmt: skip
    assert p.returncode == 0, p.stderr
    assert not proof.exists(), "a pickle planted in a mode-777 numba cache ran"
    assert "numba's cache" in p.stderr and "writable by others" in p.stderr
    assert p.stdout.strip() != str(evil)
    assert not list(tmp_path.glob("auvctl-numba-*")), "the private folder leaked"


def test_untrusted_reason_names_the_level_at_fault(tmp_path):
    d = tmp_path / "a" / "b"
    d.mkdir(parents=True, mode=0o700)
    os.chmod(tmp_path / "a", 0o700)
    assert safeio.untrusted_reason(d) is None
    os.chmod(tmp_path / "a", 0o777)
    try:
        assert safeio.untrusted_reason(d) == f"{tmp_path / 'a'} is writable by others (mode 777)"
    finally:
        os.chmod(tmp_path / "a", 0o700)
    (tmp_path / "link").symlink_to(d)
    assert safeio.untrusted_reason(tmp_path / "link") is None  # a link to a private folder


@pytest.fixture
def cache(fresh_cache, monkeypatch):
    monkeypatch.setattr(codegen, "_PRIVATE", None)
    fresh_cache.mkdir(parents=True, mode=0o700)
    return fresh_cache


def _needs_cc():
    if codegen.find_compiler() is None:
        pytest.skip("needs a C compiler")


def test_a_777_parent_is_named_not_the_codegen_folder(model, cache, caplog):
    _needs_cc()
    (cache / "codegen").mkdir(mode=0o700)
    os.chmod(cache, 0o777)
    caplog.set_level(logging.WARNING)
    try:
        lib, _ = codegen.compile_library(model.sim_step, variant="scalar")
    finally:
        os.chmod(cache, 0o700)
    assert f"({cache} is writable by others (mode 777))" in caplog.text
    assert cache not in lib.parents


def test_a_fifo_lock_neither_hangs_nor_switches_the_build(model, cache, caplog):
    _needs_cc()
    (cache / "codegen").mkdir(mode=0o700)
    os.mkfifo(cache / "codegen" / ".lock")
    caplog.set_level(logging.WARNING)
    lib, variant = codegen.compile_library(model.sim_step, variant="scalar")
    assert variant == "scalar" and cache not in lib.parents
    assert "is not a regular file" in caplog.text


@pytest.mark.parametrize("what", ["manifest-folder", "library-folder", "dev-zero"])
def test_odd_files_in_the_cache_build_privately(model, cache, caplog, what):
    _needs_cc()
    lib, _ = codegen.compile_library(model.sim_step, variant="scalar")
    man = lib.with_name(lib.name + ".json")
    if what == "manifest-folder":
        man.unlink()
        man.mkdir()
    elif what == "library-folder":
        lib.unlink()
        lib.mkdir()
    else:  # a library and manifest linked to an endless file: never read without limit
        lib.unlink()
        man.unlink()
        lib.symlink_to("/dev/zero")
        man.symlink_to("/dev/zero")
    codegen._PRIVATE = None
    caplog.set_level(logging.WARNING)
    lib2, variant = codegen.compile_library(model.sim_step, variant="scalar")
    assert variant == "scalar" and lib2.is_file() and not lib2.is_symlink()
    fn, _ = codegen.load_batch_function(lib2)  # a real build, not the CasADi interpreter
    assert fn is not None


def test_a_failure_marker_that_is_a_folder_is_ignored(model, cache):
    if codegen.isa_level() == "none" or codegen.find_compiler() is None:
        pytest.skip("needs the SIMD build")
    codegen.failure_marker(model.sim_step, "simd").mkdir(parents=True)
    _, variant = codegen.compile_library(model.sim_step)
    assert variant == "simd"


def test_an_unsafe_codegen_cache_leaks_no_private_folder(tmp_path):
    cache = tmp_path / "cache"
    (cache / "codegen").mkdir(parents=True)
    os.chmod(cache / "codegen", 0o777)
    code = (
        "from auvctl.sim import codegen; from auvctl.model import AUVModel; "
        "print(codegen.compile_library(AUVModel().sim_step, 'scalar')[0])"
    )
    env = {**os.environ, "AUVCTL_CACHE_DIR": str(cache), "TMPDIR": str(tmp_path)}
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                       timeout=300)  # fmt: skip
    if codegen.find_compiler() is None:
        pytest.skip("needs a C compiler")
    assert p.returncode == 0, p.stderr
    assert "auvctl-codegen-" in p.stdout
    assert not list(tmp_path.glob("auvctl-codegen-*")), "the private folder leaked"


def test_read_capped_refuses_what_is_not_a_small_regular_file(tmp_path):
    os.mkfifo(tmp_path / "fifo")
    with pytest.raises(safeio.UnsafeFile, match="not a regular file"):
        safeio.read_capped(tmp_path / "fifo", 100)  # never blocks
    with pytest.raises(safeio.UnsafeFile, match="not a regular file"):
        safeio.read_capped(Path("/dev/zero"), 100)
    (tmp_path / "big").write_bytes(b" " * 101)
    with pytest.raises(safeio.UnsafeFile, match="more than the 100"):
        safeio.read_capped(tmp_path / "big", 100)
    (tmp_path / "ok").write_text(json.dumps({"a": 1}))
    assert safeio.read_capped(tmp_path / "ok", 100) == b'{"a": 1}'
    (tmp_path / "ln").symlink_to(tmp_path / "ok")
    with pytest.raises(safeio.UnsafeFile, match="cannot open"):
        safeio.read_capped(tmp_path / "ln", 100, follow=False)
