# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""A flight campaign: many logs replayed in a process pool, one summary row
per flight (``orni-aero replay LOG1 LOG2 ... --jobs N --summary flights.csv
--out DIR``). A log that fails is a row with its error, never the end of the
campaign; Ctrl-C stops with the rows done so far; each worker replays with
bounded memory (a replay streams its log, and a worker keeps at most
KEPT_ROWS rows of a flight).
"""

from __future__ import annotations

import glob
import math
import os
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path

import numpy as np

from orni_aero.aircraft import weight_n
from orni_aero.errors import InputError

#: Files a campaign takes from a folder.
LOG_SUFFIXES = (".tlog", ".bin", ".log", ".ulg", ".mcap", ".db3")
#: The columns of the summary, one row per flight.
SUMMARY_COLUMNS = ("log", "exit_status", "error", "duration_s", "estimates",
                   "no_estimate_samples", "no_estimate_reasons", "frequency_min_hz",
                   "frequency_max_hz", "lift_to_weight_mean", "thrust_mean_n",
                   "power_mean_w", "stall_fraction_mean", "lift_factor", "drag_area_m2",
                   "calibration_cycles")
#: Rows a worker keeps of each flight for the summary's means (evenly thinned).
KEPT_ROWS = 20_000


def expand(paths: list[str]) -> list[str]:
    """Log paths from files, folders (their logs and bag folders, sorted) and
    globs, each once, in order."""
    out: list[str] = []
    for path in paths:
        matches = sorted(glob.glob(path)) if glob.has_magic(path) else [path]
        if glob.has_magic(path) and not matches:
            raise InputError(f"{path}: matches no file")
        for match in matches:
            p = Path(match)
            if p.is_dir() and not (p / "metadata.yaml").is_file():
                out += sorted(str(c) for c in p.iterdir()
                              if c.suffix.lower() in LOG_SUFFIXES
                              or (c / "metadata.yaml").is_file())
            else:
                out.append(match)
    seen = set()
    return [p for p in out if not (p in seen or seen.add(p))]


def output_names(logs: list[str]) -> dict[str, str]:
    """A name per log for its outputs: its stem, with its folder's name
    before it where two logs share one."""
    stems = [Path(log).stem for log in logs]
    return {log: (f"{Path(log).parent.name}_{stem}" if stems.count(stem) > 1 else stem)
            for log, stem in zip(logs, stems, strict=True)}


def replay_one(log: str, config: str | None, overrides: list[str], node: str,
               out: str | None, name: str, bag: bool) -> dict:
    """One flight's summary row (in a worker): never raises."""
    from orni_aero.config import load_config
    from orni_aero.replay.driver import replay

    row = dict.fromkeys(SUMMARY_COLUMNS, "")
    row["log"] = log
    try:
        cfg = load_config(config, overrides, node)
        folder = Path(out) if out else None
        csv_path = str(folder / f"{name}.csv") if folder else None
        bag_path = str(folder / f"{name}.mcap") if folder and bag else None
        result = replay(log, cfg, csv_path=csv_path, bag=bag_path, keep_rows=KEPT_ROWS)
        summary = result.summary
        if folder and summary["estimates"]:
            from orni_aero.design.plots import plot_replay
            plot_replay(result, str(folder / f"{name}.png"), f"Replay of {Path(log).name}",
                        weight_n(cfg))
        row.update(_flight_values(result))
        row["exit_status"] = 0 if summary["estimates"] else 1
        if not summary["estimates"]:
            row["error"] = f"no estimate: {summary['main_reason']}"
    except InputError as exc:
        row.update(exit_status=2, error=str(exc))
    except Exception as exc:  # a bug, not the log's fault: said, and the campaign goes on
        row.update(exit_status=3, error=f"internal error: {type(exc).__name__}: {exc}")
    return row


def _flight_values(result) -> dict:
    s = result.summary
    ok = np.array([status == "ok" for status in result.rows["status"]], dtype=bool)

    def mean(column):
        values = result.column(column)[ok] if ok.any() else np.array([])
        values = values[np.isfinite(values)]
        return float(values.mean()) if values.size else math.nan
    frequency = result.column("frequency_hz")[ok] if ok.any() else np.array([])
    frequency = frequency[np.isfinite(frequency) & (frequency > 0)]  # flapping, not gliding
    calibration = s["calibration"]
    return {"duration_s": s["duration_s"], "estimates": s["estimates"],
            "no_estimate_samples": s["no_estimate_samples"],
            "no_estimate_reasons": "; ".join(f"{k} {v}"
                                             for k, v in s["no_estimate_reasons"].items()),
            "frequency_min_hz": float(frequency.min()) if frequency.size else math.nan,
            "frequency_max_hz": float(frequency.max()) if frequency.size else math.nan,
            "lift_to_weight_mean": mean("lift_to_weight"), "thrust_mean_n": mean("thrust_mean_n"),
            "power_mean_w": mean("power_mean_w"), "stall_fraction_mean": mean("stall_fraction"),
            "lift_factor": math.nan if calibration["lift_factor"] is None
            else calibration["lift_factor"],
            "drag_area_m2": math.nan if calibration["drag_area_m2"] is None
            else calibration["drag_area_m2"],
            "calibration_cycles": calibration["cycles"]}


def run_campaign(logs: list[str], config: str | None, overrides: list[str], node: str,
                 jobs: int, out: str | None, bag: bool, on_row=None) -> tuple[list[dict], bool]:
    """Every log's row, in the order of ``logs`` (``on_row(row)`` as each
    completes), and whether the campaign was interrupted (Ctrl-C: the rows
    done so far)."""
    names = output_names(logs)
    rows: dict[str, dict] = {}
    interrupted = False
    # No max_tasks_per_child: Python 3.11's pool hangs when it replaces a
    # worker that retired (CPython gh-115634); memory is bounded without it.
    pool = ProcessPoolExecutor(max_workers=jobs)
    try:
        pending = {pool.submit(replay_one, log, config, overrides, node, out, names[log], bag): log
                   for log in logs}
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                log = pending.pop(future)
                rows[log] = future.result()
                if on_row is not None:
                    on_row(rows[log])
    except KeyboardInterrupt:
        interrupted = True
        # The flight in the air is dropped, not waited for: the workers go
        # (Python 3.14 has terminate_workers(); until then its process list).
        workers = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for worker in workers:
            worker.terminate()
    finally:
        if not interrupted:
            pool.shutdown(wait=True)
    return [rows[log] for log in logs if log in rows], interrupted


def jobs_default() -> int:
    return max(1, (os.cpu_count() or 1))
