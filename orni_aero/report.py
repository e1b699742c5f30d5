# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""What results look like at the edges, in one place: JSON, CSV cells and
files, and the conversions between seconds and ROS time stamps."""

from __future__ import annotations

import contextlib
import csv
import json
import math
import os
import stat
import sys
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path

import numpy as np

from orni_aero.errors import InputError


def _json_value(value):
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None  # JSON has no NaN; null says "undefined here"
    return value


def json_text(obj, indent: int | None = 2) -> str:
    """JSON of results: numpy scalars as numbers, NaN and infinities as null."""
    def clean(o):
        if isinstance(o, dict):
            return {k: clean(v) for k, v in o.items()}
        if isinstance(o, (list, tuple)):
            return [clean(v) for v in o]
        return _json_value(o)
    return json.dumps(clean(obj), indent=indent)


def cell(value, digits: int = 9) -> str:
    """One CSV cell: text as it is, booleans as 1/0, numbers to ``digits``
    significant digits, and an empty cell where a number is not finite (no
    made-up number)."""
    if isinstance(value, str):
        return value
    if isinstance(value, (bool, np.bool_)):
        return "1" if value else "0"
    return f"{value:.{digits}g}" if math.isfinite(value) else ""


def write_csv(path: str, header: Iterable[str], rows: Iterable[Iterable]) -> None:
    """A CSV file of ``rows`` (cells as :func:`cell` gives them), written
    whole or not at all. Raises InputError when the file cannot be written."""
    with atomic_open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(list(header))
        writer.writerows(rows)


#: The names of a process's standard streams: an output named so is written
#: through the stream it already has open (the shell's ``>>`` stays an
#: append), never reopened (which would truncate the file behind it) or
#: replaced by a rename (which would drop what the stream wrote before).
_STREAM_NAMES = {"/dev/stdin": 0, "/dev/stdout": 1, "/dev/stderr": 2}


def standard_stream(path: str | os.PathLike) -> int | None:
    """The file descriptor that ``path`` names (``/dev/stdout``,
    ``/dev/stderr``, ``/dev/fd/N``, ``/proc/self/fd/N``), else None."""
    name = os.path.normpath(os.path.abspath(os.fspath(path)))
    if name in _STREAM_NAMES:
        return _STREAM_NAMES[name]
    for prefix in ("/dev/fd/", "/proc/self/fd/", f"/proc/{os.getpid()}/fd/"):
        if name.startswith(prefix) and name[len(prefix):].isdigit():
            return int(name[len(prefix):])
    return None


def output_target(path: str | os.PathLike) -> tuple[Path, bool]:
    """Where an output named ``path`` is written, and whether it is written
    through: a standard stream's name (:func:`standard_stream`) is written
    through its open descriptor (True); a path that does not exist or is a
    regular file is replaced whole (False); a symlink, by its target's rules
    (the link stays a link); a character device or a FIFO (a pipe) is
    written through (True), never replaced. Anything else (a folder, a block
    device, a socket) is refused with InputError."""
    if standard_stream(path) is not None:
        return Path(path), True
    try:
        mode = os.stat(path).st_mode  # through symlinks
    except FileNotFoundError:
        # Nothing there, or a dangling symlink: its target is created.
        return Path(os.path.realpath(path)), False
    except OSError as exc:
        raise InputError(f"{path}: cannot write: {exc.strerror or exc}") from None
    if stat.S_ISREG(mode):
        return Path(os.path.realpath(path)), False
    if stat.S_ISCHR(mode) or stat.S_ISFIFO(mode):
        # The path itself, not its resolution: a FIFO's "target" is no path.
        return Path(path), True
    kind = "a folder" if stat.S_ISDIR(mode) else "a block device" if stat.S_ISBLK(mode) \
        else "a socket" if stat.S_ISSOCK(mode) else "not a regular file"
    raise InputError(f"{path}: is {kind}; an output is a file, a character device or a FIFO")


def cannot_write(path, exc: OSError) -> InputError:
    """The InputError of an output that could not be written (bad input:
    the path, the disk, the device; exit 2)."""
    return InputError(f"{path}: cannot write: {exc.strerror or exc}")


class OutputFile:
    """An output written whole or not at all: into a temporary file in the
    folder of the file it replaces (``temporary``), renamed over it by
    :meth:`commit`, or removed by :meth:`discard`; what stood there before
    stays until the rename, and a reader never sees half a file. Two
    writers of one path each leave a whole file (the last rename wins).

    Only a regular file (or nothing) is replaced (:func:`output_target`): a
    symlink's target is written and the link stays; a character device or
    FIFO is written through (``temporary`` is the path itself, and a
    failure cannot be taken back)."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.target, self.through = output_target(path)
        if self.through:
            self.temporary = str(self.path)
            return
        try:
            handle, name = tempfile.mkstemp(prefix=f".{self.target.name}.", suffix=".part"
                                            + self.path.suffix, dir=self.target.parent)
        except OSError as exc:
            raise cannot_write(path, exc) from None
        os.close(handle)
        self.temporary = name

    def open(self, mode: str, **kwargs):
        """The file to write the output into: the temporary file, or (written
        through) the device, the FIFO or the standard stream's descriptor
        itself (a duplicate: closing it leaves the stream open)."""
        fd = standard_stream(self.path)
        if fd is None:
            try:
                return open(self.temporary, mode, **kwargs)  # noqa: SIM115 - the caller's
            except OSError as exc:
                self.discard()
                raise cannot_write(self.path, exc) from None
        for stream in (sys.stdout, sys.stderr):  # what they hold goes first
            with contextlib.suppress(Exception):
                stream.flush()
        try:
            return os.fdopen(os.dup(fd), mode, **kwargs)
        except OSError as exc:
            raise cannot_write(self.path, exc) from None

    def commit(self) -> None:
        if self.through:
            return
        try:
            try:  # a file replaced keeps its mode; a new one has the umask's
                mode = stat.S_IMODE(os.stat(self.target).st_mode)
            except FileNotFoundError:
                mode = 0o666 & ~_UMASK  # mkstemp's 0600 is no output's
            os.chmod(self.temporary, mode)
            os.replace(self.temporary, self.target)
        except OSError as exc:
            self.discard()
            raise cannot_write(self.path, exc) from None

    def close(self, closing, keep: bool) -> None:
        """``closing()`` (a writer's last bytes, the file's close), then the
        file renamed into place (``keep``) or removed. An OSError of the
        closing (a full disk, /dev/full) is InputError, and leaves nothing."""
        try:
            closing()
        except OSError as exc:
            self.discard()
            raise cannot_write(self.path, exc) from None
        if keep:
            self.commit()
        else:
            self.discard()

    def discard(self) -> None:
        if self.through:
            return
        with contextlib.suppress(FileNotFoundError):
            os.unlink(self.temporary)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


