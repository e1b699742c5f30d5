# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Campaigns and design studies beyond one machine, on Dask's distributed
scheduler (``--scheduler tcp://host:8786``, or ``local:N`` for a
LocalCluster of N worker processes). The work is the local campaign's own
(``campaign.replay_one``: one row per flight, a failing log a row) and the
sweep's own (``design.sweep.sweep`` over chunks of the values) and the
optimizer's (``design.optimizer.run_start``, a start a task), so the rows
and results are the local run's; only where they run differs.

Dask is imported here and only here, and only when a command asks for a
scheduler: a flight computer never loads it (docs/fleet.md).

Where files live: each worker reads the logs and writes ``--out`` itself,
with the paths as given (a relative one against the worker's working
folder), so they must mean the same files on every worker: shared storage.
Before the first flight, a task on every worker stats the inputs and
creates ``--out``; a worker that cannot is refused by name (exit 2).
"""

from __future__ import annotations

import importlib.util
import logging
import os
import signal
import sys
from pathlib import Path

from orni_aero.errors import InputError

#: How long to wait for a scheduler to answer, and for a LocalCluster's
#: workers to start [s].
CONNECT_TIMEOUT_S = 30.0
#: A task's retries where its worker died (Dask reruns it elsewhere); a log
#: that kills its worker this many times and once more is a failed row.
RETRIES = 1
#: The sweep's points a task evaluates (a chunk, not a model cycle a task).
SWEEP_CHUNK = 25


class Fleet:
    """A Dask client on ``scheduler`` (an address, or ``local:N``), used as a
    context: the LocalCluster it started, if any, is closed after."""

    def __init__(self, scheduler: str):
        try:
            import dask
            from distributed import Client, LocalCluster
        except ImportError:
            raise InputError("--scheduler: needs dask and distributed (pip install dask "
                             "distributed)") from None
        self.cluster = None
        if scheduler.startswith("local:"):
            try:
                workers = int(scheduler[6:])
            except ValueError:
                workers = 0
            if not 1 <= workers <= 256:
                raise InputError(f"--scheduler {scheduler}: expected local:N, N from 1 to 256")
            # A task whose worker dies is rerun RETRIES times, then it is
            # "killed its worker" (the scheduler's allowed-failures).
            dask.config.set({"distributed.scheduler.allowed-failures": RETRIES})
            self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                        processes=True, dashboard_address=":0",
                                        silence_logs=logging.ERROR)
            address = self.cluster.scheduler_address
        else:
            address = scheduler
        try:
            self.client = Client(address, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError) as exc:
            if self.cluster is not None:
                self.cluster.close()
            raise InputError(f"--scheduler {scheduler}: cannot connect: {exc}") from None

    def __enter__(self) -> Fleet:
        return self

    def __exit__(self, *exc) -> None:
        try:
            self.client.close()
        finally:
            if self.cluster is not None:
                self.cluster.close()

    @property
    def dashboard(self) -> str | None:
        """The dashboard's address (None: bokeh is not installed)."""
        if importlib.util.find_spec("bokeh") is None:  # the dashboard needs it
            return None
        return self.client.dashboard_link

    def announce(self, scheduler: str) -> list[str]:
        """Say on stderr how many workers there are and where the dashboard
        is; the workers."""
        workers = self.workers()
        print(f"orni-aero: {len(workers)} Dask workers at {scheduler}; dashboard: "
              f"{self.dashboard or 'none (it needs bokeh)'}", file=sys.stderr)
        return workers

    def workers(self) -> list[str]:
        return sorted(self.client.scheduler_info(n_workers=-1)["workers"])

    def check_storage(self, paths: list[str], out: str | None) -> None:
        """Every worker sees every input and can create ``out``: else
        InputError naming the worker and what it cannot see."""
        answers = self.client.run(_storage_problem, paths, out)
        for worker, problem in sorted(answers.items()):
            if problem:
                raise InputError(f"--scheduler: worker {worker} {problem}: the paths must "
                                 "be the same on every worker (shared storage; absolute "
                                 "paths)")


