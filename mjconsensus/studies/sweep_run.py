"""Running a sweep on Dask, into a Parquet table that survives failures (docs/sweeps.md).

The cases go to a ``dask.distributed`` cluster: a ``LocalCluster`` with one single-threaded
worker process per core by default, or any cluster by its scheduler's address. Each task
carries plain data (the base scenario's text and the case's field values) and builds the
scenario on the worker (:func:`run_case`); nothing MuJoCo is pickled. A worker keeps its
compiled worlds between cases (one per number of arms) and writes each case's parameters into
them, so a case costs its simulation.

The table (:class:`ResultsFile`) has one row per case. Each finished case is written at once
to its own small Parquet file in ``<out>.parts/`` (a temporary name, then renamed), and every
``compact_every_s`` seconds and at the end the parts are merged with what ``<out>`` held into
a new ``<out>`` (written under a temporary name and renamed into place) and removed. A sweep
killed at any moment thus keeps every finished case (in ``<out>`` or its parts) and leaves
``<out>`` readable; ``--resume`` merges both and runs only the cases in neither. A worker
process that dies mid-case loses no case: the scheduler gives the case to another worker (up
to :data:`ALLOWED_FAILURES` deaths; then it is an ``error`` row), and rows are keyed by case
id, so every case appears exactly once. Rows are sorted by case number: the same sweep file
gives the same table on any number of workers, up to the timing and worker columns.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import logging
import math
import numbers
import os
import re
import signal
import threading
import time
import tomllib
import warnings
from collections import OrderedDict
from collections.abc import Callable, Collection, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from mjconsensus._util.args import expect, expect_path
from mjconsensus._util.files import atomic_output, check_not_inputs, temporary_name_pattern
from mjconsensus._util.signals import (
    ABANDONED,
    StopNow,
    ThreadCall,
    bounded_call,
    shielded,
    stop_pending,
    stop_requests,
)
from mjconsensus.studies.sweep import Case, Sweep, canonical, case_scenario, package_version

__all__ = [
    "run_sweep",
    "run_case",
    "case_task",
    "SweepOutcome",
    "ClusterLost",
    "WriteFailed",
    "write_reason",
    "local_workers",
    "ResultsFile",
    "result_schema",
    "read_results",
    "TIMING_COLUMNS",
    "METRICS",
    "ALLOWED_FAILURES",
    "METADATA_KEY",
]

ALLOWED_FAILURES = 3  # worker deaths a case may cause before it is an error row (Dask's default)
METADATA_KEY = b"mjconsensus.sweep"
# From the run summary, null where a run has none.
METRICS = (
    "time_reached",
    "spread",
    "spread_q_link",
    "time_to_agreement_s",
    "peak_torque",
    "final_estimate_error",
    "messages_lost_fraction",
)
TIMING_COLUMNS = ("wall_time_s", "sim_time_s", "step_time_s", "worker")  # differ from run to run
_RESULT_FIELDS = [
    ("status", pa.string()),
    ("message", pa.string()),
    ("engine", pa.string()),
    ("agreed", pa.bool_()),
    *((name, pa.float64()) for name in METRICS),
    ("steps", pa.int64()),
    ("seed_initial", pa.int64()),
    ("seed_schedule", pa.int64()),
    ("seed_graphs", pa.list_(pa.int64())),
    ("wall_time_s", pa.float64()),
    ("sim_time_s", pa.float64()),
    ("step_time_s", pa.float64()),
    ("worker", pa.string()),
]


# ---------------------------------------------------------------- on the worker

_LOCK = threading.Lock()  # MuJoCo's control callback is process-global: one case at a time per process
_DOCS: dict[str, dict] = {}  # parsed base scenarios by text
_WORLDS: OrderedDict[tuple, Any] = OrderedDict()  # by (arms, observers, model files), most recent last
MAX_WORLD_ARMS = 4000  # arms kept compiled per worker process


def run_case(task: dict) -> dict:
    """Run one case (on a worker) and return its results as plain data.

    ``task``: ``version``, ``base_label``, ``base_text``, ``fields``, ``allow_unproven``. Never
    raises for a problem of the case itself: that is ``status = "error"`` with the message.
    """
    t0 = time.perf_counter()
    out: dict[str, Any] = {"status": "error", "message": "", "worker": _worker_name()}
    try:
        with _LOCK:
            if task["version"] != package_version():
                raise RuntimeError(
                    f"this worker has mjconsensus {package_version()}, the sweep was made with {task['version']}; "
                    "install the same version everywhere"
                )
            out.update(_simulate(task))
    except Exception as e:  # the sweep goes on; the row says what happened
        out["message"] = " ".join(f"{type(e).__name__}: {e}".split())
    out["wall_time_s"] = time.perf_counter() - t0
    return out


def _simulate(task: dict) -> dict:
    from mjconsensus.outputs.summary import AGREEMENT_TOL_RAD, summary
    from mjconsensus.simulation.request import make_request, with_options
    from mjconsensus.simulation.runner import default_engine, run_request
    from mjconsensus.simulation.trajectory import time_to_agreement

    doc = _DOCS.get(task["base_text"])
    if doc is None:
        doc = _DOCS[task["base_text"]] = tomllib.loads(task["base_text"])
    sc = case_scenario(doc, task["base_label"], task["fields"], allow_unproven=task["allow_unproven"])
    engine = default_engine(sc)
    # MuJoCo: the trajectory at its ends only (the rows are summaries), the link angles of every sample.
    # The limits are checked once, against the worker's memory limit (checking them here and again
    # in mc.run read the process's limits from /proc and /sys on every case).
    options: dict[str, Any] = {"keep_samples": False} if engine == "mujoco" else {}
    request = make_request(sc, engine=engine, available=_memory_limit(), **options)
    if engine == "mujoco":
        request = with_options(request, world=_world(sc))  # a world is built only for a run that fits
    res = run_request(request)
    s = summary(res)
    report = res.trajectory.mujoco
    tta = s.get("time_to_agreement_s")
    if report is not None and report.link_angles is not None and report.out_of_memory is None:
        links = report.link_angles  # the trajectory kept its ends only: the time to agreement from every sample
        tta = time_to_agreement(np.arange(len(links)) * res.dt, links, AGREEMENT_TOL_RAD)
    completed = s["status"] == "completed"
    agreed = completed and (tta is not None if "time_to_agreement_s" in s else bool(s["spread"] < AGREEMENT_TOL_RAD))
    return {
        "status": s["status"],
        "message": s.get("message", ""),
        "engine": engine,
        "agreed": agreed,
        **{name: _number(tta if name == "time_to_agreement_s" else s.get(name)) for name in METRICS},
        "steps": s["steps"],
        "sim_time_s": res.wall_time_s,
        "step_time_s": None if res.trajectory.mujoco is None else res.trajectory.mujoco.stepping_s,
    }


def _world(sc):
    """A compiled world for the scenario's arms, reused: one per number of arms (and observers or
    not); the engine writes the case's arms, plant, dt and integrator into it."""
    from mjconsensus.simulation.arms_world import ArmsWorld

    key = (sc.n_agents, sc.observer, sc.model_files)  # arms from other model files: another world
    world = _WORLDS.pop(key, None)
    if world is None:
        while _WORLDS and sum(k[0] for k in _WORLDS) + sc.n_agents > MAX_WORLD_ARMS:
            _WORLDS.popitem(last=False)
        world = ArmsWorld.for_scenario(sc)
    _WORLDS[key] = world
    return world


