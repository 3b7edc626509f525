"""Compile a CasADi Function to C once, cache the shared library by content hash.

The generated C comes from the same symbolic expressions as everything else, so the
simulator has no hand-written copy of the dynamics.  A small C driver loops over a
batch of vehicles and checks each result for numerical failure.

Cache folder: ``$AUVCTL_CACHE_DIR`` or ``$XDG_CACHE_HOME/auvctl`` (default
``~/.cache/auvctl``).  What loading from it rests on:

* the folder is trusted only when you (or root) own it and nobody else can write to it,
  at every level of its path (:func:`auvctl.safeio.untrusted_reason`); otherwise, or
  where it holds a folder, link, FIFO or device in place of a lock, manifest or library,
  the libraries are built in a private temporary folder (removed at exit), and one line
  says so;
* every library has a manifest (``NAME.so.json``: its SHA-256, the build key) written by
  the process that built it; a library whose bytes do not match its manifest, or that has
  none, is rebuilt, and one line says so.  The checksum guards against accidents and torn
  writes only: whoever can write to the folder can rewrite a manifest too, which is why
  the folder must be yours alone;
* a build failure is remembered in a marker that names its key and error; a marker that
  is not such a record is ignored, and falling back because of one says so in one line
  (the build that made an episode is recorded in ``run.json``, so results of two builds
  never mix on resume);
* manifests and markers are read only as regular files of at most 4 KiB, libraries of
  at most 64 MiB.

Builds hold an exclusive lock on the folder and are atomic (temporary names, then
rename), so parallel worker processes share the cache.
"""

from __future__ import annotations

import contextlib
import ctypes
import fcntl
import hashlib
import json
import logging
import os
import platform
import shutil
import stat
import subprocess
import tempfile
from collections.abc import Iterator
from pathlib import Path

import casadi as ca

from auvctl.errors import UserError
from auvctl.safeio import (
    KIB,
    MIB,
    private_folder,
    read_capped,
    regular_or_absent,
    trusted_subfolder,
)
from auvctl.safeio import cache_dir as cache_dir  # re-exported: both caches' folder
from auvctl.sim import blockgen

log = logging.getLogger(__name__)
VARIANTS = ("auto", "simd", "scalar")

CFLAGS = ("-O3", "-ffp-contract=off", "-fPIC", "-shared", "-fno-math-errno")

# status codes written by the driver, one int per vehicle
STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_RUNAWAY = 2
STATUS_ATTITUDE = 3
STATUS_BAD_INPUT = 4
STATUS_TEXT = {
    STATUS_OK: "ok",
    STATUS_NONFINITE: "non-finite state (NaN or inf)",
    STATUS_RUNAWAY: "runaway state (speed or angular rate beyond physical bounds)",
    STATUS_ATTITUDE: "pitch near +-90 deg (Euler-angle singularity)",
    STATUS_BAD_INPUT: "non-finite input (command or current is NaN or inf)",
}

_STATUS_C = r"""
/* finite test on the bit pattern: immune to -ffinite-math-only */
static inline int auvctl_finite(double v) {
  uint64_t b; memcpy(&b, &v, sizeof b);
  return (b & 0x7ff0000000000000ULL) != 0x7ff0000000000000ULL;
}

/* health code of one vehicle after a step (codes in STATUS_TEXT) */
static int auvctl_status(const double* s, const double* ui, const double* vci,
                         double speed_max, double rate_max, double theta_max) {
  for (int k = 0; k < 3; ++k)
    if (!auvctl_finite(ui[k]) || !auvctl_finite(vci[k])) return 4;
  for (int k = 0; k < 12; ++k)
    if (!auvctl_finite(s[k])) return 1;
  double sp = sqrt(s[6] * s[6] + s[7] * s[7] + s[8] * s[8]);
  double wr = fabs(s[9]) > fabs(s[10]) ? fabs(s[9]) : fabs(s[10]);
  wr = wr > fabs(s[11]) ? wr : fabs(s[11]);
  if (sp > speed_max || wr > rate_max) return 2;
  if (fabs(s[4]) > theta_max) return 3;
  return 0;
}
"""