#: The process's umask, read once (reading it means setting it).
_UMASK = _umask()


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "w", **kwargs) -> Iterator:
    """The open file of an output (:meth:`OutputFile.open`): renamed into
    place when the block ends, removed when it raises. An OSError of the
    writing is InputError."""
    output = OutputFile(path)
    f = output.open(mode, **kwargs)
    try:
        with f:
            yield f
    except OSError as exc:
        output.discard()
        raise cannot_write(path, exc) from None
    except BaseException:
        output.discard()
        raise
    output.commit()


def refuse_overwriting_inputs(outputs: dict[str, str | None], inputs: Iterable[str]) -> None:
    """Before anything is opened for writing: no output (option -> path) may
    be an input file, or lie inside an input folder (a bag), under any name
    (links, relative paths)."""
    sources = [Path(p).resolve() for p in inputs if p and os.path.exists(p)]
    for option, path in outputs.items():
        if not path:
            continue
        target = Path(path).resolve()
        for source in sources:
            same = target.exists() and os.path.samefile(target, source)
            if same or (source.is_dir() and source in target.parents):
                raise InputError(f"{option} {path}: is the input {source}; refusing to "
                                 "overwrite it (choose another output name)")


#: What ``--plot`` writes: matplotlib's formats that a user opens.
PLOT_FORMATS = ("png", "pdf", "svg", "jpg", "jpeg")


def output_file(option: str, path: str | None, formats: tuple[str, ...] = ()) -> str | None:
    """Check, before any work is done, that ``path`` can be written as a file:
    its folder exists, it is not a folder, and it ends in one of ``formats``
    (any name where none are given). Returns it; raises InputError naming the
    option."""
    if path is None:
        return None
    where = Path(path)
    if formats and where.suffix.lower().lstrip(".") not in formats:
        raise InputError(f"{option} {path}: expected a file name ending in "
                         + ", ".join("." + f for f in formats))
    if where.is_dir():
        raise InputError(f"{option} {path}: is a folder; expected a file name")
    try:
        target, through = output_target(path)
    except InputError as exc:
        raise InputError(f"{option} {exc}") from None
    if not through and not target.parent.is_dir():
        raise InputError(f"{option} {path}: folder {target.parent} does not exist")
    return path
