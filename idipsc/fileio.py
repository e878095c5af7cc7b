"""Reading program files safely, and atomic file writes: an output file is complete or absent, and a failed
run never clobbers an input."""

from __future__ import annotations

import contextlib
import os
import secrets
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

import click

# The largest program file read. Policies are a few KB (the largest example is under 5 KB); the parser takes
# about 20 µs a token, so 512 KiB (some 100,000 tokens and more) already takes it seconds, and without a
# bound `use "/dev/zero";` (or a symlink to it) would read forever.
MAX_SOURCE_BYTES = 512 << 10


class SourceError(Exception):
    """A program file that cannot be read as text. `code` is a diagnostic code (bad-file, bad-encoding);
    for bad-encoding, `offset` is the first bad byte and `before` the text up to it (for its line and
    column); `regular` is False for a directory, FIFO or device."""

    def __init__(self, code: str, message: str, offset: int | None = None, before: str = "",
                 regular: bool = True) -> None:
        super().__init__(message)
        self.code = code
        self.message = message
        self.offset = offset
        self.before = before
        self.regular = regular


def read_source(path: str | Path) -> str:
    """The text of a program file: a regular file of at most MAX_SOURCE_BYTES that is UTF-8 throughout.

    Line breaks are kept as they are (`\r\n`, a lone `\r`): the lexer reads all three as one, and offsets
    into the text stay offsets into the file. Raises SourceError for a file that is not regular (a FIFO or
    a device would block or never end), too large, or not UTF-8 (a lone surrogate is not UTF-8 either);
    OSError when it cannot be opened at all.
    """
    # O_NONBLOCK: opening a FIFO without a writer returns at once instead of hanging; fstat then refuses it.
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0))
    with os.fdopen(fd, "rb") as f:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise SourceError("bad-file", f"{path} is not a regular file", regular=False)
        data = f.read(MAX_SOURCE_BYTES + 1)
    if len(data) > MAX_SOURCE_BYTES:
        raise SourceError("bad-file", f"{path} is larger than {MAX_SOURCE_BYTES >> 10} KiB; a program file is "
                                      "at most that")
    return decode_source(data)


def decode_source(data: bytes) -> str:
    """`data` as UTF-8 text, or SourceError at the first byte that is not UTF-8."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        start = exc.start
        before = data[:start].decode("utf-8")  # valid: the error is the first one
        surrogate = data[start] == 0xED and start + 1 < len(data) and 0xA0 <= data[start + 1] <= 0xBF
        what = "starts a UTF-16 surrogate, which UTF-8 text cannot hold" if surrogate else "is not UTF-8 text"
        raise SourceError("bad-encoding", f"byte 0x{data[start]:02x} at offset {start} {what}", start,
                          before) from None


class OutputError(click.ClickException):
    """An output path that cannot be written (exit 2, like any other bad argument): its parent is a file, it
    is a FIFO or a device, the directory is read-only, the disk is full. The message names the path."""

    exit_code = 2


_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


def _kind(mode: int) -> str:
    return next((what for test, what in _KINDS if test(mode)), "not a regular file")


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc)


def _not_a_directory(path: str | Path, real: Path) -> Path | None:
    """The first existing ancestor of `path` (as given, else as resolved) that is not a directory: why its
    parent cannot be made."""
    for p in (Path(path), real):
        for parent in reversed(p.parents):
            if parent.exists() and not parent.is_dir():
                return parent
    return None


def output_target(path: str | Path) -> tuple[Path, os.stat_result | None]:
    """Where writing `path` goes, and what is there now (None: nothing yet).

    A symlink is written through, to its target, as editors do; a dangling one creates its target. Anything
    that is not a regular file (a directory, a FIFO, a device, a socket) is refused: replacing it with a
    file would destroy it, and writing into it is not what `-o` means.
    """
    real = Path(os.path.realpath(path))
    try:
        st = os.stat(real)
    except FileNotFoundError:
        return real, None
    except OSError as exc:  # a symlink loop, a parent that is a file, no permission to look
        blocker = _not_a_directory(path, real)
        why = f"{blocker} is not a directory" if blocker is not None else _reason(exc)
        raise OutputError(f"cannot write {path}: {why}") from None
    if not stat.S_ISREG(st.st_mode):
        raise OutputError(f"cannot write {path}: it is {_kind(st.st_mode)}, not a regular file")
    return real, st


def check_output(path: str | Path) -> None:
    """OutputError now for a path that writing would refuse later (not a regular file, a parent that is a
    file), so that a long run (synth, repair, record) does not end in it."""
    real, _ = output_target(path)
    blocker = _not_a_directory(path, real)
    if blocker is not None:
        raise OutputError(f"cannot write {path}: {blocker} is not a directory")


def _make_parent(path: str | Path, real: Path) -> None:
    try:
        real.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # FileExistsError, NotADirectoryError: some parent is a file
        blocker = _not_a_directory(path, real)
        why = f"{blocker} is not a directory" if blocker is not None else _reason(exc)
        raise OutputError(f"cannot write {path}: {why}") from None


def _create_temp(path: str | Path, real: Path) -> tuple[int, Path]:
    """A new file beside the target. Mode 0o666 lets the umask decide a new file's mode, as for any
    editor's file (mkstemp would give 0o600 whatever the umask)."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)
    for _ in range(100):
        tmp = real.parent / f".{real.name}.{secrets.token_hex(6)}.tmp"
        try:
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:
            continue
        except OSError as exc:
            raise OutputError(f"cannot write {path}: {_reason(exc)}") from None
    raise OutputError(f"cannot write {path}: cannot create a temporary file in {real.parent}")


def _keep_owner_and_mode(fd: int, old: os.stat_result) -> None:
    """The replaced file's permissions (and group, where allowed) carry over to the new one."""
    os.fchmod(fd, stat.S_IMODE(old.st_mode))
    if hasattr(os, "fchown") and old.st_gid != os.fstat(fd).st_gid:
        with contextlib.suppress(OSError):  # only root or a member of the group may give it away
            os.fchown(fd, -1, old.st_gid)


@contextlib.contextmanager
def open_atomic(path: str | Path) -> Iterator[BinaryIO]:
    """A binary file that becomes `path` when the block ends without an error, and vanishes otherwise
    (Ctrl-C included): an output is complete, or the old file (if any) is left as it was.

    Through a symlink the target is written; an existing file keeps its mode; see `output_target` for what
    is refused. OSError (no permission, disk full, ...) becomes OutputError, naming `path`.
    """
    real, old = output_target(path)
    _make_parent(path, real)
    fd, tmp = _create_temp(path, real)
    try:
        with os.fdopen(fd, "wb") as f:
            if old is not None:
                _keep_owner_and_mode(f.fileno(), old)
            yield f
        os.replace(tmp, real)
    except BaseException as exc:
        tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise OutputError(f"cannot write {path}: {_reason(exc)}") from None
        raise


def write_atomic(path: str | Path, data: str | bytes) -> None:
    """Write a whole file or nothing (see `open_atomic`)."""
    with open_atomic(path) as f:
        f.write(data.encode("utf-8") if isinstance(data, str) else data)
