"""Folders trusted and files read only after checks: owner, mode, type and size.

Threat model (docs/evaluation.md, "What is verified"): a cache folder is trusted only
when you (or root) own it and no one else can write to it, at every level of its path
(a root-owned sticky folder such as ``/tmp`` may sit above it).  Whoever can write to a
trusted folder is you; checksums in it guard against accidents and torn writes, not
against an attacker with your account.  Files are read only when they are regular files
below a stated size cap, opened without blocking (a FIFO never hangs a read).
"""

from __future__ import annotations

import atexit
import contextlib
import os
import shutil
import stat
import tempfile
from pathlib import Path

from auvctl.errors import UserError

KIB, MIB = 2**10, 2**20


def cache_dir() -> Path:
    """auvctl's cache folder: ``$AUVCTL_CACHE_DIR``, else ``$XDG_CACHE_HOME/auvctl``,
    else ``~/.cache/auvctl``."""
    env = os.environ.get("AUVCTL_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "auvctl"


def _level_reason(level: str, st: os.stat_result, top: bool) -> str | None:
    """Why one level of a path may hold someone else's files (None: it may not)."""
    if st.st_uid not in (os.geteuid(), 0):
        return f"{level} is owned by user {st.st_uid}, not by you"
    writable = st.st_mode & (stat.S_IWGRP | stat.S_IWOTH)
    sticky = st.st_mode & stat.S_ISVTX and st.st_uid == 0 and not top
    if writable and not sticky:
        return f"{level} is writable by others (mode {stat.S_IMODE(st.st_mode):o})"
    return None


def untrusted_reason(folder: Path) -> str | None:
    """Why ``folder`` may hold files of someone else's, naming the level of its path at
    fault (None: every level, as given and as resolved, is yours and private)."""
    given = os.path.abspath(folder)
    real = os.path.realpath(given)
    levels = [(p, os.lstat) for p in _levels(given)] + [(p, os.stat) for p in _levels(real)]
    for level, stat_fn in levels:
        try:
            st = stat_fn(level)
        except OSError as exc:
            return f"{level} is not usable ({exc.strerror or exc})"
        if stat.S_ISLNK(st.st_mode):
            continue  # the link's target is checked with the resolved path
        if not stat.S_ISDIR(st.st_mode):
            return f"{level} is not a folder"
        top = level in (given, real)
        reason = _level_reason(level, st, top)
        if reason is not None:
            return reason
    return None


def _levels(path: str) -> list[str]:
    """``path`` and each folder above it, innermost first."""
    p = Path(path)
    return [str(p), *(str(q) for q in p.parents)]


def private_folder(prefix: str) -> Path:
    """A new private (0700) temporary folder, removed when this process exits."""
    d = Path(tempfile.mkdtemp(prefix=prefix))
    owner = os.getpid()

    def remove() -> None:
        if os.getpid() == owner:
            shutil.rmtree(d, ignore_errors=True)

    atexit.register(remove)
    try:  # worker processes leave through multiprocessing, which skips atexit
        from multiprocessing import util

        util.Finalize(None, remove, exitpriority=0)
    except ImportError:  # pragma: no cover
        pass
    return d


def trusted_subfolder(name: str) -> tuple[Path, str | None]:
    """``cache_dir()/name`` created private (0700), and why it is not to be trusted
    (None where it is)."""
    d = cache_dir() / name
    try:
        d.mkdir(parents=True, exist_ok=True, mode=0o700)
    except OSError as exc:
        return d, f"{d} is not usable ({exc.strerror or exc})"
    return d, untrusted_reason(d)


class UnsafeFile(OSError):
    """A file that is not a regular file, is too large, or cannot be read."""


def read_capped(path: Path, cap: int, follow: bool = True) -> bytes:
    """The bytes of ``path``, which must be a regular file of at most ``cap`` bytes
    (UnsafeFile otherwise; ``follow=False``: a symbolic link is refused too)."""
    flags = os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0)
    if not follow:
        flags |= getattr(os, "O_NOFOLLOW", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise UnsafeFile(f"{path}: cannot open it ({exc.strerror or exc})") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise UnsafeFile(f"{path} is not a regular file")
        if st.st_size > cap:
            raise UnsafeFile(f"{path} is {st.st_size:,} bytes, more than the {cap:,} allowed")
        chunks, total = [], 0
        while True:  # a file whose size lies (/proc) is still read at most cap + 1 bytes
            b = os.read(fd, min(MIB, cap + 1 - total))
            if not b:
                break
            chunks.append(b)
            total += len(b)
            if total > cap:
                raise UnsafeFile(f"{path} holds more than the {cap:,} bytes allowed")
        return b"".join(chunks)
    except UnsafeFile:
        raise
    except OSError as exc:
        raise UnsafeFile(f"{path}: cannot read it ({exc.strerror or exc})") from None
    finally:
        os.close(fd)


def read_text_capped(path: Path, cap: int, what: str) -> str:
    """``read_capped`` as UTF-8 text; any failure is a UserError naming ``what``."""
    try:
        return read_capped(Path(path), cap).decode("utf-8")
    except UnsafeFile as exc:
        raise UserError(f"{what}: {exc}") from None
    except UnicodeDecodeError:
        raise UserError(f"{what}: {path} is not UTF-8 text") from None


def regular_or_absent(path: Path) -> bool:
    """True where ``path`` does not exist or is a regular file (not a link, folder, FIFO
    or device)."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return True
    return stat.S_ISREG(st.st_mode)


def open_nofollow(path: Path, flags: int, mode: int = 0o644) -> int:
    """``os.open`` that refuses a symbolic link or a non-regular file at ``path`` (a
    UserError naming it), so nothing is written through a planted link."""
    try:
        fd = os.open(path, flags | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC, mode)
    except OSError as exc:
        if exc.errno == 40 or os.path.islink(path):  # ELOOP: a symbolic link
            raise UserError(
                f"{path} is a symbolic link; auvctl does not write through links (remove it)"
            ) from None
        raise UserError(f"cannot open {path}: {exc.strerror or exc}") from None
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise UserError(f"{path} is not a regular file; remove it or use another folder")
    return fd


_NUMBA_GUARDED = False


def guard_numba_cache() -> Path:
    """Point ``NUMBA_CACHE_DIR`` at a folder whose files numba may load (its index files
    are pickles, so loading one runs code): the one given, where it is trusted; else
    ``cache_dir()/numba``, where trusted; else a private temporary folder (removed at
    exit), with one line.  Never the ``__pycache__`` next to the sources.  Returns it."""
    global _NUMBA_GUARDED
    import logging
    import sys

    given = os.environ.get("NUMBA_CACHE_DIR")
    if _NUMBA_GUARDED and given:
        return Path(given)
    if given:
        d = Path(given)
        with contextlib.suppress(OSError):  # the check below reports the folder
            d.mkdir(parents=True, exist_ok=True, mode=0o700)
        reason = untrusted_reason(d)
    else:
        d, reason = trusted_subfolder("numba")
    if reason is not None:
        bad, d = d, private_folder("auvctl-numba-")
        logging.getLogger(__name__).warning(
            "auvctl: numba's cache %s is unsafe (%s); compiling into %s instead", bad, reason, d
        )
    os.environ["NUMBA_CACHE_DIR"] = str(d)
    if "numba" in sys.modules:  # imported before auvctl: make it read the folder again
        from numba.core import config

        config.reload_config()
    _NUMBA_GUARDED = True
    return d


def refuse_links(folder: Path, depth: int = 3) -> None:
    """UserError naming the first symbolic link inside ``folder`` (down to ``depth``
    levels): outputs are never written through a link planted in a results folder."""
    folder = Path(folder)
    if folder.is_symlink():
        return  # the folder itself may be a link (a user's choice); its entries may not
    todo = [(folder, 0)]
    while todo:
        d, level = todo.pop()
        try:
            entries = list(os.scandir(d))
        except OSError:
            continue
        for e in entries:
            if e.is_symlink():
                raise UserError(
                    f"{e.path} is a symbolic link; auvctl writes no output through links "
                    "(remove it, or use another folder)"
                )
            if level < depth and e.is_dir(follow_symlinks=False):
                todo.append((Path(e.path), level + 1))


def check_writable(path: Path, what: str) -> None:
    """UserError unless a file can be written at ``path``: its nearest existing folder
    takes a new file (probed with a temporary file, removed at once), and ``path`` is not
    a link, folder or device.  Called before any long work, so nothing is lost to a late
    refusal."""
    path = Path(path)
    if os.path.islink(path) or (path.exists() and not path.is_file()):
        raise UserError(f"{what} {path}: not a regular file (a link, folder or device)")
    folder = path.parent if str(path.parent) else Path(".")
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    try:
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        raise UserError(f"{what} {path}: cannot write there ({exc.strerror or exc})") from None
