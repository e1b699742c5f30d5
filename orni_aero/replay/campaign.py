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

import contextlib
import glob
import math
import multiprocessing
import os
import signal
import time
from pathlib import Path

import numpy as np

from orni_aero.aircraft import weight_n
from orni_aero.errors import InputError
from orni_aero.report import refuse_overwriting_inputs

#: Files a campaign takes from a folder.
LOG_SUFFIXES = (".tlog", ".bin", ".log", ".ulg", ".mcap", ".db3")
#: The columns of the summary, one row per flight.
SUMMARY_COLUMNS = ("log", "output_name", "exit_status", "error", "duration_s", "estimates",
                   "no_estimate_samples", "no_estimate_reasons", "frequency_min_hz",
                   "frequency_max_hz", "lift_to_weight_mean", "thrust_mean_n",
                   "power_mean_w", "stall_fraction_mean", "lift_factor", "drag_area_m2",
                   "calibration_cycles")
#: Rows a worker keeps of each flight for the summary's means (evenly thinned).
KEPT_ROWS = 20_000
#: A campaign's default time limit a flight [s] (--flight-timeout; 0: none):
#: an hour of log at 500 flap samples a second replays in about ten minutes.
FLIGHT_TIMEOUT_S = 3600.0
#: Past its limit, how long a flight's own check may take before its local
#: worker is ended [s] (a read stuck where the replay cannot look at a clock).
FLIGHT_TIMEOUT_GRACE_S = 10.0


def _identity(path: str):
    """What makes two spellings of a path one file: its device and inode
    (``d.tlog``, ``./d.tlog``, a hard link and a symlink are one), else its
    resolved path."""
    try:
        st = os.stat(path)
    except OSError:
        return Path(path).resolve()
    return st.st_dev, st.st_ino


def expand(paths: list[str]) -> list[str]:
    """Log paths from files, folders (their logs and bag folders, sorted) and
    globs, in order; a file reached twice (another spelling, a hard link, a
    symlink) is one flight, kept under its first spelling. A path that
    exists is taken as it is, glob characters and all (``x[1].tlog``); only
    one that does not is a pattern."""
    out: list[str] = []
    for path in paths:
        pattern = glob.has_magic(path) and not os.path.lexists(path)
        matches = sorted(glob.glob(path)) if pattern else [path]
        if pattern and not matches:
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
    return [p for p in out if not ((key := _identity(p)) in seen or seen.add(key))]


def output_names(logs: list[str]) -> dict[str, str]:
    """A distinct name per log for its outputs: its stem; where that is
    another log's too, its stem and suffix (``demo_tlog``, ``demo_bin``),
    then as many of its folders before its stem as make it differ from every
    other log's (``x_demo``, ``a_x_demo``). Raises InputError where no name
    differs (``a_b/c.tlog`` and ``a/b_c.tlog``)."""
    def candidates(log: str) -> list[str]:
        path = Path(log).resolve()
        parts = [part for part in path.parent.parts if part != path.anchor]
        names = [path.stem]
        for part in reversed(parts):
            names.append(f"{part}_{names[-1]}")
        suffix = path.suffix.lstrip(".")
        with_suffix = [f"{path.stem}_{suffix}"] if suffix else []
        return [names[0], *with_suffix, *names[1:], *(f"{names[-1]}_{suffix}"
                                                      for _ in with_suffix)]
    options = {log: candidates(log) for log in logs}
    level = dict.fromkeys(logs, 0)
    while True:
        names = {log: options[log][level[log]] for log in logs}
        users: dict[str, list[str]] = {}
        for log, name in names.items():
            users.setdefault(name, []).append(log)
        clashes = [group for group in users.values() if len(group) > 1]
        if not clashes:
            return names
        for group in clashes:
            for log in group:
                if level[log] + 1 == len(options[log]):
                    raise InputError(f"{' and '.join(group)}: no output name tells these "
                                     "logs apart; rename one")
                level[log] += 1


def flight_outputs(folder: str | Path, name: str, bag: bool) -> dict[str, str]:
    """What a flight of a campaign writes into ``folder``: its CSV, plot and
    (``bag``) MCAP bag, by kind."""
    folder = Path(folder)
    outputs = {"csv": str(folder / f"{name}.csv"), "plot": str(folder / f"{name}.png")}
    if bag:
        outputs["bag"] = str(folder / f"{name}.mcap")
    return outputs


