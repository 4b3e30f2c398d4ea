"""Output that is either the previous complete version or the new complete one, never a mix.

The command line (:mod:`hddlib.reproduce`, :mod:`hddlib.production`) writes every output into a
temporary entry in the target directory itself (same file system, so the final :func:`os.replace`
is a rename) and moves it into place only when it is complete; the moves run with SIGINT held back
(:func:`defer_sigint`), and a shared file is read, updated and replaced under an exclusive lock
(:func:`locked`). Temporary entries are hidden (their names start with a dot) and removed on any
failure.
"""

from __future__ import annotations

import os
import shutil
import signal
import tempfile
import threading
import uuid
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: no locking
    fcntl = None  # type: ignore[assignment]

__all__ = ["check_out_dir", "atomic_write_text", "locked", "defer_sigint", "replace_dir", "write_together",
           "staging_dir"]


def check_out_dir(out: Path, files: Sequence[str] = (), flag: str = "--out") -> Path:
    """Make sure ``out`` is, or can be created as, a writable directory (it is created, and a probe
    file written and removed) in which each of ``files`` is absent or a regular file; ``ValueError``
    naming the path otherwise. Returns ``out`` as a :class:`~pathlib.Path`.

    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> (d / "x.json").mkdir()
    >>> check_out_dir(d, ["x.json"])
    Traceback (most recent call last):
    ...
    ValueError: --out ...: .../x.json exists and is not a file; remove it or choose another --out
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"{flag} {out} exists and is not a directory; give a directory path")
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix=".hddlib-write-test-"):
            pass
    except OSError as exc:
        raise ValueError(f"{flag} {out} is not a writable directory ({exc.strerror or exc}); "
                         "choose a writable directory") from None
    for name in files:
        p = out / name
        if (p.exists() or p.is_symlink()) and not p.is_file():
            raise ValueError(f"{flag} {out}: {p} exists and is not a file; remove it or choose another {flag}")
    return out


@contextmanager
def staging_dir(parent: Path, name: str) -> Iterator[Path]:
    """A new hidden directory ``parent/.<name>.partial-XXXX``, removed (with what is left in it)
    when the block ends."""
    d = Path(tempfile.mkdtemp(prefix=f".{name}.partial-", dir=parent))
    try:
        yield d
    finally:
        shutil.rmtree(d, ignore_errors=True)


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file beside it and :func:`os.replace`: a
    reader sees the old content or the new, never part of it."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.partial-")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with _quiet():
            os.unlink(tmp)
        raise


@contextmanager
def locked(lock_path: Path) -> Iterator[None]:
    """Hold an exclusive ``fcntl.flock`` on ``lock_path`` (created if needed, never removed: removing
    a lock file races with the next locker) while the block runs. Without ``fcntl``: no lock."""
    if fcntl is None:  # pragma: no cover
        yield
        return
    with open(lock_path, "a") as fh:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)


@contextmanager
def defer_sigint() -> Iterator[None]:
    """Hold a SIGINT (Ctrl-C) back until the block ends, then deliver it (``KeyboardInterrupt``
    with the default handler), so that a group of renames is not cut in the middle. Only in the
    main thread (elsewhere signals cannot be handled and the block runs as is)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got: list = []
    old = signal.signal(signal.SIGINT, lambda signum, frame: got.append((signum, frame)))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
        if got:
            if callable(old):
                old(*got[0])
            elif old == signal.SIG_DFL:
                raise KeyboardInterrupt


def replace_dir(new: Path, target: Path) -> None:
    """Put directory ``new`` at ``target``: the old ``target`` directory (if any) is renamed aside,
    ``new`` renamed in, then the old one deleted; if the second rename fails the old one is put
    back. ``NotADirectoryError`` (and nothing moved) if ``target`` exists and is not a directory."""
    new, target = Path(new), Path(target)
    if target.is_symlink() or (target.exists() and not target.is_dir()):
        raise NotADirectoryError(f"{target} exists and is not a directory")
    old = None
    with defer_sigint():
        if target.exists():
            old = target.with_name(f".{target.name}.old-{os.getpid()}-{uuid.uuid4().hex[:8]}")
            os.replace(target, old)
        try:
            os.replace(new, target)
        except BaseException:
            if old is not None:
                os.replace(old, target)
            raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def write_together(out: Path, writers: dict[str, Callable[[Path], None]]) -> None:
    """Write several files of ``out`` as a group: ``writers[name](path)`` writes each into a
    hidden staging directory of ``out``; only when all have succeeded are they renamed into place
    (one after the other, with SIGINT held back). On a failure nothing of ``out`` has changed."""
    out = Path(out)
    with staging_dir(out, "output") as stage:
        for name, write in writers.items():
            write(stage / name)
        with defer_sigint():
            for name in writers:
                os.replace(stage / name, out / name)


@contextmanager
def _quiet():
    try:
        yield
    except OSError:
        pass