def _storage_problem(paths: list[str], out: str | None) -> str | None:
    """On a worker: what it cannot see of ``paths`` or cannot create, else None."""
    for path in paths:
        if not os.path.exists(path):
            return f"cannot see {path} (from {os.getcwd()})"
    if out:
        try:
            Path(out).mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            return f"cannot create {out}: {exc.strerror or exc}"
    return None


def run_campaign_on(fleet: Fleet, logs: list[str], config: str | None, overrides: list[str],
                    node: str, out: str | None, bag: bool, names: dict[str, str],
                    on_row=None) -> tuple[list[dict], int]:
    """The local campaign's rows (``campaign.replay_one``), in the order of
    ``logs``, from the fleet's workers; and the signal that interrupted it
    (0 if none). A flight whose worker died is rerun elsewhere; one that
    killed its workers is a row with the reason. A scheduler lost mid-way
    ends the campaign with InputError and the rows so far (``.rows``)."""
    from distributed import as_completed

    from orni_aero.replay.campaign import SUMMARY_COLUMNS, Stopped, replay_one

    client = fleet.client
    futures = {client.submit(replay_one, log, config, overrides, node, out, names[log], bag,
                             key=f"replay-{i}-{names[log]}", pure=False, retries=RETRIES): log
               for i, log in enumerate(logs)}
    rows: dict[str, dict] = {}
    interrupted = 0
    try:
        for future in as_completed(futures):
            log = futures[future]
            try:
                row = future.result()
            except Exception as exc:  # noqa: BLE001 - Dask's KilledWorker, a lost worker
                if _scheduler_lost(client, exc):
                    error = InputError(f"--scheduler: the scheduler was lost ({exc}); "
                                       f"{len(rows)} of {len(logs)} flights done")
                    error.rows = [rows[lg] for lg in logs if lg in rows]
                    raise error from None
                row = dict.fromkeys(SUMMARY_COLUMNS, "")
                row.update(log=log, output_name=names[log], exit_status=3,
                           error=f"the flight ended its worker: {type(exc).__name__}: {exc}")
            rows[log] = row
            if on_row is not None:
                on_row(row)
    except KeyboardInterrupt as exc:
        interrupted = exc.signum if isinstance(exc, Stopped) else signal.SIGINT
        client.cancel([f for f in futures if not f.done()])
    return [rows[log] for log in logs if log in rows], int(interrupted)


def _scheduler_lost(client, exc: BaseException) -> bool:
    """Whether a flight failed because the scheduler is gone: its future
    cancelled (this command cancels none while it runs; Dask cancels every
    one when the connection is lost), or the client no longer running."""
    from concurrent.futures import CancelledError
    return isinstance(exc, CancelledError) or client.status != "running"


def optimize_on(fleet: Fleet, cfg):
    """``design.optimizer.optimize(cfg)`` with its starts (the initial point,
    the multi-start's and the feasibility scan's: one SLSQP run a task) on
    the fleet: the same result to the last bit."""
    from orni_aero.design.optimizer import optimize

    def map_starts(function, cfgs, starts):
        return fleet.client.gather(fleet.client.map(function, cfgs, starts, pure=False))

    return optimize(cfg, map_starts)


def sweep_on(fleet: Fleet, cfg, key: str, values):
    """``design.sweep.sweep(cfg, key, values)`` with the values mapped in
    chunks of SWEEP_CHUNK over the fleet: the same result to the last bit
    (every point is the same computation, wherever it runs)."""
    import numpy as np

    from orni_aero.design.sweep import SweepResult, sweep

    values = np.asarray(values)  # an integer key's values stay integers
    chunks = [values[i:i + SWEEP_CHUNK] for i in range(0, values.size, SWEEP_CHUNK)]
    parts = fleet.client.gather(fleet.client.map(sweep, [cfg] * len(chunks),
                                                 [key] * len(chunks), chunks, pure=False))
    return SweepResult(key=key, values=values, columns={
        name: np.concatenate([part.columns[name] for part in parts])
        for name in parts[0].columns})