def _number(v) -> float | None:
    return None if v is None or not np.isfinite(v) else float(v)


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return f"pid {os.getpid()}"


def _memory_limit() -> int | None:
    """The Dask worker's memory limit if it has one, else None (the machine's physical memory)."""
    try:
        from distributed import get_worker

        limit = get_worker().memory_manager.memory_limit
        return int(limit) if limit else None
    except (ImportError, ValueError, AttributeError):
        return None


# ---------------------------------------------------------------- the table


def _axis_type(values: list) -> pa.DataType:
    if all(isinstance(v, bool) for v in values):
        return pa.bool_()
    if all(isinstance(v, int) and not isinstance(v, bool) for v in values):
        return pa.int64()
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return pa.float64()
    return pa.string()  # strings as they are; lists and tables as their JSON text


def result_schema(sweep: Sweep) -> pa.Schema:
    """``case``, ``case_id``, one column per axis (its own type), then the results (docs/sweeps.md)."""
    axes = [(a, _axis_type([c.values[a] for c in sweep.cases])) for a in sweep.axes]
    results = [(name, t) for name, t in _RESULT_FIELDS if name not in sweep.axes]  # an `engine` axis is the column
    meta = {
        "version": package_version(),
        "sweep_file": sweep.file,
        "sweep_text": sweep.text,
        "base": sweep.base,
        "axes": list(sweep.axes),
        "grid_axes": list(sweep.grid_axes),
        "random_axes": list(sweep.random_axes),
        "cases": len(sweep.cases),
    }
    return pa.schema(
        [("case", pa.int64()), ("case_id", pa.string()), *axes, *results], metadata={METADATA_KEY: json.dumps(meta)}
    )


def table_row(schema: pa.Schema, case: Case, result: dict) -> dict:
    """A row: the case's number, id, axis values and seeds, with what the worker returned."""
    row: dict[str, Any] = {"case": case.index, "case_id": case.case_id}
    for name, value in case.values.items():
        t = schema.field(name).type
        row[name] = value if t != pa.string() or isinstance(value, str) else canonical(value)
    seeds = case.seeds
    row.update(seed_initial=seeds["initial"], seed_schedule=seeds["schedule"], seed_graphs=seeds["graphs"] or None)
    for name in schema.names:
        if name not in row:
            row[name] = result.get(name)
    return row


def read_results(path: str | Path) -> pa.Table:
    """A results file with the parts a killed sweep left beside it, one row per case (by case id)."""
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{path} is a directory; expected a results table (.parquet) written by mjconsensus sweep")
    if path.exists() and not path.is_file():
        raise ValueError(f"{path} is not a regular file (a pipe or a device); expected a results table (.parquet)")
    tables = [pq.read_table(path)] if path.is_file() else []
    parts = _part_files(_parts_dir(path))
    sources = [path] if tables else []
    for part in parts:
        with contextlib.suppress(pa.ArrowInvalid, OSError):  # written whole and renamed: only a disk fault breaks one
            tables.append(pq.read_table(part))
            sources.append(part)
    if not tables:
        if parts:
            raise ValueError(
                f"{path}: no results file, and none of the {len(parts)} parts in {_parts_dir(path)} is a readable "
                "Parquet file"
            )
        raise FileNotFoundError(f"{path}: no results file and no parts beside it")
    return _merged(tables, sources)