_DRIVER = r"""
#include <math.h>
#include <stdint.h>
#include <string.h>

@STATUS_C@

/* Batch driver: one call steps n vehicles. */
CASADI_SYMBOL_EXPORT int auvctl_batch(
    long long n, const double* x, const double* u, const double* uprev,
    const double* vc, long long vc_stride, double dt,
    double* xout, double* uout, int* status,
    double speed_max, double rate_max, double theta_max) {
  const casadi_real* arg[@SZ_ARG@];
  casadi_real* res[@SZ_RES@];
  casadi_int iw[@SZ_IW@ + 1];
  casadi_real w[@SZ_W@ + 1];
  int nfail = 0;
  for (long long i = 0; i < n; ++i) {
    arg[0] = x + 12 * i;
    arg[1] = u + 3 * i;
    arg[2] = uprev + 3 * i;
    arg[3] = vc + vc_stride * i;
    arg[4] = &dt;
    res[0] = xout + 12 * i;
    res[1] = uout + 3 * i;
    @FNAME@(arg, res, iw, w, 0);
    int st = auvctl_status(xout + 12 * i, u + 3 * i, vc + vc_stride * i, speed_max, rate_max,
                           theta_max);
    status[i] = st;
    nfail += (st != 0);
  }
  return nfail;
}
"""


_PRIVATE: Path | None = None  # this process's private build folder, when the cache is unsafe
MANIFEST_CAP = 4 * KIB  # bytes: a manifest or failure marker is a short JSON record
LIBRARY_CAP = 64 * MIB  # bytes: the simulator's libraries are well below 1 MiB


class _UnsafeCache(OSError):
    """Something in the cache folder is not what this module writes (a folder, link,
    FIFO or device where a lock, manifest or library should be)."""


def _go_private(d: Path, reason: str) -> Path:
    """Switch this process to a private temporary build folder, with one line."""
    global _PRIVATE
    _PRIVATE = private_folder("auvctl-codegen-")
    log.warning(
        "auvctl: the code-generation cache %s is unsafe (%s); compiling into %s instead", d,
        reason, _PRIVATE,
    )  # fmt: skip
    return _PRIVATE


def build_dir() -> Path:
    """``cache_dir()/codegen``, created private (0700); a private temporary folder instead,
    with one warning, where any level of that folder's path is unsafe to load from
    (:func:`auvctl.safeio.untrusted_reason`) or its lock is not a regular file."""
    if _PRIVATE is not None:
        return _PRIVATE
    d, reason = trusted_subfolder("codegen")
    if reason is None and not regular_or_absent(d / ".lock"):
        reason = f"{d / '.lock'} is not a regular file"
    return d if reason is None else _go_private(d, reason)


