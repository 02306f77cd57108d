"""Stop signals as a flag, the guarded stdout/stderr, and the memory this process may use."""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys

import pytest

from mjconsensus._util.signals import EXIT_STATUS, StopNow, ctrl_c_flag, shielded, stop_requests
from mjconsensus._util.streams import GuardedStream
from mjconsensus._util.sysmem import memory_limit, physical_memory


def _spin():
    for _ in range(1000):  # Python runs a signal handler at the next bytecode boundary
        pass


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_the_first_signal_is_a_request_the_second_stops_at_once(sig):
    with stop_requests() as stop:
        os.kill(os.getpid(), sig)
        _spin()
        assert stop() and stop.signum == sig and stop.exit_status == EXIT_STATUS[sig] == 128 + sig
        with pytest.raises(StopNow) as e:
            os.kill(os.getpid(), sig)
            _spin()
        assert e.value.signum == sig and isinstance(e.value, KeyboardInterrupt)
    assert signal.getsignal(sig) is (signal.default_int_handler if sig == signal.SIGINT else signal.SIG_DFL)


def test_a_shielded_block_ends_before_the_second_signal_stops_it():
    done = []
    with stop_requests(), pytest.raises(StopNow):
        os.kill(os.getpid(), signal.SIGTERM)
        with shielded():
            os.kill(os.getpid(), signal.SIGTERM)
            _spin()
            done.append("the block went on")
    assert done == ["the block went on"]


def test_loops_inside_see_every_stop_signal():
    """The engines' ctrl_c_flag sees SIGTERM too while the command's stop_requests is active."""
    with stop_requests(), ctrl_c_flag() as pressed:
        os.kill(os.getpid(), signal.SIGTERM)
        _spin()
        assert pressed()


def test_an_ignored_signal_stays_ignored():
    """As under nohup: SIGHUP ignored before stays ignored (no handler of ours is put in)."""
    previous = signal.signal(signal.SIGHUP, signal.SIG_IGN)
    try:
        with stop_requests() as stop:
            os.kill(os.getpid(), signal.SIGHUP)
            _spin()
            assert not stop()
        assert signal.getsignal(signal.SIGHUP) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGHUP, previous)


class _Broken:
    """A stream on descriptor ``fd`` whose writes fail as a closed pipe's do."""

    def __init__(self, fd: int):
        self.fd = fd

    def fileno(self) -> int:
        return self.fd

    def write(self, text):
        raise BrokenPipeError(errno.EPIPE, "Broken pipe")

    def flush(self):
        raise BrokenPipeError(errno.EPIPE, "Broken pipe")


def test_a_failing_stream_records_the_failure_and_drops_the_text():
    read, write = os.pipe()  # the stream's own descriptor: the guard points it at /dev/null after the failure
    try:
        s = GuardedStream(_Broken(write), "stdout", write)
        assert s.write("hello\n") == 6 and s.failure.errno == errno.EPIPE
        s.write("more")
        s.flush()
        os.write(write, b"to /dev/null now")
        os.close(write)
        assert os.read(read, 100) == b""
    finally:
        os.close(read)


def test_memory_limit_sees_ulimit_v():
    """Under ``ulimit -v`` the limit is the address space left, well under the physical memory."""
    code = (
        "import resource; resource.setrlimit(resource.RLIMIT_AS, (3 * 2**30, resource.RLIM_INFINITY)); "
        "from mjconsensus._util.sysmem import memory_limit; print(memory_limit())"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert 0 < int(out) < 3 * 2**30
    assert memory_limit() <= physical_memory()


def test_a_wait_on_a_peer_after_a_stop_is_a_short_grace_and_a_wait_on_an_output_is_not():
    """After a stop signal a viewer that answers still takes the data (a short call returns), one
    that does not holds the command at most PEER_GRACE_S (it was the whole 10 s wait, three times
    over, and with a recording file for ever); a wait on an output being finished is not cut."""
    import time

    from mjconsensus._util.signals import PEER_GRACE_S, bounded_call

    with stop_requests():
        os.kill(os.getpid(), signal.SIGTERM)  # the first signal: a request, recorded
        assert bounded_call(lambda: time.sleep(0.01), 60, peer=True)  # an answering peer: done
        t0 = time.monotonic()
        assert not bounded_call(lambda: time.sleep(30), 60, peer=True)  # a silent one: given up
        assert time.monotonic() - t0 < 30  # well before the call's end (the grace, PEER_GRACE_S)
        assert PEER_GRACE_S <= 1
        assert bounded_call(lambda: time.sleep(0.3), 60, interruptible=False)  # an output: finished