def _merged(tables: list[pa.Table], sources: list[Path] | None = None) -> pa.Table:
    schema = tables[0].schema
    if "case_id" not in schema.names or "case" not in schema.names:
        where = sources[0] if sources else "the table"
        raise ValueError(f"{where}: not a results table written by mjconsensus sweep (no case and case_id columns)")
    for k, t in enumerate(tables[1:], 1):
        if t.schema.names != schema.names:
            where = sources[k] if sources else f"table {k}"
            raise ValueError(
                f"{where}: a part of another sweep (its columns differ from {sources[0] if sources else 'the first'}"
                "'s); move it out of the parts folder"
            )
    cast = []
    for k, t in enumerate(tables):
        try:
            cast.append(t.cast(schema) if t.schema != schema else t)
        except (pa.ArrowInvalid, pa.ArrowTypeError, pa.ArrowNotImplementedError) as e:
            where = sources[k] if sources else f"table {k}"
            raise ValueError(f"{where}: a part of another sweep ({' '.join(str(e).split())})") from None
    table = pa.concat_tables(cast)
    _, first = np.unique(np.asarray(table.column("case_id").to_pylist(), dtype=object), return_index=True)
    table = table.take(np.sort(first))  # the first copy of each case (the same row wherever it came from)
    return table.sort_by("case").replace_schema_metadata(schema.metadata)


def _parts_dir(out: Path) -> Path:
    return out.with_name(out.name + ".parts")


def parts_folder(out: str | Path) -> Path:
    """The folder beside a results table where a sweep puts each finished case first."""
    return _parts_dir(Path(out))


def check_results_out(out: Path, *, resume: bool) -> None:
    """``ValueError`` (one line) for a results table that cannot be started: a folder, or (without
    ``resume``) one that exists or has parts beside it. Cheap: checked before the cases are."""
    out = Path(out)
    parts = _parts_dir(out)
    if out.is_dir():
        raise ValueError(f"--out {out} is a directory; expected a file name")
    if not resume and (out.exists() or _part_files(parts)):
        what = out if out.exists() else parts
        raise ValueError(f"{what} exists: pass --resume to run only the cases not in it, or choose another --out")


def _part_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.glob("*.parquet") if not p.name.startswith(".")) if folder.is_dir() else []


class WriteFailed(RuntimeError):
    """A part file or the table could not be written (a full disk, a file size limit): one line
    naming the file. The rows written before it are on disk."""


def write_reason(error: BaseException) -> str:
    """Why a write failed, in one line: an ``OSError``'s reason ("No space left on device"), also
    where only its message carries the number (pyarrow's "... Detail: [errno 28] ..."), else the message."""
    if isinstance(error, OSError):
        number = re.search(r"\[errno (\d+)\]", error.strerror or str(error))
        if number:
            return os.strerror(int(number.group(1)))
        if error.strerror:
            return " ".join(error.strerror.split())
    return " ".join(str(error).split()) or type(error).__name__


def _cannot_write(path: Path, error: OSError) -> WriteFailed:
    return WriteFailed(f"could not write {path}: {write_reason(error)}")


