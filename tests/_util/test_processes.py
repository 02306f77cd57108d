"""stop_group: a child and what it started stop; one that ignores the first signal is killed."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from mjconsensus._util.processes import stop_group

# A child that starts a grandchild (in its process group), reports both ids, then waits.
CHILD = """
import signal, subprocess, sys, time
if sys.argv[1] == "ignore":
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
grandchild = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
print(grandchild.pid, flush=True)
time.sleep(60)
"""


def _gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    with open(f"/proc/{pid}/stat") as f:  # a zombie (exited, not yet reaped by its parent) is gone too
        return f.read().split(")")[-1].split()[0] == "Z"


@pytest.mark.slow
def test_the_group_stops_and_a_stubborn_child_is_killed():
    for mode, expected in (("obey", -signal.SIGTERM), ("ignore", -signal.SIGKILL)):
        proc = subprocess.Popen(
            [sys.executable, "-c", CHILD, mode], stdout=subprocess.PIPE, text=True, start_new_session=True
        )
        grandchild = int(proc.stdout.readline())
        t0 = time.monotonic()
        stop_group(proc, wait_s=1.0)
        assert proc.returncode == expected, mode
        assert time.monotonic() - t0 < 30
        for _ in range(100):  # the grandchild got the same signals
            if _gone(grandchild):
                break
            time.sleep(0.05)
        assert _gone(grandchild), mode
        proc.stdout.close()