def check_outputs(logs: list[str], names: dict[str, str], out: str | None, bag: bool,
                  summary: str | None, config: str | None) -> None:
    """Before the first flight starts: no output of any flight, nor the
    summary, is another output, or an input (a log, a file inside a bag
    folder, the configuration) under any name (report's
    refuse_overwriting_inputs). Raises InputError."""
    planned = {f"--summary {summary}": summary} if summary else {}
    for log in logs if out else []:
        for kind, path in flight_outputs(out, names[log], bag).items():
            planned[f"the {kind} of {log}"] = path
    seen: dict[str, str] = {}
    for what, path in planned.items():
        where = os.path.realpath(path)
        if where in seen:
            raise InputError(f"{what}: {path} is also {seen[where]}")
        seen[where] = what
    from orni_aero.sources.bag import input_files
    refuse_overwriting_inputs(planned | {"--out": out},
                              [*(f for log in logs for f in input_files(log)), config])


def replay_one(log: str, config: str | None, overrides: list[str], node: str,
               out: str | None, name: str, bag: bool,
               flight_timeout_s: float = 0.0) -> dict:
    """One flight's summary row (in a worker): never raises. A flight still
    replaying ``flight_timeout_s`` after it started (0: no limit) is
    stopped, a row with exit 2."""
    import time

    from orni_aero.config import load_config
    from orni_aero.replay.driver import replay

    deadline = time.monotonic() + flight_timeout_s if flight_timeout_s > 0 else None
    row = dict.fromkeys(SUMMARY_COLUMNS, "")
    row["log"], row["output_name"] = log, name
    try:
        cfg = load_config(config, overrides, node)
        outputs = flight_outputs(out, name, bag) if out else {}
        result = replay(log, cfg, csv_path=outputs.get("csv"), bag=outputs.get("bag"),
                        keep_rows=KEPT_ROWS, deadline=deadline)
        summary = result.summary
        if out and summary["estimates"]:
            from orni_aero.design.plots import plot_replay
            plot_replay(result, outputs["plot"], f"Replay of {Path(log).name}",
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


class Stopped(KeyboardInterrupt):
    """A campaign told to stop by a signal (SIGINT: Ctrl-C, SIGTERM, SIGHUP)."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


#: The signals that stop a campaign: its rows so far are kept.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


@contextlib.contextmanager
def stopping_on_signals():
    """Within the block SIGINT, SIGTERM and SIGHUP raise :class:`Stopped` in
    the main thread, once (one more while stopping is ignored: the summary
    of the rows done is still written), also where SIGINT came ignored (a
    shell's background job); the handlers before are restored after."""
    stopping = []

    def handler(signum, frame):
        if not stopping:
            stopping.append(signum)
            raise Stopped(signum)
    previous = {s: signal.signal(s, handler) for s in STOP_SIGNALS}
    try:
        yield
    finally:
        for s, before in previous.items():
            signal.signal(s, before)


def _worker_start() -> None:
    """In each worker: the main process decides when to stop (it ends the
    workers: Ctrl-C at a terminal reaches them too, and is ignored); a
    worker told to end ends at once, whatever it inherited."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGHUP, signal.SIG_DFL)


def _worker_main(conn) -> None:
    """A worker process: replay_one for each flight it is sent, its row sent
    back, until it is sent None."""
    _worker_start()
    while True:
        try:
            task = conn.recv()
        except EOFError:
            return
        if task is None:
            return
        conn.send(replay_one(*task))


def partial_files(out: str | None, name: str, bag: bool) -> list[str]:
    """The temporary files (report.OutputFile's ``.NAME.csv.XXXX.part.csv``)
    that a flight's outputs in ``out`` may have left where its writer was
    killed."""
    if not out:
        return []
    found = []
    for path in flight_outputs(out, name, bag).values():
        where = Path(path)
        found += glob.glob(os.path.join(glob.escape(str(where.parent)),
                                        glob.escape(f".{where.name}.") + "*.part*"))
    return found


def remove_partial_files(out: str | None, name: str, bag: bool) -> None:
    for path in partial_files(out, name, bag):
        with contextlib.suppress(OSError):
            os.unlink(path)


class FlightWorker:
    """One worker process of a local campaign and the flight it replays: the
    main process knows which flight a worker that dies (the out-of-memory
    killer's SIGKILL) or overruns its time was replaying, so that flight
    alone is a row and the others go on (a ProcessPoolExecutor breaks whole,
    and cannot say which)."""

    def __init__(self, context):
        self.conn, child = context.Pipe()
        self.process = context.Process(target=_worker_main, args=(child,), daemon=True)
        self.process.start()
        child.close()
        self.log: str | None = None
        self.started = 0.0

    def give(self, log: str, task: tuple) -> None:
        self.log, self.started = log, time.monotonic()
        self.conn.send(task)

    def end(self, kill: bool = False) -> None:
        if self.process.is_alive():
            if kill:
                self.process.kill()
            else:
                self.process.terminate()
        self.process.join(timeout=5.0)
        self.conn.close()


def _killed_row(log: str, name: str, why: str, status: int = 3) -> dict:
    row = dict.fromkeys(SUMMARY_COLUMNS, "")
    row.update(log=log, output_name=name, exit_status=status, error=why)
    return row


def run_campaign(logs: list[str], config: str | None, overrides: list[str], node: str,
                 jobs: int, out: str | None, bag: bool, on_row=None,
                 names: dict[str, str] | None = None,
                 flight_timeout_s: float = 0.0) -> tuple[list[dict], int]:
    """Every log's row, in the order of ``logs`` (``on_row(row)`` as each
    completes), and the signal that interrupted the campaign (0 if none;
    SIGINT for Ctrl-C, SIGTERM, SIGHUP: the rows done so far). A flight
    whose worker is killed is a row (exit 3), one past ``flight_timeout_s``
    a row (exit 2), and the others go on on a new worker; no temporary file
    of an unfinished flight is left in ``out``."""
    from multiprocessing.connection import wait as wait_for

    names = names or output_names(logs)
    context = multiprocessing.get_context()
    queue = list(reversed(logs))
    rows: dict[str, dict] = {}
    workers: list[FlightWorker] = []
    interrupted = 0

    def finish(worker: FlightWorker, row: dict) -> None:
        rows[worker.log] = row
        worker.log = None
        if on_row is not None:
            on_row(row)

    def lose(worker: FlightWorker, why: str, status: int = 3) -> None:
        log = worker.log
        worker.end(kill=True)
        workers.remove(worker)
        remove_partial_files(out, names[log], bag)
        finish(worker, _killed_row(log, names[log], why, status))

    try:
        while queue or any(w.log for w in workers):
            while queue and (len(workers) < jobs or any(w.log is None for w in workers)):
                idle = next((w for w in workers if w.log is None), None)
                if idle is None:
                    idle = FlightWorker(context)
                    workers.append(idle)
                log = queue.pop()
                idle.give(log, (log, config, overrides, node, out, names[log], bag,
                                flight_timeout_s))
            busy = [w for w in workers if w.log is not None]
            timeout = None
            if flight_timeout_s > 0:
                # The worker's own deadline comes first; this one is for a
                # flight stuck where the replay cannot look at the clock.
                grace = flight_timeout_s + FLIGHT_TIMEOUT_GRACE_S
                timeout = max(0.0, min(w.started + grace for w in busy) - time.monotonic())
            ready = wait_for([w.conn for w in busy] + [w.process.sentinel for w in busy],
                             timeout)
            for worker in busy:
                if worker.conn in ready:
                    try:
                        finish(worker, worker.conn.recv())
                        continue
                    except (EOFError, OSError):
                        pass  # it died as it answered: below
                if worker.conn in ready or worker.process.sentinel in ready:
                    worker.process.join(timeout=5.0)
                    code = worker.process.exitcode
                    how = (f"signal {-code} ({signal.Signals(-code).name})"
                           if code is not None and code < 0 else f"exit {code}")
                    lose(worker, f"its worker was killed ({how}): the flight is lost, "
                         "the campaign went on (out of memory?)")
                elif flight_timeout_s > 0 and time.monotonic() > worker.started + \
                        flight_timeout_s + FLIGHT_TIMEOUT_GRACE_S:
                    lose(worker, f"stopped at its time limit (--flight-timeout "
                         f"{flight_timeout_s:g} s); its worker ended", status=2)
    except KeyboardInterrupt as exc:
        interrupted = exc.signum if isinstance(exc, Stopped) else signal.SIGINT
    finally:
        for worker in workers:
            if worker.log is None and not interrupted:
                with contextlib.suppress(OSError):
                    worker.conn.send(None)
            worker.end(kill=bool(interrupted or worker.log))
            if worker.log is not None:
                remove_partial_files(out, names[worker.log], bag)
    return [rows[log] for log in logs if log in rows], int(interrupted)


def jobs_default() -> int:
    return max(1, (os.cpu_count() or 1))