class ResultsFile:
    """``<out>`` and its parts folder: rows added as they come, merged now and then (module docstring).

    ``ValueError`` (one line) for a table that cannot be written or resumed (``case_ids``: the
    sweep's; a table holding other cases is another sweep's); the folder it made is removed again.
    """

    def __init__(self, out: Path, schema: pa.Schema, *, resume: bool, case_ids: Collection[str] | None = None):
        self.out, self.schema = Path(out), schema
        self.parts = _parts_dir(self.out)
        check_results_out(self.out, resume=resume)
        self._lock = self._take_lock()
        self.rows: dict[str, dict] = {}
        self._pending: list[Path] = []
        try:
            if resume:
                self._load_existing(case_ids)
        except BaseException:
            self.close(remove_parts=False)
            raise

    def _load_existing(self, case_ids: Collection[str] | None) -> None:
        try:
            old = read_results(self.out)
        except FileNotFoundError:
            return
        except (pa.ArrowInvalid, OSError) as e:
            raise ValueError(f"--resume: cannot read {self.out}: {e}") from None
        if old.schema.remove_metadata() != self.schema.remove_metadata():
            raise ValueError(
                f"--resume: {self.out} has other columns than this sweep makes (another sweep file?); "
                "choose another --out"
            )
        rows = {r["case_id"]: r for r in old.to_pylist()}
        if case_ids is not None:
            ids = set(case_ids)
            stray = [cid for cid in rows if cid not in ids]
            if stray:
                raise ValueError(
                    f"--resume: {self.out} has {len(stray)} cases that are not in this sweep (case ids hash the "
                    "resolved scenario and the mjconsensus version: another sweep file or version?); choose "
                    "another --out"
                )
        self.rows = rows
        self._pending = _part_files(self.parts)

    def add(self, row: dict) -> None:
        """Write ``row`` to its own part file at once (whole or not at all), then keep it;
        :class:`WriteFailed` if the file cannot be written (the row is not kept)."""
        part = self.parts / f"{row['case']:08d}-{row['case_id']}.parquet"
        try:
            with atomic_output(part) as tmp:
                pq.write_table(pa.Table.from_pylist([row], schema=self.schema), tmp)
        except OSError as e:
            raise _cannot_write(part, e) from None
        self.rows[row["case_id"]] = row
        self._pending.append(part)

    def compact(self) -> None:
        """Write every row kept into ``<out>`` (whole or not at all: a temporary file synced and renamed
        into place, :func:`~mjconsensus._util.files.atomic_output`), then drop the merged parts;
        :class:`WriteFailed` if ``<out>`` cannot be written (it and the parts stay as they were)."""
        table = pa.Table.from_pylist(sorted(self.rows.values(), key=lambda r: r["case"]), schema=self.schema)
        try:
            with atomic_output(self.out) as tmp:
                pq.write_table(table, tmp)
        except OSError as e:
            raise _cannot_write(self.out, e) from None
        for part in self._pending:
            with contextlib.suppress(FileNotFoundError):
                part.unlink()
        self._pending = []

    def _take_lock(self):
        """The parts folder's ``.lock``, open and locked (held until :meth:`close`). A sweep that
        finishes removes its lock file: one opened just before and locked just after that is
        no longer the file at the path, so it is let go and the folder made again."""
        for _ in range(5):
            try:
                self.parts.mkdir(parents=True, exist_ok=True)
                lock = open(self.parts / ".lock", "w")
            except OSError as e:
                with contextlib.suppress(OSError):
                    self.parts.rmdir()
                raise ValueError(f"cannot write beside {self.out}: {e.strerror or e}") from None
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                lock.close()  # the other sweep's lock file and folder stay
                raise ValueError(
                    f"another sweep is writing {self.out} (its parts folder {self.parts} is locked)"
                ) from None
            held = os.fstat(lock.fileno())
            try:
                now = os.stat(self.parts / ".lock")
            except OSError:
                now = None
            if now is not None and (now.st_dev, now.st_ino) == (held.st_dev, held.st_ino):
                return lock
            lock.close()  # locked a file the other sweep had just removed: take the new one
        raise ValueError(f"could not lock {self.parts / '.lock'}: other sweeps keep replacing it")

    def close(self, *, remove_parts: bool) -> None:
        """Release the lock and remove its file, and the parts folder if nothing is left in it;
        ``remove_parts`` (all merged): what a killed writer left half-written beside the table and
        in the folder goes too (this one holds the lock)."""
        if remove_parts:
            stale = [*self.out.parent.glob(temporary_name_pattern(self.out)), *self.parts.glob(".*.tmp*")]
            for path in stale:
                with contextlib.suppress(OSError):
                    path.unlink()
        with contextlib.suppress(OSError):
            (self.parts / ".lock").unlink()
        with contextlib.suppress(OSError):
            self.parts.rmdir()
        self._lock.close()


# ---------------------------------------------------------------- the command's driver


class ClusterLost(RuntimeError):
    """The cluster did not start, or failed during a sweep; what had finished is on disk (one-line message)."""


WORKERS_PER_CORE = 4  # local workers beyond this many per core only compete for the cores and the memory


