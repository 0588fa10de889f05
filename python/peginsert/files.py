"""The files a user names: inputs that must be regular files, and outputs checked before any
work and written atomically (a temporary file in the same directory, flushed and fsynced, then
renamed over the target, then the directory fsynced), so that a failure mid-write leaves the old
file intact and no partial file. The study store writes its chunks and manifest the same way,
through :func:`write_bytes_atomic`."""

from __future__ import annotations

import contextlib
import os
import stat
import sys
import tempfile
from collections.abc import Iterator, Sequence
from os import PathLike, fspath
from pathlib import Path
from typing import IO

from peginsert.errors import ParameterError

__all__ = [
    "MAX_INPUT_BYTES",
    "TEMP_MARK",
    "atomic_output",
    "atomic_path",
    "check_input_file",
    "check_output_file",
    "fsync_directory",
    "not_regular",
    "output_mode",
    "process_umask",
    "read_text_checked",
    "same_file",
    "write_bytes_atomic",
    "write_text_atomic",
]

#: The largest input file read whole (bytes): a program, a plan file.
MAX_INPUT_BYTES = 64 * 2**20

_Path = str | PathLike[str]


def check_input_file(field: str, path: _Path) -> Path:
    """``path`` as a :class:`~pathlib.Path`, refused (``ParameterError`` on ``field``) unless it
    is an existing regular file: not a directory, a FIFO or a device, which would be read
    forever or not at all."""
    p = Path(fspath(path))
    try:
        mode = p.stat().st_mode
    except OSError as e:
        raise ParameterError(field, fspath(path), f"an existing, readable file ({e.strerror})") from None
    kind = not_regular(mode)
    if kind is not None:
        raise ParameterError(field, fspath(path), f"a regular file (this is {kind})")
    return p


def not_regular(mode: int) -> str | None:
    """What a file of ``st_mode`` ``mode`` is, in words, when it is not a regular file (None when
    it is): one that would be read forever or not at all."""
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    return "not a regular file"


def read_text_checked(field: str, path: _Path, *, max_bytes: int = MAX_INPUT_BYTES) -> str:
    """The UTF-8 text of the regular file ``path`` (:func:`check_input_file`), at most
    ``max_bytes`` long: ``ParameterError`` on ``field`` otherwise."""
    p = check_input_file(field, path)
    with open(p, "rb") as f:
        data = f.read(max_bytes + 1)
    if len(data) > max_bytes:
        raise ParameterError(field, fspath(path), f"a file of at most {max_bytes} bytes")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ParameterError(field, fspath(path), f"UTF-8 text ({e.reason} at byte {e.start})") from None


def check_output_file(field: str, path: _Path, *, overwrite: bool = True, inputs: Sequence[_Path | None] = ()) -> Path:
    """``path`` as a :class:`~pathlib.Path`, checked before any work: a file name (not a
    directory) in an existing, writable directory, not one of ``inputs`` (existing or not:
    :func:`same_file`), and, unless ``overwrite``, not an existing file. ``ParameterError`` on ``field`` otherwise."""
    p = Path(fspath(path))
    value = fspath(path)
    if p.is_dir():
        raise ParameterError(field, value, "a file name, not a directory")
    parent = p.parent if fspath(p.parent) else Path(".")
    if not parent.is_dir():
        raise ParameterError(field, value, f"a file in an existing directory ({fspath(parent)} is not one)")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ParameterError(field, value, f"a file in a writable directory ({fspath(parent)} is not writable)")
    try:  # the writer's own first step (a system directory like /proc passes os.access as root)
        fd, probe = tempfile.mkstemp(prefix=f".{p.name}{TEMP_MARK}", dir=parent)
    except OSError as e:
        raise ParameterError(
            field, value, f"a file in a directory that takes new files ({fspath(parent)}: {e.strerror})"
        ) from None
    os.close(fd)
    os.unlink(probe)
    for other in inputs:
        if other is not None and same_file(p, Path(fspath(other))):
            raise ParameterError(field, value, f"another file than the input {fspath(other)}")
    if p.exists():
        if not p.is_file():
            raise ParameterError(field, value, "a regular file (this exists and is not one)")
        if not overwrite:
            raise ParameterError(field, value, "a file that does not exist yet (add --force to replace it)")
    return p


def same_file(a: _Path, b: _Path) -> bool:
    """Whether ``a`` and ``b`` name one file: the same file where both exist (links included),
    the same absolute path where either does not yet."""
    pa, pb = Path(fspath(a)), Path(fspath(b))
    if pa.exists() and pb.exists():
        return os.path.samefile(pa, pb)
    return pa.resolve() == pb.resolve()


#: The mark in the name of a temporary file beside its target (``.NAME.tmp-XXXX``): a directory
#: scan (the study store's) recognises and removes one a killed process left behind.
TEMP_MARK = ".tmp-"


def fsync_directory(directory: _Path) -> None:
    """Flush ``directory``'s entries to disk (a rename into it survives a power cut); a no-op on
    Windows, where a directory cannot be opened."""
    if sys.platform == "win32":  # pragma: no cover
        return
    fd = os.open(fspath(directory), os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def process_umask() -> int:
    """The process's file-mode creation mask, read without changing it where the system says
    (Linux's ``/proc/self/status``), else by setting and restoring it."""
    with contextlib.suppress(OSError, ValueError):
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def output_mode(target: _Path) -> int:
    """The permission bits a written ``target`` gets: the replaced file's own where it exists (a
    shared file stays shared), else ``0o666`` less the process's umask, as ``open`` would create
    it (a temporary file is created ``0o600``)."""
    with contextlib.suppress(OSError):
        return stat.S_IMODE(os.stat(fspath(target)).st_mode)
    return 0o666 & ~process_umask()


@contextlib.contextmanager
def atomic_path(path: _Path) -> Iterator[Path]:
    """A temporary path beside ``path`` (``.NAME.tmp-XXXX``) for a writer that takes a file name
    (a figure's ``savefig``, with its format given): on a clean exit the file written there is
    fsynced, given :func:`output_mode`, and replaces ``path`` whole, and the directory is fsynced;
    on an exception it is removed and ``path`` is as it was. Every file the package writes goes
    through here."""
    target = Path(fspath(path))
    parent = target.parent if fspath(target.parent) else Path(".")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}{TEMP_MARK}", dir=parent)
    except OSError as e:  # named by the file asked for, not the temporary one
        raise OSError(e.errno, f"cannot write {fspath(target)}: {e.strerror} in {fspath(parent)}") from None
    os.close(fd)
    try:
        yield Path(tmp)
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.chmod(tmp, output_mode(target))
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    fsync_directory(parent)


def write_bytes_atomic(path: _Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_path`): ``path`` is always the
    old file or the new one, never a partial one."""
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        f.write(data)
        f.flush()


@contextlib.contextmanager
def atomic_output(path: _Path, *, newline: str | None = None) -> Iterator[IO[str]]:
    """A text file (UTF-8) to write ``path``'s new content to, replacing ``path`` whole on a
    clean exit and leaving it as it was on an exception (see :func:`atomic_path`)."""
    with atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8", newline=newline) as f:
        yield f


def write_text_atomic(path: _Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_output`)."""
    with atomic_output(path) as f:
        f.write(text)
