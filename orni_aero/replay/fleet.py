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
with the client's absolute paths, so they must mean the same files on
every worker: shared storage. Before the first flight, a task on every
worker compares each input with the client's (its size and a hash of its
first bytes) and creates ``--out``; a worker that cannot, or sees another
file, is refused by name (exit 2), and so is a worker of another version of
this package (or of its configuration schema).
"""

from __future__ import annotations

import contextlib
import importlib.util
import logging
import os
import signal
import sys
import threading
from pathlib import Path

from orni_aero.errors import InputError

#: How long to wait for a scheduler to answer (its TCP connection and Dask's
#: handshake both; --connect-timeout), and for a LocalCluster's workers to
#: start [s].
CONNECT_TIMEOUT_S = 30.0
#: How long a command waits for a first worker to join the scheduler [s]
#: (--worker-timeout).
WORKER_TIMEOUT_S = 60.0
#: A task's retries where its worker died (Dask reruns it elsewhere); a log
#: that kills its worker this many times and once more is a failed row.
RETRIES = 1
#: The sweep's points a task evaluates (a chunk, not a model cycle a task).
SWEEP_CHUNK = 25
#: The bytes of each input a worker hashes to show it sees the client's file.
HASHED_BYTES = 1 << 16
#: What --scheduler takes, for an error to name.
SCHEDULER_FORMS = ("tcp://HOST:PORT, tls://HOST:PORT, HOST:PORT (a running scheduler) or "
                   "local:N (a LocalCluster of N worker processes, N from 1 to 256)")


def parse_scheduler(text: str) -> tuple[str, int]:
    """(address, 0) of a running scheduler, or ("local", N): InputError
    (exit 2) naming the forms for anything else (``foo``, a missing port,
    ``inproc://``)."""
    if text.startswith("local:"):
        workers = text[6:]
        if workers.isdigit() and 1 <= int(workers) <= 256:
            return "local", int(workers)
        raise InputError(f"--scheduler {text}: expected local:N, N from 1 to 256")
    scheme, sep, rest = text.partition("://")
    if not sep:
        scheme, rest = "tcp", text
    host, colon, port = rest.rpartition(":")
    host = host.strip("[]")
    if scheme not in ("tcp", "tls") or not colon or not host or "/" in host \
            or not port.isdigit() or not 0 < int(port) < 65536:
        raise InputError(f"--scheduler {text}: not a scheduler address; expected "
                         f"{SCHEDULER_FORMS}")
    return f"{scheme}://{rest}", 0


def _quiet_dask_logs() -> None:
    """Dask's own log lines (a lost connection's tracebacks, reconnection
    attempts) are not this command's output: what went wrong is said once,
    by the command. Its event loop's too (asyncio: a task's exception never
    retrieved, as a LocalCluster interrupted in its start is torn down)."""
    families = ("distributed", "tornado", "bokeh", "asyncio")
    # Dask's configuration gives some of its loggers levels of their own
    # (distributed.client: warning): each one set, not the family's only.
    for name in [*families, *logging.root.manager.loggerDict]:
        if name.split(".")[0] in families:
            logging.getLogger(name).setLevel(logging.CRITICAL + 1)


def probe_scheduler(address: str, timeout: float) -> None:
    """Refuse (InputError) an address where no Dask scheduler answers within
    ``timeout``: a host that does not resolve, a port that refuses, and a
    server that accepts but does not speak Dask (an HTTP server, a port that
    never answers: Client's own timeout does not cover the handshake)."""
    import asyncio
    import socket

    _, _, rest = address.partition("://")
    host, _, port = rest.rpartition(":")
    host = host.strip("[]")
    try:
        socket.getaddrinfo(host, int(port), type=socket.SOCK_STREAM)
    except (OSError, UnicodeError) as exc:
        raise InputError(f"--scheduler {address}: cannot resolve the host {host!r}: "
                         f"{getattr(exc, 'strerror', None) or exc}") from None
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except ConnectionRefusedError:
        raise InputError(f"--scheduler {address}: connection refused (no scheduler listens "
                         "there)") from None
    except OSError as exc:
        raise InputError(f"--scheduler {address}: cannot connect: "
                         f"{exc.strerror or exc}") from None

    async def identity():
        from distributed.comm import connect
        comm = await connect(address, timeout=timeout)
        try:
            await comm.write({"op": "identity"})
            return await comm.read()
        finally:
            await comm.close()

    try:
        answer = asyncio.run(asyncio.wait_for(identity(), timeout))
    except TimeoutError:
        answer = None
    except Exception as exc:  # noqa: BLE001 - whatever a non-Dask peer makes Dask raise
        answer = exc
    if not (isinstance(answer, dict) and answer.get("type") == "Scheduler"):
        why = (f"no answer within {timeout:g} s" if answer is None else
               f"{type(answer).__name__}" if isinstance(answer, Exception) else "another reply")
        raise InputError(f"--scheduler {address}: not a Dask scheduler ({why}): is it "
                         "the scheduler's port (8786 by default, not its dashboard's)?")


def client_identity() -> dict:
    """What a worker must share with the client: the package's version and
    its configuration schema (keys, defaults, ranges), by a fingerprint."""
    import hashlib

    import orni_aero
    from orni_aero.config.schema import SCHEMA
    schema = hashlib.sha256(repr(sorted((name, repr(key)) for name, key in
                                        _flat_schema(SCHEMA))).encode()).hexdigest()[:12]
    return {"version": orni_aero.__version__, "schema": schema}


def _flat_schema(schema, prefix: str = ""):
    for name, value in schema.items():
        if isinstance(value, dict):
            yield from _flat_schema(value, f"{prefix}{name}.")
        else:
            yield f"{prefix}{name}", value


@contextlib.contextmanager
def _signals_held():
    """Within the block, SIGINT, SIGTERM and SIGHUP are held: the list it
    gives gets the first, and the caller gives it to the handlers from
    before once the block is done (a second one is taken at once). A
    LocalCluster interrupted in its start leaves processes half started,
    which print tracebacks of their own (a spawned worker whose semaphore its
    parent unlinked, a nanny that failed to start): started whole, it closes
    cleanly. Outside the main thread (no signal handlers there) nothing is
    held."""
    from orni_aero.replay.campaign import STOP_SIGNALS  # a campaign's, the same three
    held: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield held
        return
    previous = {s: signal.getsignal(s) for s in STOP_SIGNALS}

    def hold(signum, frame):
        if held:  # a second one: taken now, by the handler from before
            for s, before in previous.items():
                signal.signal(s, before)
            signal.raise_signal(signum)
            return
        held.append(signum)
    for s in STOP_SIGNALS:
        signal.signal(s, hold)
    try:
        yield held
    finally:
        for s, before in previous.items():
            signal.signal(s, before)


def _start_local_cluster(local_cluster, workers: int):
    """A LocalCluster of ``workers`` processes. Interrupted in its start (a
    second Ctrl-C), the cluster is no attribute of anyone's yet, but Dask's
    atexit hook would close it and print the AssertionError of a worker still
    starting: it is closed here, quietly, and taken off that hook's list."""
    from distributed.deploy.spec import SpecCluster
    before = set(SpecCluster._instances)
    try:
        return local_cluster(n_workers=workers, threads_per_worker=1, processes=True,
                             dashboard_address=":0", silence_logs=logging.CRITICAL + 1)
    except BaseException:
        for cluster in set(SpecCluster._instances) - before:
            SpecCluster._instances.discard(cluster)  # first: a further Ctrl-C
            with contextlib.suppress(Exception):
                cluster.close(timeout=10)
        raise


class Fleet:
    """A Dask client on ``scheduler`` (an address, or ``local:N``), used as a
    context: the LocalCluster it started, if any, is closed after. Before it
    is used: the scheduler answered (within ``connect_timeout``), a worker
    has joined (within ``worker_timeout``), and every worker runs this
    package's version and schema."""

    def __init__(self, scheduler: str, worker_timeout: float = WORKER_TIMEOUT_S,
                 connect_timeout: float = CONNECT_TIMEOUT_S):
        address, local_workers = parse_scheduler(scheduler)
        try:
            import dask
            from distributed import Client, LocalCluster
        except ImportError:
            raise InputError("--scheduler: needs dask and distributed (pip install dask "
                             "distributed)") from None
        _quiet_dask_logs()
        self.scheduler = scheduler
        self.cluster = None
        self.client = None
        if local_workers:
            # A task whose worker dies is rerun RETRIES times, then it is
            # "killed its worker" (the scheduler's allowed-failures); a
            # worker holds only the task it runs, so that one dying takes no
            # queued flight with it.
            dask.config.set({"distributed.scheduler.allowed-failures": RETRIES,
                             "distributed.scheduler.worker-saturation": 1.0})
            with _signals_held() as held:
                self.cluster = _start_local_cluster(LocalCluster, local_workers)
            if held:  # Ctrl-C (or SIGTERM, SIGHUP) while it started: now taken
                self._close_cluster()
                signal.raise_signal(held[0])
            address = self.cluster.scheduler_address
        else:
            probe_scheduler(address, connect_timeout)
        try:
            self.client = Client(address, timeout=connect_timeout)
        except (OSError, TimeoutError) as exc:
            self._close_cluster()
            raise InputError(f"--scheduler {scheduler}: cannot connect: {exc}") from None
        except BaseException:
            self.close()
            raise
        try:
            self._check_workers(worker_timeout)
        except BaseException:
            self.close()
            raise

    def _check_workers(self, worker_timeout: float) -> None:
        try:
            self.client.wait_for_workers(1, timeout=worker_timeout)
        except TimeoutError:
            raise InputError(f"--scheduler {self.scheduler}: no Dask worker joined within "
                             f"{worker_timeout:g} s (--worker-timeout): start one with "
                             f"'dask worker {self.client.scheduler.address}'") from None
        mine = client_identity()
        answers = self.client.run(client_identity, on_error="return")
        for worker, answer in sorted(answers.items()):
            if isinstance(answer, BaseException):
                raise InputError(f"--scheduler: worker {worker} cannot run orni_aero "
                                 f"({type(answer).__name__}: {answer}): install this "
                                 f"package (orni_aero {mine['version']}) beside it")
            if answer != mine:
                raise InputError(f"--scheduler: worker {worker} runs orni_aero "
                                 f"{answer['version']} (schema {answer['schema']}), this "
                                 f"command {mine['version']} (schema {mine['schema']}): "
                                 "every worker must run the client's version")

    def _close_cluster(self) -> None:
        if self.cluster is not None:
            with contextlib.suppress(Exception):
                self.cluster.close()
            self.cluster = None

    def close(self) -> None:
        try:
            if self.client is not None:
                with contextlib.suppress(Exception):
                    self.client.close()
        finally:
            self._close_cluster()

    def __enter__(self) -> Fleet:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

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
        """Every worker sees every input as the client does (the same size
        and first bytes: the same file, not another of its name) and can
        create ``out``: else InputError naming the worker and the file."""
        seen = {path: file_fingerprint(path) for path in paths}
        answers = self.client.run(_storage_problem, seen, out)
        for worker, problem in sorted(answers.items()):
            if problem:
                raise InputError(f"--scheduler: worker {worker} {problem}: the paths must "
                                 "mean the same files on every worker as here (shared "
                                 "storage)")


def file_fingerprint(path: str) -> tuple[int, str] | None:
    """(size, SHA-256 of the first HASHED_BYTES) of a file; a folder's (a
    bag): its metadata.yaml's. None where it cannot be read."""
    import hashlib
    target = Path(path) / "metadata.yaml" if os.path.isdir(path) else Path(path)
    try:
        with open(target, "rb") as f:
            head = f.read(HASHED_BYTES)
        return os.path.getsize(target), hashlib.sha256(head).hexdigest()
    except OSError:
        return None


def _storage_problem(seen: dict[str, tuple[int, str] | None], out: str | None) -> str | None:
    """On a worker: what it does not see of the client's files as the client
    does, or cannot create, else None."""
    for path, fingerprint in seen.items():
        if not os.path.exists(path):
            return f"cannot see {path}"
        if file_fingerprint(path) != fingerprint:
            return f"sees another {path} (its size or first bytes differ from the client's)"
    if out:
        try:
            Path(out).mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            return f"cannot create {out}: {exc.strerror or exc}"
    return None


def run_campaign_on(fleet: Fleet, logs: list[str], config: str | None, overrides: list[str],
                    node: str, out: str | None, bag: bool, names: dict[str, str],
                    on_row=None, flight_timeout_s: float = 0.0) -> tuple[list[dict], int]:
    """The local campaign's rows (``campaign.replay_one``), in the order of
    ``logs``, from the fleet's workers; and the signal that interrupted it
    (0 if none). The workers are given absolute paths (a relative one would
    be read against each worker's working folder). A flight whose worker
    died is rerun elsewhere, and once more alone at the end (a flight queued
    on a dying worker is no culprit); one that killed its workers then is a
    row with the reason. A scheduler lost mid-way ends the campaign with
    InputError and the rows so far (``.rows``). Each flight writes into a
    staging folder in ``out`` and moves its files into place at its end,
    unless the campaign has stopped (:class:`Staging`): nothing appears in
    ``out`` after the command has ended, or is listed as removed."""
    from distributed import as_completed

    from orni_aero.replay.campaign import SUMMARY_COLUMNS, Stopped

    client = fleet.client
    staging = Staging(out) if out else None
    absolute = {log: os.path.abspath(log) for log in logs}
    config = os.path.abspath(config) if config else None

    def submit(log: str, attempt: int):
        return client.submit(replay_staged, absolute[log], config, overrides, node,
                             staging.folder if staging else None, names[log], bag,
                             flight_timeout_s, key=f"replay-{attempt}-{names[log]}", pure=False,
                             retries=RETRIES)

    rows: dict[str, dict] = {}
    interrupted = 0
    futures = {submit(log, 0): log for log in logs}
    suspects: list[str] = []

    def take(future, log, last_try: bool) -> None:
        try:
            row = future.result()
        except Exception as exc:  # noqa: BLE001 - Dask's KilledWorker, a lost worker
            if _scheduler_lost(client, exc):
                raise
            if not last_try:
                suspects.append(log)
                return
            row = dict.fromkeys(SUMMARY_COLUMNS, "")
            row.update(exit_status=3, error="the flight ended its worker, alone on it too: "
                       f"{type(exc).__name__}")
        row.update(log=log, output_name=names[log])  # as the user named it
        rows[log] = row
        if on_row is not None:
            on_row(row)

    try:
        try:
            for future in as_completed(futures):
                take(future, futures[future], last_try=False)
                # Its row is here: released, so that a worker dying later
                # does not compute it again (beside a suspect, taking its
                # deaths).
                future.release()
            for log in suspects:  # alone, one at a time: the culprit ends its worker again
                take(submit(log, 1), log, last_try=True)
        except Exception as exc:  # noqa: BLE001 - the scheduler went
            if not _scheduler_lost(client, exc):
                raise
            if staging is not None:
                staging.stop(names[log] for log in logs if log not in rows)
            error = InputError(f"--scheduler: the scheduler was lost; {len(rows)} of "
                               f"{len(logs)} flights done" + (staging.said() if staging
                                                              else ""))
            error.rows = [rows[lg] for lg in logs if lg in rows]
            raise error from None
    except KeyboardInterrupt as exc:
        interrupted = exc.signum if isinstance(exc, Stopped) else signal.SIGINT
        with contextlib.suppress(Exception):
            client.cancel(list(futures), force=True)
        if staging is not None:
            staging.stop(names[log] for log in logs if log not in rows)
            for line in staging.removed:
                print(f"orni-aero: {line}", file=sys.stderr)
    if staging is not None and not interrupted:
        staging.close()
    return [rows[log] for log in logs if log in rows], int(interrupted)


class Staging:
    """Where a campaign's flights on Dask write: a folder of its own in
    ``out`` (``.orni-aero-staging-ID``, made by the client), each flight's
    files moved from it into ``out`` at the flight's end by
    :func:`replay_staged`, which looks for the folder before and after the
    move. The client, stopping, removes the folder (a flight's files still
    there go with it, and no flight starts again), then each unfinished
    flight's output that a worker moved into place since the campaign began
    (one that looked just before): nothing is written after the command
    ends, and what was removed is said (``removed``)."""

    def __init__(self, out: str):
        import uuid
        self.out = os.path.abspath(out)
        self.folder = os.path.join(self.out, f".orni-aero-staging-{uuid.uuid4().hex[:12]}")
        self.before = {entry.name: _file_state(entry.path) for entry in os.scandir(self.out)}
        os.mkdir(self.folder)
        self.removed: list[str] = []

    def stop(self, unfinished) -> None:
        from orni_aero.replay.campaign import flight_outputs
        self.close()
        for name in unfinished:
            for path in flight_outputs(self.out, name, bag=True).values():
                state = _file_state(path)
                if state is not None and state != self.before.get(os.path.basename(path)):
                    with contextlib.suppress(OSError):
                        os.unlink(path)
                        self.removed.append(f"removed {path}: written by a worker after "
                                            "the campaign stopped")

    def said(self) -> str:
        return "".join(f"; {line}" for line in self.removed)

    def close(self) -> None:
        import shutil
        shutil.rmtree(self.folder, ignore_errors=True)


def _file_state(path: str):
    try:
        st = os.stat(path)
    except OSError:
        return None
    return st.st_ino, st.st_mtime_ns, st.st_size


def replay_staged(log: str, config: str | None, overrides: list[str], node: str,
                  folder: str | None, name: str, bag: bool,
                  flight_timeout_s: float) -> dict:
    """On a worker: ``campaign.replay_one`` writing into the staging
    ``folder``, its files then moved into the folder above it while the
    staging folder is there (the campaign going on); after the move, a
    folder gone means the campaign stopped meanwhile, and the files moved
    are removed."""
    from orni_aero.replay.campaign import SUMMARY_COLUMNS, flight_outputs, replay_one

    if folder is None:
        return replay_one(log, config, overrides, node, None, name, bag, flight_timeout_s)
    if not os.path.isdir(folder):
        row = dict.fromkeys(SUMMARY_COLUMNS, "")
        row.update(log=log, output_name=name, exit_status=2,
                   error="not replayed: the campaign had stopped")
        return row
    row = replay_one(log, config, overrides, node, folder, name, bag, flight_timeout_s)
    staged = [p for p in flight_outputs(folder, name, bag).values() if os.path.exists(p)]
    moved = []
    for path in staged:
        there = os.path.join(os.path.dirname(folder), os.path.basename(path))
        try:
            os.replace(path, there)
        except FileNotFoundError:  # the folder went: the campaign stopped
            break
        moved.append(there)
    if not os.path.isdir(folder):  # stopped meanwhile: nothing is left behind
        for path in moved:
            with contextlib.suppress(OSError):
                os.unlink(path)
    return row


def _scheduler_lost(client, exc: BaseException) -> bool:
    """Whether a flight failed because the scheduler is gone: its future
    cancelled (this command cancels none while it runs; Dask cancels every
    one when the connection is lost), or the client no longer running."""
    from concurrent.futures import CancelledError
    return isinstance(exc, CancelledError) or client.status != "running"


def _gather(fleet: Fleet, futures: list, what: str) -> list:
    """The results of ``futures``, in their order; a lost scheduler is
    InputError saying how many of ``what`` finished (no Dask traceback)."""
    from distributed import as_completed
    done = 0
    try:
        for _ in as_completed(futures):
            done += 1
        return fleet.client.gather(futures)
    except Exception as exc:  # noqa: BLE001 - the scheduler went
        if not _scheduler_lost(fleet.client, exc):
            raise
        raise InputError(f"--scheduler: the scheduler was lost; {done} of {len(futures)} "
                         f"{what} finished, none kept") from None


def optimize_on(fleet: Fleet, cfg):
    """``design.optimizer.optimize(cfg)`` with its starts (the initial point,
    the multi-start's and the feasibility scan's: one SLSQP run a task) on
    the fleet: the same result to the last bit."""
    from orni_aero.design.optimizer import optimize

    def map_starts(function, cfgs, starts):
        return _gather(fleet, fleet.client.map(function, cfgs, starts, pure=False),
                       "optimizer starts")

    return optimize(cfg, map_starts)


def sweep_on(fleet: Fleet, cfg, key: str, values):
    """``design.sweep.sweep(cfg, key, values)`` with the values mapped in
    chunks of SWEEP_CHUNK over the fleet: the same result to the last bit
    (every point is the same computation, wherever it runs)."""
    import numpy as np

    from orni_aero.design.sweep import SweepResult, sweep

    values = np.asarray(values)  # an integer key's values stay integers
    chunks = [values[i:i + SWEEP_CHUNK] for i in range(0, values.size, SWEEP_CHUNK)]
    parts = _gather(fleet, fleet.client.map(sweep, [cfg] * len(chunks), [key] * len(chunks),
                                            chunks, pure=False),
                    f"chunks of the sweep (of {SWEEP_CHUNK} points)")
    return SweepResult(key=key, values=values, columns={
        name: np.concatenate([part.columns[name] for part in parts])
        for name in parts[0].columns})