def local_cores() -> int:
    """The cores this process may run on (its CPU affinity, else the machine's count)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def local_workers(workers: int | None) -> int:
    """The size of a local cluster: ``workers``, or one per core (:func:`local_cores`).

    ``ValueError`` (one line) for more than :data:`WORKERS_PER_CORE` per core: a case runs on one
    core, so more workers than cores run no faster, and each is a process of its own (Python,
    MuJoCo, Dask: some 200 MB); a thousand of them would swamp the machine.
    """
    cores = local_cores()
    if workers is None:
        return cores
    limit = WORKERS_PER_CORE * cores
    if not 1 <= workers <= limit:
        raise ValueError(
            f"--workers {workers}: expected 1 to {limit} ({WORKERS_PER_CORE} per core on the {cores} cores here): "
            "a case runs on one core, so workers beyond the cores only compete for them, and each is a process "
            "of its own"
        )
    return workers


def plural_of(n: int, word: str) -> str:
    """``1 case``, ``2 cases``."""
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


@dataclass(frozen=True)
class SweepOutcome:
    """What a sweep did.

    Attributes:
      out: the results table.
      total: the sweep's cases; done_before: those the table held already (``resume``); ran:
        those run now.
      counts: the table's rows by status (``completed``, ``diverged``, ``error``).
      interrupted: stopped by the signal ``stopped_by`` (Ctrl-C, SIGTERM, SIGHUP) before every
        case was in the table.
      elapsed_s: wall time [s]; workers: the cluster's workers when the cases were sent (0: none sent).
      rows: the table's rows as dicts, by case number (empty if no case has finished: then no
        table was written).
    """

    out: Path
    total: int
    done_before: int
    ran: int
    counts: dict[str, int]
    interrupted: bool
    stopped_by: int | None
    elapsed_s: float
    workers: int
    rows: list[dict] = field(default_factory=list, repr=False)

    def report(self) -> str:
        """What ``mjconsensus sweep`` prints at the end, e.g. ``r.parquet: 24 of 24 cases (24
        completed); 24 run now in 3.1 s on 2 workers``."""
        counts = ", ".join(f"{n} {status}" for status, n in sorted(self.counts.items()))
        return (
            f"{self.out}: {len(self.rows)} of {plural_of(self.total, 'case')} ({counts}); {self.ran} run "
            f"now in {self.elapsed_s:.1f} s"
            + (f" on {plural_of(self.workers, 'worker')}" if self.workers else "")
            + (f", {self.done_before} done before" if self.done_before else "")
        )


@contextlib.contextmanager
def _quiet_dask() -> Iterator[None]:
    """Dask's INFO lines (and its tracebacks of a lost scheduler) would bury the command's output."""
    names = ["distributed"] + [n for n in logging.root.manager.loggerDict if n.startswith("distributed.")]
    levels = {n: logging.getLogger(n).level for n in names}  # Dask's config gives some their own level
    for n in names:
        logging.getLogger(n).setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for n, level in levels.items():
            logging.getLogger(n).setLevel(level)


@contextlib.contextmanager
def _workers_deaf_to_ctrl_c() -> Iterator[None]:
    """Block SIGINT in this thread while a local cluster starts.

    A Ctrl-C at a terminal reaches the whole process group, the workers too. The threads the
    cluster starts now inherit this thread's signal mask, and so do the worker processes they
    spawn (now, and when a nanny restarts one), so SIGINT never reaches a worker: the command
    alone decides, and closes them. A SIGINT sent meanwhile waits and reaches the command's
    handler when the block ends (ignoring it, ``SIG_IGN``, would lose it). The resource tracker
    is started first: started by one of the cluster's threads, it would unblock SIGINT there.
    """
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    from multiprocessing import resource_tracker

    resource_tracker.ensure_running()
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _one_line(e: BaseException) -> str:
    return " ".join(str(e).split()) or type(e).__name__


SCHEDULER_TIMEOUT_S = 10.0  # connecting to --scheduler, its handshake included


SCHEDULER_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx")


def check_scheduler_address(address: str) -> None:
    """``ValueError`` (one line naming --scheduler) unless ``address`` is ``SCHEME://HOST:PORT``
    (``tcp://10.0.0.5:8786``, ``tcp://[::1]:8786``) with a port in 1..65535: checked before anything
    is connected to or validated."""
    from urllib.parse import urlsplit

    expected = f"expected SCHEME://HOST:PORT with SCHEME one of {', '.join(SCHEDULER_SCHEMES)} (tcp://host:8786)"
    try:
        parts = urlsplit(address)
        port = parts.port
    except ValueError as e:  # a port out of range or not a number, a malformed IPv6 address
        raise ValueError(f"--scheduler {address!r}: {expected}; {e}") from None
    if parts.scheme not in SCHEDULER_SCHEMES or not parts.hostname or port is None:
        raise ValueError(f"--scheduler {address!r}: {expected}")
    if not 1 <= port <= 65535 or parts.path not in ("", "/") or parts.query or parts.fragment:
        raise ValueError(f"--scheduler {address!r}: {expected}, the port in 1..65535")


def _connect_scheduler(client_class: Any, scheduler: str, timeout_s: float = SCHEDULER_TIMEOUT_S) -> Any:
    """A client of the scheduler at ``scheduler``; ``ValueError`` (one line naming --scheduler) if it
    cannot be reached, or does not answer as a Dask scheduler within ``timeout_s`` (default
    :data:`SCHEDULER_TIMEOUT_S`).

    Dask's own timeout does not cover a peer that accepts the connection and never answers (it
    waited for ever); the connection is made in a thread, waited for at most that long, and a stop
    signal ends the wait.
    """
    got: list = []
    try:
        done = bounded_call(
            lambda: got.append(client_class(scheduler, timeout=f"{timeout_s:g}s")),
            timeout_s + 1,
            name="dask-connect",
        )
    except (OSError, TimeoutError) as e:
        raise ValueError(f"--scheduler {scheduler}: cannot connect ({_one_line(e)})") from None
    except Exception as e:  # Dask's parsing of the address, a protocol error: its text, with the option's name
        raise ValueError(
            f"--scheduler {scheduler}: not a Dask scheduler address that answers ({_one_line(e)})"
        ) from None
    if not done:
        signum = stop_pending()
        if signum is not None:
            raise StopNow(signum)
        raise ValueError(
            f"--scheduler {scheduler}: no Dask scheduler answered within {timeout_s:g} s (something "
            "accepted the connection but did not speak Dask's protocol)"
        )
    return got[0]


@contextlib.contextmanager
def dask_client(
    *, scheduler: str | None, workers: int | None, scheduler_timeout_s: float = SCHEDULER_TIMEOUT_S
) -> Iterator[Any]:
    """A client of the cluster at ``scheduler``, or of a new LocalCluster of ``workers`` processes
    (:func:`local_workers`), closed however the block ends.

    The local workers never see SIGINT (:func:`_workers_deaf_to_ctrl_c`). The cluster is
    started and closed whole: a second stop signal meanwhile
    (:func:`~mjconsensus._util.signals.shielded`) waits until that is done. ``ValueError`` for a
    scheduler that cannot be reached or too many workers, :class:`ClusterLost` for a local
    cluster that does not start.
    """
    import dask
    from distributed import Client, LocalCluster

    with _quiet_dask():
        if scheduler is not None:
            client = _connect_scheduler(Client, scheduler, scheduler_timeout_s)
            try:
                yield client
            finally:
                with shielded():
                    client.close()
            return
        n = local_workers(workers)
        config = {"distributed.scheduler.allowed-failures": ALLOWED_FAILURES, "distributed.worker.daemon": False}
        cluster = None
        with dask.config.set(config):  # for the cluster's life: a nanny reads it when it restarts a worker
            try:
                with shielded(), _workers_deaf_to_ctrl_c():
                    try:
                        cluster = _start_local_cluster(
                            lambda: LocalCluster(
                                n_workers=n,
                                threads_per_worker=1,
                                processes=True,
                                dashboard_address=":0",
                                silence_logs=logging.CRITICAL,
                            )
                        )
                    except StopNow:
                        raise
                    except Exception as e:  # Dask's own: RuntimeError("Nanny failed to start"), a timeout, ...
                        reason = _one_line(e)
                        raise ClusterLost(f"the local Dask cluster did not start ({reason})") from None
                with Client(cluster) as client:
                    yield client
            finally:
                if cluster is not None:
                    with shielded():
                        _close_local_cluster(cluster)


CLUSTER_STOP_WAIT_S = 5.0  # after a stop signal: how long a local cluster's start may still take


def _start_local_cluster(make: Callable[[], Any]) -> Any:
    """``make()`` (a LocalCluster) in a thread, waited for as long as it takes unless a stop signal
    comes: then at most :data:`CLUSTER_STOP_WAIT_S` more, so that a cluster that starts is closed
    whole; one whose start never ends (distributed 2024.8 when a group SIGTERM killed its nannies
    as they started: it waited for ever) is given up on: its nannies are marked failed and the
    worker processes they started ended (:func:`_end_worker_processes`), it is left to
    :data:`~mjconsensus._util.signals.ABANDONED` and :class:`StopNow` is raised.
    """
    import multiprocessing

    nannies_before = _nannies()  # another cluster's, in a program that has one: left alone
    call = ThreadCall(make, "dask-start")
    stopped_at = None
    while not call.done.wait(0.05):
        if stopped_at is None and stop_pending() is not None:
            stopped_at = time.monotonic()
        since = None if stopped_at is None else time.monotonic() - stopped_at
        # given up after the wait, or at once (after a second) when the signal ended every worker
        # process the start began: then it can only wait for ever
        if since is not None and (
            since > CLUSTER_STOP_WAIT_S or (since > 1.0 and not multiprocessing.active_children())
        ):
            _end_worker_processes(_nannies() - nannies_before, pick=_not_in(_worker_pids(nannies_before)))
            ABANDONED.append(call)  # the cluster, if its start ends after all, is never finalised
            raise StopNow(stop_pending() or signal.SIGTERM)
    return call.result()


def _not_in(pids: set[int]) -> Callable[[int], bool]:
    """Whether a pid is none of ``pids``."""
    return lambda pid: pid not in pids


def _nannies() -> set:
    """The Dask nannies of this process now (``Nanny._instances``; none where a version lacks it)."""
    from distributed import Nanny

    for _ in range(10):
        try:
            return set(getattr(Nanny, "_instances", ()))
        except RuntimeError:  # the set changed size: a loop thread added a nanny meanwhile
            continue
    return set()


def _worker_pids(nannies: Collection) -> set[int]:
    """The process ids of the worker processes that ``nannies`` have running now."""
    pids = set()
    for nanny in nannies:
        with contextlib.suppress(Exception):  # a nanny half way through starting or closing
            if nanny.pid is not None:
                pids.add(nanny.pid)
    return pids


def _holds_a_process(nanny: Any) -> bool:
    """Whether ``nanny`` still holds a worker process it has not seen end (its queues with it)."""
    worker = getattr(nanny, "process", None)
    return worker is not None and getattr(worker, "process", None) is not None


def _end_worker_processes(
    nannies: Collection, pick: Callable[[int], bool], wait_s: float = 2.0, settle_s: float = 0.2
) -> None:
    """The worker processes of ``nannies`` that an abandoned cluster start or close left, ended
    (each child process of this one whose pid ``pick`` accepts, asked again as they appear), and
    the nannies no longer at work when the process ends.

    Each nanny not already closing is marked failed first: one that sees its worker end then
    starts no other (whose queues' semaphores the exit would unlink while the new process still
    opens them: a traceback from it). Each process is terminated (killed if it has not ended
    within ``wait_s``), and then the nannies are waited for, at most ``wait_s``, until each has
    seen its process end, and ``settle_s`` more, while their threads drop its queues (their
    semaphores unregistered: stopped half way, the resource tracker would warn of a leaked one).
    """
    import multiprocessing

    from distributed.core import Status

    closing = {Status.closing, Status.closed, Status.closing_gracefully}  # these restart nothing already
    for nanny in nannies:
        with contextlib.suppress(Exception):
            if nanny.status not in closing:
                nanny.status = Status.failed
    deadline = time.monotonic() + wait_s
    ended: set[int] = set()
    while True:
        children = [c for c in multiprocessing.active_children() if c.pid not in ended and pick(c.pid or 0)]
        for child in children:
            with contextlib.suppress(OSError, ValueError):
                child.terminate()
            ended.add(child.pid or 0)
        for child in children:
            with contextlib.suppress(OSError, ValueError, AssertionError):
                child.join(max(0.0, deadline - time.monotonic()))
                if child.is_alive():
                    child.kill()
                    child.join(1.0)
        if time.monotonic() > deadline or not any(_holds_a_process(n) for n in nannies):
            break
        time.sleep(0.01)
    if ended:  # and a moment for the threads that drop the ended processes' queues
        time.sleep(settle_s)


CLUSTER_CLOSE_WAIT_S = 30.0  # how long a local cluster may take to close (about a second here)


def _close_local_cluster(cluster: Any, timeout_s: float = CLUSTER_CLOSE_WAIT_S) -> bool:
    """``cluster`` (a LocalCluster) closed; True if it closed within ``timeout_s``.

    Past that (distributed 2024.8, under load, after workers were killed and restarted, hung in a
    CI run's teardown past 300 s), or if the close fails, its nannies are marked failed and their
    worker processes ended (:func:`_end_worker_processes`), and the cluster is left to
    :data:`~mjconsensus._util.signals.ABANDONED`: the command ends without waiting on it again,
    and so does the interpreter's exit in a program of one's own (distributed's own handler
    would wait 10 s more). Every finished case is in a part file by then.
    """
    nannies = set(getattr(cluster, "workers", {}).values()) | set(getattr(cluster, "_created", ()))
    try:
        cluster.close(timeout=timeout_s)
        return True
    except Exception:  # TimeoutError, or Dask's own from a close that failed half way
        _end_worker_processes(nannies, pick=lambda pid: pid in _worker_pids(nannies))
        with contextlib.suppress(Exception):
            cluster.shutdown_on_close = False  # distributed's atexit handler closes it no more
        ABANDONED.append(cluster)
        return False


def _check_sweep_arguments(
    sweep, out, workers, scheduler, resume, progress, compact_every_s, scheduler_timeout_s=SCHEDULER_TIMEOUT_S
) -> None:
    from mjconsensus.studies.sweep import Sweep

    expect("run_sweep", "sweep", sweep, Sweep, "a Sweep (mjconsensus.load_sweep(path))")
    expect_path("run_sweep", "out", out, "the path of the results table (str or os.PathLike, ending in .parquet)")
    if workers is not None:
        expect(
            "run_sweep", "workers", workers, numbers.Integral, "a whole number of local worker processes >= 1, or None"
        )
    if scheduler is not None:
        expect("run_sweep", "scheduler", scheduler, str, "a scheduler address 'tcp://HOST:PORT', or None")
    expect("run_sweep", "resume", resume, bool, "True or False")
    if progress is not None:
        expect("run_sweep", "progress", progress, bool, "True, False or None (on a terminal)")
    expect("run_sweep", "compact_every_s", compact_every_s, numbers.Real, "a number of seconds")
    expect("run_sweep", "scheduler_timeout_s", scheduler_timeout_s, numbers.Real, "a number of seconds > 0")
    if not scheduler_timeout_s > 0 or not math.isfinite(scheduler_timeout_s):
        raise ValueError(
            f"run_sweep(): scheduler_timeout_s must be a finite number of seconds > 0, got {scheduler_timeout_s!r}"
        )


def run_sweep(
    sweep: Sweep,
    out: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    progress: bool | None = None,
    compact_every_s: float = 10.0,
    scheduler_timeout_s: float = SCHEDULER_TIMEOUT_S,
) -> SweepOutcome:
    """Run the cases of ``sweep`` not yet in ``out`` and write the table (module docstring).

    Refused before anything is written (``ValueError``, one line): an output that cannot be
    written or resumed, a scheduler that cannot be reached, too many ``workers``. Failures
    during the sweep, one line each, with every case finished so far on disk (in ``out``, or
    in its parts folder if ``out`` cannot be written; the message says which): the cluster
    did not start or failed (:class:`ClusterLost`), a part file or the table could not be
    written (:class:`WriteFailed`). Ctrl-C, SIGTERM or SIGHUP, at any moment, stop it with
    every finished case written (``interrupted=True``; the cases running are cancelled and a
    local cluster is closed); with no case finished nothing is written. ``scheduler_timeout_s``:
    how long the ``scheduler`` may take to answer as a Dask scheduler.
    """
    _check_sweep_arguments(sweep, out, workers, scheduler, resume, progress, compact_every_s, scheduler_timeout_s)
    out = Path(out)
    check_not_inputs([("results table", out)], [("sweep file", sweep.file), ("base scenario", sweep.base_file)])
    if scheduler is None:
        local_workers(workers)
    else:
        check_scheduler_address(scheduler)
    with stop_requests() as stop:
        schema = result_schema(sweep)
        results = ResultsFile(out, schema, resume=resume, case_ids=[c.case_id for c in sweep.cases])
        todo = [c for c in sweep.cases if c.case_id not in results.rows]
        done_before = len(sweep.cases) - len(todo)
        t0 = time.perf_counter()
        n_workers, merged = 0, False
        try:
            try:
                if todo and not stop():
                    with dask_client(
                        scheduler=scheduler, workers=workers, scheduler_timeout_s=scheduler_timeout_s
                    ) as client:
                        n_workers = len(client.scheduler_info().get("workers", {}))
                        if not n_workers:
                            warnings.warn(
                                "the cluster has no workers yet: the cases wait for workers to join it",
                                RuntimeWarning,
                                stacklevel=2,
                            )
                        if not stop():
                            _run_cases(client, sweep, todo, schema, results, progress, compact_every_s, stop)
            except KeyboardInterrupt:  # a second stop signal: the cases were cancelled, the cluster closed
                if stop.signum is None:  # Ctrl-C where no handler of ours is installed (not the main thread)
                    stop.signum = signal.SIGINT
            except (ClusterLost, WriteFailed) as e:
                if not (isinstance(e, ClusterLost) and stop.signum is not None):  # else the signal reached the
                    raise type(e)(f"{e}; {_keep(results, str(e))}") from None  # workers too: kill -TERM -PGID
            if results.rows:
                try:
                    with shielded():
                        results.compact()
                except WriteFailed as e:
                    where = f"the {len(results.rows)} finished cases are in {results.parts}: run again with --resume"
                    raise WriteFailed(f"{e}; {where}") from None
            merged = True
        finally:
            results.close(remove_parts=merged)
    interrupted = stop.signum is not None and len(results.rows) < len(sweep.cases)
    counts: dict[str, int] = {}
    for row in results.rows.values():
        counts[row["status"]] = counts.get(row["status"], 0) + 1
    return SweepOutcome(
        out=out,
        total=len(sweep.cases),
        done_before=done_before,
        ran=len(results.rows) - done_before,
        counts=counts,
        interrupted=interrupted,
        stopped_by=stop.signum if interrupted else None,
        elapsed_s=time.perf_counter() - t0,
        workers=n_workers,
        rows=sorted(results.rows.values(), key=lambda r: r["case"]),
    )


def _keep(results: ResultsFile, failure: str) -> str:
    """Merge what finished into the table (its parts stay where that fails too); where it is, for
    the message that follows ``failure`` (the merge's own failure is added if it is another)."""
    n = len(results.rows)
    if not n:
        return "no case had finished"
    try:
        with shielded():
            results.compact()
    except WriteFailed as e:
        also = "" if str(e) == failure else f" ({e})"
        return f"the {n} finished cases are in {results.parts}{also}: run again with --resume"
    return f"the {n} finished cases are in {results.out}: run again with --resume"


def _run_cases(client, sweep, todo, schema, results, progress, compact_every_s, stop) -> None:
    """Send the cases and keep each row as it comes, until every case is in or a stop is requested;
    the cases not finished are cancelled however it ends. Dask's failures are :class:`ClusterLost`;
    a row that cannot be written is :class:`WriteFailed`."""
    from distributed import as_completed

    from mjconsensus._util.progress import count_bar

    cases: dict[str, Case] = {}
    futures: list = []
    done = 0
    try:
        for case in todo:
            if stop():
                return
            key = f"case-{case.index:07d}-{case.case_id}"
            cases[key] = case
            futures.append(client.submit(run_case, case_task(sweep, case), key=key, pure=False))
        failures = 0
        last = time.monotonic()
        with count_bar(len(todo), enabled=progress, desc="sweep") as tick:
            pending = as_completed(futures)
            # as_completed's own condition, notified as each case comes in (else a plain wait)
            arrived = getattr(pending, "thread_condition", None) or threading.Condition()
            while not pending.is_empty() and not stop():  # polled, so that a request is seen at once
                batch = pending.next_batch(block=False)
                if not batch:
                    with arrived:  # the row that ends the sweep is taken at once, not up to 50 ms later
                        if not pending.has_ready():
                            arrived.wait(0.05)
                for future in batch:
                    if future.status == "lost":  # its result was on a worker that died before it was fetched:
                        pending.add(future)  # Dask runs the case again, and it comes back here
                        continue
                    result = _future_result(future)
                    failures += result["status"] == "error"
                    with shielded():  # a second stop signal waits until the row is on disk
                        results.add(table_row(schema, cases[future.key], result))
                    done += 1
                    future.release()
                    tick(failures)
                if time.monotonic() - last > compact_every_s:
                    with shielded():
                        results.compact()
                    last = time.monotonic()
    except (OSError, TimeoutError) as e:  # CommClosedError is an OSError (the rows' own are WriteFailed)
        raise ClusterLost(f"the Dask cluster failed ({_one_line(e)})") from None
    finally:
        if done < len(futures):
            with shielded(), contextlib.suppress(Exception):  # a cluster that failed may not answer
                client.cancel(futures)


def case_task(sweep: Sweep, case: Case) -> dict:
    """What a worker needs to build and run ``case``: plain data only."""
    return {
        "version": package_version(),
        "base_label": sweep.base_label,
        "base_text": sweep.base_text,
        "fields": case.fields,
        "allow_unproven": sweep.allow_unproven,
    }


def _future_result(future) -> dict:
    """The worker's result; an error row for a case whose worker died too often; :class:`ClusterLost`
    for a task the cluster dropped (cancelled when the scheduler went away: no row, ``--resume`` runs it)."""
    from asyncio import CancelledError

    if future.status == "finished":
        return future.result()
    exc = future.exception() if future.status == "error" else None
    if exc is None or isinstance(exc, CancelledError):
        raise ClusterLost(f"a case's task was {future.status}")
    name = type(exc).__name__
    if name == "KilledWorker":
        message = (
            f"KilledWorker: the worker process running this case died {ALLOWED_FAILURES + 1} times "
            "(killed, or out of memory)"
        )
    else:  # run_case returns every Exception as a row; this is something else (a BaseException)
        message = " ".join(f"{name}: {exc}".split())
    return {"status": "error", "message": message}
