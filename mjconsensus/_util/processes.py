"""Stopping a child process this package started, with everything it started in turn."""

from __future__ import annotations

import os
import signal
import subprocess

__all__ = ["stop_group"]


def stop_group(proc: subprocess.Popen, first: int = signal.SIGTERM, *, wait_s: float = 10.0) -> None:
    """Send ``first`` to the process group of ``proc`` (started with ``start_new_session=True``),
    wait up to ``wait_s`` for it to exit, then SIGKILL the group. Returns once ``proc`` is gone."""
    for sig in (first, signal.SIGKILL):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(wait_s)
            return
        except subprocess.TimeoutExpired:
            continue
