"""What results look like at the edges, in one place: JSON, CSV cells and
files, and the conversions between seconds and ROS time stamps."""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from orni_aero.errors import InputError

NANOSECONDS = 1_000_000_000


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
    """A CSV file of ``rows`` (cells as :func:`cell` gives them). Raises
    InputError when the file cannot be written."""
    try:
        with open(path, "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(list(header))
            writer.writerows(rows)
    except OSError as exc:
        raise InputError(f"{path}: cannot write: {exc.strerror or exc}") from None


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
    folder = where.parent
    if not folder.is_dir():
        raise InputError(f"{option} {path}: folder {folder} does not exist")
    return path


def stamp_seconds(sec: int, nanosec: int) -> float:
    """A ROS time stamp (sec, nanosec) as seconds."""
    return sec + 1e-9 * nanosec


def seconds_stamp(t: float) -> tuple[int, int]:
    """Seconds as a ROS time stamp (sec, nanosec), nanosec in [0, 1e9). The
    whole seconds are split off first (exactly), so that the nanoseconds keep
    all the fraction has: ``stamp_seconds`` of the result gives ``t`` back."""
    sec = math.floor(t)
    nanosec = round((t - sec) * NANOSECONDS)
    if nanosec == NANOSECONDS:
        sec, nanosec = sec + 1, 0
    return int(sec), int(nanosec)
