"""`mjconsensus sweep` on a local cluster stopped by Ctrl-C, SIGTERM or SIGHUP at different moments:
while it checks the cases, while the cluster starts, while cases run. Every time: the exit status
of the signal, one line saying so, no library text, nothing left beside the table."""

from __future__ import annotations

import contextlib
import fcntl
import os
import pty
import select
import signal
import struct
import subprocess
import sys
import termios
import time

import pytest
from process_limits import default_ctrl_c
from sweep_texts import mujoco_cases, write_sweep

STARTING = "cases, on 1 local worker"  # printed just before the local cluster starts


def _command(tmp_path, text: str) -> list[str]:
    path = write_sweep(tmp_path, text)
    return [sys.executable, "-m", "mjconsensus", "sweep", str(path), "--out", str(tmp_path / "r.parquet")]


def _start(tmp_path, cases: int) -> subprocess.Popen:
    """The command on ``cases`` MuJoCo cases of about 0.2 s, on one local worker, in a session of its own."""
    argv = [*_command(tmp_path, mujoco_cases(cases, 10.0)), "--workers", "1", "--no-progress"]
    return subprocess.Popen(
        argv,
        start_new_session=True,
        preexec_fn=default_ctrl_c,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _send(proc: subprocess.Popen, signum: int) -> None:
    if signum == signal.SIGINT:  # Ctrl-C at a terminal reaches the whole process group: the workers too
        os.killpg(proc.pid, signum)
    else:
        proc.send_signal(signum)


def _assert_stopped(tmp_path, proc: subprocess.Popen, err: str, signum: int) -> None:
    assert proc.returncode == 128 + signum, err
    name = signal.Signals(signum).name
    lines = [line for line in err.splitlines() if line.strip()]
    assert lines[-1].startswith(f"mjconsensus: stopped by {name}"), err
    for text in ("Traceback", "resource_tracker", "leaked", "Hangup", "distributed."):
        assert text not in err, err
    left = {p.name for p in tmp_path.iterdir()} - {"arms.toml", "sweep.toml"}
    if "every finished case is in" in lines[-1]:
        assert left == {"r.parquet"}, left
    else:
        assert left == set(), left


@pytest.mark.parametrize(
    "signum, after_s",
    [(signal.SIGINT, 0.0), (signal.SIGTERM, 0.3), (signal.SIGINT, 0.6), (signal.SIGHUP, 1.0)],
    ids=["SIGINT-at-once", "SIGTERM-0.3s-in", "SIGINT-0.6s-in", "SIGHUP-1s-in"],
)
@pytest.mark.slow
def test_a_signal_while_the_local_cluster_starts(tmp_path, signum, after_s):
    proc = _start(tmp_path, 8)
    first = proc.stderr.readline()
    assert STARTING in first, first
    time.sleep(after_s)  # Dask is imported, then the cluster starts: more than a second here
    _send(proc, signum)
    out, err = proc.communicate(timeout=60)
    _assert_stopped(tmp_path, proc, first + err, signum)


@pytest.mark.slow
def test_ctrl_c_while_cases_run_on_the_local_cluster(tmp_path):
    signum = signal.SIGINT
    proc = _start(tmp_path, 30)
    parts = tmp_path / "r.parquet.parts"
    deadline = time.monotonic() + 90
    while len(list(parts.glob("0*.parquet"))) < 2 and proc.poll() is None:
        assert time.monotonic() < deadline, "no case finished in 90 s"
        time.sleep(0.01)
    _send(proc, signum)
    out, err = proc.communicate(timeout=60)
    _assert_stopped(tmp_path, proc, err, signum)
    assert "every finished case is in" in err and "of 30 cases" in out


@pytest.mark.slow
def test_a_signal_while_the_cases_are_checked(tmp_path):
    # On a terminal the cases checked are a progress bar once checking has taken a second; 2000
    # arms take about a second a case here. The terminal is a pseudo-terminal.
    text = 'base = "arms.toml"\n[set]\n"agent.count" = 2000\n[grid]\nduration = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]\n'
    main, child = pty.openpty()
    fcntl.ioctl(child, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # a bar needs columns
    proc = subprocess.Popen(_command(tmp_path, text), start_new_session=True, stdout=child, stderr=child)
    os.close(child)
    seen, sent = b"", False
    deadline = time.monotonic() + 60
    while True:
        assert time.monotonic() < deadline, seen
        ready, _, _ = select.select([main], [], [], 0.1)
        if ready:
            try:
                chunk = os.read(main, 4096)
            except OSError:  # the command ended: its side of the terminal is closed
                break
            if not chunk:
                break
            seen += chunk
        if not sent and b"checking cases" in seen:
            time.sleep(0.2)  # not while the bar is being drawn: a bar cut short is not cleared
            proc.send_signal(signal.SIGTERM)
            sent = True
    os.close(main)
    proc.wait(timeout=30)
    assert sent, seen
    err = seen.decode(errors="replace").replace("\r", "\n")
    _assert_stopped(tmp_path, proc, err, signal.SIGTERM)
    assert "local worker" not in err  # stopped before the cluster was started


@pytest.mark.slow
@pytest.mark.parametrize("nannies", [1, 2], ids=["first-nanny-starting", "nannies-started"])
def test_sigterm_to_the_whole_process_group_while_the_cluster_starts(tmp_path, nannies):
    """``kill -TERM -PGID`` (a supervisor stopping the job) reaches the nannies as they start:
    the cluster fails to start because of the signal, and the command says it was stopped (143),
    not that the cluster did not start (it said so, exit 1, before)."""
    import psutil

    argv = [*_command(tmp_path, mujoco_cases(8, 10.0)), "--workers", "2", "--no-progress"]
    proc = subprocess.Popen(argv, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = proc.stderr.readline()
    assert "cases, on 2 local workers" in first, first
    me = psutil.Process(proc.pid)
    deadline = time.monotonic() + 60
    while proc.poll() is None:  # the resource tracker, then a process per nanny
        assert time.monotonic() < deadline, "the cluster's processes did not start in 60 s"
        if len(me.children()) >= 1 + nannies:
            break
        time.sleep(0.005)
    os.killpg(proc.pid, signal.SIGTERM)
    try:
        out, err = proc.communicate(timeout=60)
    finally:  # a command that hangs (distributed 2024.8 waited for ever here) is not left running
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
    _assert_stopped(tmp_path, proc, first + err, signal.SIGTERM)


CLOSE_CHECK = """
import asyncio, logging, os, sys
import distributed
from distributed import LocalCluster
from mjconsensus._util.signals import ABANDONED
from mjconsensus.cli import _end_now
from mjconsensus.studies.sweep_run import _close_local_cluster

async def never(self, *args, **kwargs):  # a nanny whose close never ends
    await asyncio.Event().wait()

if __name__ == "__main__":
    timeout_s, hang = float(sys.argv[1]), sys.argv[2] == "hang"
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                           silence_logs=logging.CRITICAL)
    pids = [nanny.pid for nanny in cluster.workers.values()]
    if hang:
        distributed.Nanny.close = never
    closed = _close_local_cluster(cluster, timeout_s=timeout_s)
    alive = []
    for pid in pids:
        try:
            os.kill(pid, 0)
            alive.append(pid)
        except ProcessLookupError:
            pass
    print(closed, cluster in ABANDONED, len(pids), alive, flush=True)
    _end_now(0)  # as the command ends with something abandoned
"""


@pytest.mark.slow
@pytest.mark.parametrize(
    "timeout_s, how, closed",
    [(30.0, "plain", True), (1e-6, "plain", False), (2.0, "hang", False)],
    ids=["closed", "not-closed-in-time", "close-never-ends"],
)
def test_a_local_cluster_that_does_not_close_in_time_has_its_workers_ended(timeout_s, how, closed):
    """A close that does not end in time (distributed 2024.8 hung past 300 s in a CI run, after
    workers were killed) leaves no worker process running and nothing on stderr: here a close
    that cannot end in a microsecond, and one whose nannies never close."""
    argv = [sys.executable, "-c", CLOSE_CHECK, str(timeout_s), how]
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == [str(closed), str(not closed), "2", "[]"], proc.stdout + proc.stderr
    assert proc.stderr == "", proc.stderr