@contextlib.contextmanager
def _locked(folder: Path) -> Iterator[None]:
    """Hold the folder's build lock (one builder at a time; parallel workers wait)."""
    flags = os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC
    try:
        fd = os.open(folder / ".lock", flags, 0o600)
    except OSError as exc:
        raise _UnsafeCache(f"its lock cannot be opened ({exc.strerror or exc})") from None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise _UnsafeCache(f"{folder / '.lock'} is not a regular file")
        fcntl.flock(fd, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


def _manifest(lib: Path) -> Path:
    return lib.with_name(lib.name + ".json")


def _verified(lib: Path, key: str) -> bool:
    """The cached library exists and matches the manifest its builder wrote; a mismatch
    or a missing manifest is said in one line (the caller rebuilds)."""
    if not os.path.lexists(lib):
        return False
    if not regular_or_absent(lib) or not regular_or_absent(_manifest(lib)):
        raise _UnsafeCache(f"{lib} or its manifest is not a regular file")
    try:
        rec = json.loads(read_capped(_manifest(lib), MANIFEST_CAP, follow=False))
    except (OSError, ValueError):
        rec = None
    if not isinstance(rec, dict):
        log.warning("auvctl: cached library %s has no valid manifest; rebuilding it", lib)
        return False
    if rec.get("key") != key or rec.get("sha256") != _file_sha256(lib):
        log.warning("auvctl: cached library %s does not match its manifest; rebuilding it", lib)
        return False
    return True


def _file_sha256(path: Path) -> str:
    """SHA-256 of a regular file of at most LIBRARY_CAP bytes (UnsafeFile otherwise)."""
    return hashlib.sha256(read_capped(path, LIBRARY_CAP, follow=False)).hexdigest()


def _failed_before(marker: Path, key: str) -> str | None:
    """The error recorded by an earlier failed build of ``key``, or None (no valid record)."""
    try:
        rec = json.loads(read_capped(marker, MANIFEST_CAP, follow=False))
        return str(rec["error"]) if rec.get("key") == key else None
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None


def cached_build(
    src: str, cc: str, flags: tuple[str, ...], libs: tuple[str, ...], stem: str
) -> Path:
    """The verified library built from ``src`` (reused when its manifest matches)."""
    key = hashlib.sha256(
        "\n".join([src, cc, " ".join(flags), " ".join(libs), ca.__version__]).encode()
    ).hexdigest()[:20]
    for _ in range(2):  # the shared folder, then (if it holds odd files) a private one
        out = build_dir()
        lib = out / f"{stem}_{key}.so"
        try:
            with _locked(out):
                if not _verified(lib, key):
                    _build(src, cc, flags, libs, lib, key)
            return lib
        except _UnsafeCache as exc:
            if _PRIVATE is not None:
                raise CompileError(f"cannot build in {out}: {exc}") from None
            _go_private(out, str(exc))
    raise AssertionError("unreachable")  # pragma: no cover


def find_compiler() -> str | None:
    """Path of a C compiler (``$CC``, gcc, cc or clang), or None."""
    for cand in (os.environ.get("CC"), "gcc", "cc", "clang"):
        if cand and shutil.which(cand):
            return shutil.which(cand)
    return None


_PACKED = r"""
/* One-pointer entry point: cheaper to call from Python than 13 arguments. */
typedef struct {
  long long n; const double* x; const double* u; const double* uprev;
  const double* vc; long long vc_stride; double dt;
  double* xout; double* uout; int* status;
  double speed_max; double rate_max; double theta_max;
} auvctl_args;

CASADI_SYMBOL_EXPORT int auvctl_run(const auvctl_args* a) {
  return auvctl_batch(a->n, a->x, a->u, a->uprev, a->vc, a->vc_stride, a->dt,
                      a->xout, a->uout, a->status, a->speed_max, a->rate_max, a->theta_max);
}
"""


class BatchArgs(ctypes.Structure):
    """Mirror of the C ``auvctl_args`` struct."""

    _fields_ = [
        ("n", ctypes.c_longlong),
        ("x", ctypes.c_void_p),
        ("u", ctypes.c_void_p),
        ("uprev", ctypes.c_void_p),
        ("vc", ctypes.c_void_p),
        ("vc_stride", ctypes.c_longlong),
        ("dt", ctypes.c_double),
        ("xout", ctypes.c_void_p),
        ("uout", ctypes.c_void_p),
        ("status", ctypes.c_void_p),
        ("speed_max", ctypes.c_double),
        ("rate_max", ctypes.c_double),
        ("theta_max", ctypes.c_double),
    ]


_SIMD_PRELUDE = r"""
#include <math.h>
#include <stdint.h>
#include <string.h>
#define CASADI_SYMBOL_EXPORT __attribute__((visibility("default")))
/* glibc's vector math library (libmvec) variants, declared without -ffast-math */
double sin(double) __attribute__((simd("notinbranch")));
double cos(double) __attribute__((simd("notinbranch")));
#define AUVCTL_LANES @LANES@
"""

_SIMD_DRIVER = r"""
@STATUS_C@

CASADI_SYMBOL_EXPORT int auvctl_batch(
    long long n, const double* x, const double* u, const double* uprev,
    const double* vc, long long vc_stride, double dt,
    double* xout, double* uout, int* status,
    double speed_max, double rate_max, double theta_max) {
  enum { L = AUVCTL_LANES };
  const double* in[5];
  double* out[2];
  double vcb[@NVC@ * L];
  in[4] = &dt;
  if (vc_stride == 0)
    for (int b = 0; b < L; ++b) memcpy(vcb + @NVC@ * b, vc, @NVC@ * sizeof(double));
  long long nfull = n / L * L;
  for (long long i = 0; i < nfull; i += L) {
    in[0] = x + 12 * i; in[1] = u + 3 * i; in[2] = uprev + 3 * i;
    in[3] = vc_stride == 0 ? vcb : vc + @NVC@ * i;
    out[0] = xout + 12 * i; out[1] = uout + 3 * i;
    auvctl_kernel(in, out);
  }
  if (nfull < n) { /* tail: pad a block by repeating the last vehicle */
    double xb[12 * L], ub[3 * L], upb[3 * L], vct[@NVC@ * L], xob[12 * L], uob[3 * L];
    for (int b = 0; b < L; ++b) {
      long long src = nfull + b < n ? nfull + b : n - 1;
      memcpy(xb + 12 * b, x + 12 * src, 12 * sizeof(double));
      memcpy(ub + 3 * b, u + 3 * src, 3 * sizeof(double));
      memcpy(upb + 3 * b, uprev + 3 * src, 3 * sizeof(double));
      memcpy(vct + @NVC@ * b, vc_stride == 0 ? vc : vc + @NVC@ * src, @NVC@ * sizeof(double));
    }
    in[0] = xb; in[1] = ub; in[2] = upb; in[3] = vct;
    out[0] = xob; out[1] = uob;
    auvctl_kernel(in, out);
    long long r = n - nfull;
    memcpy(xout + 12 * nfull, xob, 12 * r * sizeof(double));
    memcpy(uout + 3 * nfull, uob, 3 * r * sizeof(double));
  }
  int nfail = 0;
  for (long long i = 0; i < n; ++i) {
    int st = auvctl_status(xout + 12 * i, u + 3 * i, vc + vc_stride * i, speed_max, rate_max,
                           theta_max);
    status[i] = st;
    nfail += (st != 0);
  }
  return nfail;
}
"""


def generate_simd_source(fn: ca.Function) -> str:
    """Block-SIMD C source of a 5-input, 2-output sim step plus the batch driver.  The
    fourth input is the current (3) or, for a perturbed plant, the current and the plant
    vector (``AUVModel.plant_sim_step``): its width is read from ``fn``."""
    nvc = fn.size1_in(3)
    kernel = blockgen.block_kernel(fn, "auvctl_kernel", [12, 3, 3, nvc, 0, 12, 3])
    driver = _SIMD_DRIVER.replace("@STATUS_C@", _STATUS_C).replace("@NVC@", str(nvc))
    return _SIMD_PRELUDE.replace("@LANES@", str(blockgen.LANES)) + kernel + driver + _PACKED


def generate_source(fn: ca.Function) -> str:
    """C source of ``fn`` (a 5-input, 2-output sim step) plus the batch driver."""
    with tempfile.TemporaryDirectory() as tmp:
        name = f"{fn.name()}.c"
        cg = ca.CodeGenerator(name, {"with_header": False, "casadi_real": "double"})
        cg.add(fn)
        cg.generate(tmp + os.sep)
        src = Path(tmp, name).read_text()
    driver = (
        _DRIVER.replace("@SZ_ARG@", str(max(fn.sz_arg(), 1)))
        .replace("@SZ_RES@", str(max(fn.sz_res(), 1)))
        .replace("@SZ_IW@", str(fn.sz_iw()))
        .replace("@SZ_W@", str(fn.sz_w()))
        .replace("@FNAME@", fn.name())
    )
    return src + driver.replace("@STATUS_C@", _STATUS_C) + _PACKED


class CompileError(RuntimeError):
    """The C compiler failed or is missing."""


# x86-64-v3 (Haswell and later, Zen and later): what the SIMD build requires of the CPU
_X86_V3_FLAGS = ("avx", "avx2", "fma", "bmi1", "bmi2", "f16c", "movbe", "abm")


def _cpu_flags() -> set[str]:
    """The CPU's feature flags from /proc/cpuinfo (empty where it cannot be read)."""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith(("flags", "Features")):
                    return set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return set()


def isa_level() -> str:
    """The instruction-set level the SIMD build targets on this machine: ``x86-64-v3``,
    ``x86-64-v2`` (no AVX2/FMA), ``armv8-a``, or ``none`` (no SIMD build)."""
    m = platform.machine()
    if m in ("x86_64", "AMD64"):
        return "x86-64-v3" if set(_X86_V3_FLAGS) <= _cpu_flags() else "x86-64-v2"
    if m in ("aarch64", "arm64"):
        return "armv8-a"
    return "none"


def _simd_flags() -> tuple[str, ...] | None:
    """Flags of the SIMD build: a fixed target, never ``-march=native``, and no fused
    multiply-adds, so every CPU of one level runs the same instructions and rounds alike
    (the libmvec variant that glibc picks is fixed by the level too)."""
    level = isa_level()
    if level == "none":
        return None
    return (
        "-O3",
        f"-march={level}",
        *(("-mtune=generic",) if level.startswith("x86") else ()),
        "-ffp-contract=off",
        "-fno-math-errno",
        "-fopenmp-simd",
        "-fPIC",
        "-shared",
    )


def _build(
    src: str, cc: str, flags: tuple[str, ...], libs: tuple[str, ...], lib: Path, key: str
) -> None:
    """Compile ``src`` into ``lib`` and write its manifest (under the folder's lock)."""
    fd, tmp_c = tempfile.mkstemp(suffix=".c", dir=lib.parent)
    with os.fdopen(fd, "w") as fh:
        fh.write(src)
    tmp_so, tmp_m = tmp_c[:-2] + ".so", tmp_c[:-2] + ".so.json"
    try:
        proc = subprocess.run(
            [cc, *flags, "-o", tmp_so, tmp_c, *libs], capture_output=True, text=True
        )
        if proc.returncode != 0:
            raise CompileError(f"C compilation failed: {proc.stderr.strip()[:500]}")
        Path(tmp_m).write_text(json.dumps({"key": key, "sha256": _file_sha256(Path(tmp_so))}))
        try:
            os.replace(tmp_so, lib)
            os.replace(tmp_m, _manifest(lib))
        except IsADirectoryError as exc:  # a folder planted where the library goes
            raise _UnsafeCache(f"{exc.filename} is a folder") from None
    finally:
        for f in (tmp_c, tmp_so, tmp_m):
            if os.path.exists(f):
                os.remove(f)


def _sources(fn: ca.Function, cand: str) -> tuple[str, tuple[str, ...], tuple[str, ...]]:
    """(C source, flags, libraries) of build variant ``cand`` of ``fn``."""
    if cand == "scalar":
        return generate_source(fn), CFLAGS, ("-lm",)
    flags = _simd_flags()
    if flags is None:
        raise CompileError("no SIMD flags for this machine")
    try:
        return generate_simd_source(fn), flags, ("-lmvec", "-lm")
    except blockgen.UnsupportedOp as exc:
        raise CompileError(str(exc)) from None


def _marker(name: str, cand: str, src: str, flags: tuple[str, ...], libs: tuple[str, ...]) -> Path:
    key = hashlib.sha256(f"{cand}|{src}|{flags}|{libs}|{find_compiler()}".encode()).hexdigest()
    return build_dir() / f"{name}_{cand}_{key[:20]}.failed"


def failure_marker(fn: ca.Function, cand: str) -> Path:
    """Where a failed build of variant ``cand`` of ``fn`` is remembered."""
    return _marker(fn.name(), cand, *_sources(fn, cand))


def compile_library(fn: ca.Function, variant: str = "auto") -> tuple[Path, str]:
    """Compile ``fn`` with its batch driver, or reuse the verified cached build.

    ``variant``: ``"simd"`` (block-SIMD printer, libmvec), ``"scalar"`` (CasADi's own C
    generator) or ``"auto"`` (SIMD where it builds, else scalar; ``$AUVCTL_CODEGEN``
    overrides).  Returns (library path, variant built).
    """
    variant = os.environ.get("AUVCTL_CODEGEN", variant) if variant == "auto" else variant
    if variant not in VARIANTS:
        raise UserError(
            f"unknown code-generation variant {variant!r} (AUVCTL_CODEGEN): use simd, scalar, "
            "auto or off"
        )
    cc = find_compiler()
    if cc is None:
        raise CompileError("no C compiler found (set CC or install gcc)")
    errors: list[str] = []
    for cand in ["simd", "scalar"] if variant == "auto" else [variant]:
        try:
            src, flags, libs = _sources(fn, cand)
        except CompileError as exc:
            errors.append(f"{cand}: {exc}")
            continue
        stem = f"{fn.name()}_{cand}"
        marker = _marker(fn.name(), cand, src, flags, libs)  # the sources made once
        key = marker.stem.rsplit("_", 1)[1]
        if variant == "auto":
            before = _failed_before(marker, key)
            if before is not None:
                log.warning(
                    "auvctl: the %s build failed before (%s); using the next one. Delete %s "
                    "to retry", cand, before[:120], marker,
                )  # fmt: skip
                errors.append(f"{cand}: failed before ({marker})")
                continue
        try:
            return cached_build(src, cc, flags, libs, stem), cand
        except CompileError as exc:
            errors.append(f"{cand}: {exc}")
            if variant == "auto" and regular_or_absent(marker):
                marker.write_text(json.dumps({"key": key, "error": str(exc)}))
    raise CompileError("; ".join(errors))


def load_batch_function(lib: Path) -> tuple[ctypes._CFuncPtr, ctypes._CFuncPtr]:  # type: ignore[name-defined]
    """The ``auvctl_batch`` driver (13 arguments) and ``auvctl_run`` (one
    :class:`BatchArgs` pointer) of a compiled library, with ctypes signatures."""
    dll = ctypes.CDLL(str(lib))
    fn = dll.auvctl_batch
    vp, ll, d = ctypes.c_void_p, ctypes.c_longlong, ctypes.c_double
    fn.argtypes = [ll, vp, vp, vp, vp, ll, d, vp, vp, vp, d, d, d]
    fn.restype = ctypes.c_int
    run = dll.auvctl_run
    run.argtypes = [ctypes.POINTER(BatchArgs)]
    run.restype = ctypes.c_int
    fn._auvctl_dll = dll  # keep the library alive
    run._auvctl_dll = dll
    return fn, run


def compiled_function(
    fn: ca.Function, flags: tuple[str, ...] = ("-O1", "-ffp-contract=off")
) -> ca.Function:
    """``fn`` compiled to C by CasADi's generator, cached by content hash, loaded back with
    ``casadi.external``: same inputs and outputs, many times faster than the CasADi VM.
    Falls back to ``fn`` itself where no C compiler works (``AUVCTL_CODEGEN=off`` too)."""
    if os.environ.get("AUVCTL_CODEGEN") == "off":
        return fn
    cc = find_compiler()
    if cc is None:
        log.warning("auvctl: no C compiler; %s runs in the CasADi VM", fn.name())
        return fn
    with tempfile.TemporaryDirectory() as tmp:
        name = f"{fn.name()}.c"
        cg = ca.CodeGenerator(name, {"with_header": False})
        cg.add(fn)
        cg.generate(tmp + os.sep)
        src = Path(tmp, name).read_text()
    try:
        lib = cached_build(src, cc, (*flags, "-fPIC", "-shared"), ("-lm",), f"{fn.name()}_ext")
    except CompileError as exc:
        log.warning("auvctl: %s; %s runs in the CasADi VM", exc, fn.name())
        return fn
    return ca.external(fn.name(), str(lib))
