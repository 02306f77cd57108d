"""Limits and signal dispositions of real processes, for tests of writes that fail and of stop signals."""

from __future__ import annotations

import contextlib
import os
import resource
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

# For a child under a file size limit: Python writes the bytecode of a module it compiles (the
# tests let the commands write the tree's __pycache__, tests/conftest.py) and ignores a short
# write, so a limited process would leave a truncated .pyc that every later import of that
# module fails on ("marshal data too short").
NO_BYTECODE = {"PYTHONDONTWRITEBYTECODE": "1"}


@contextlib.contextmanager
def file_size_limit(n_bytes: int) -> Iterator[None]:
    """Files this process writes may not grow beyond ``n_bytes`` (``ulimit -f``): a write past it
    fails with EFBIG, as one on a full disk fails with ENOSPC (SIGXFSZ, which would kill the
    process, is ignored meanwhile). Processes started before (a cluster's workers) are not limited."""
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    previous = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    bytecode = sys.dont_write_bytecode
    sys.dont_write_bytecode = True  # a module imported meanwhile leaves no truncated .pyc (NO_BYTECODE)
    resource.setrlimit(resource.RLIMIT_FSIZE, (n_bytes, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
        sys.dont_write_bytecode = bytecode
        signal.signal(signal.SIGXFSZ, previous)


def default_ctrl_c() -> None:
    """A ``preexec_fn`` for a child that must see Ctrl-C: SIGINT back to its default disposition.

    A shell without job control starts background commands with SIGINT ignored, and a child
    inherits that (the command then rightly ignores it too, as under ``nohup``); a test suite
    run that way must still be able to stop its children with SIGINT.
    """
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def cpu_seconds(pid: int) -> float | None:
    """The CPU time (user + system) process ``pid`` has used so far; ``None`` without /proc."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime + stime


def wait_until_cpu(proc: subprocess.Popen, cpu_s: float, timeout_s: float = 60.0) -> None:
    """Until the child ``proc`` has used ``cpu_s`` of CPU, or has ended, or ``timeout_s`` passed.

    A moment of a child's work (past its start-up, into its stepping) is reached after the same
    CPU time however busy the machine is; wall time stretches with the load. Without /proc, a
    fixed wait of 4 s.
    """
    start = time.monotonic()
    while time.monotonic() - start < timeout_s and proc.poll() is None:
        used = cpu_seconds(proc.pid)
        if used is None:
            time.sleep(4.0)
            return
        if used >= cpu_s:
            return
        time.sleep(0.02)
