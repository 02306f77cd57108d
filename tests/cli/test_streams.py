"""The command's own stdout and stderr failing (a closed descriptor, /dev/full, a pipe whose
reader left) cost no outputs and give no traceback; the exit status says what failed."""

from __future__ import annotations

import errno
import io
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from mjconsensus._util.streams import GuardedStream

ROOT = Path(__file__).resolve().parents[2]


def _python(tmp_path: Path, *args: str, **kwargs) -> subprocess.CompletedProcess:
    """``python ARGS`` in ``tmp_path`` with this checkout's package first on the path."""
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run([sys.executable, *args], cwd=tmp_path, env=env, timeout=120, **kwargs)


def _command(tmp_path: Path, *extra: str, **kwargs) -> subprocess.CompletedProcess:
    return _python(
        tmp_path, "-m", "mjconsensus", "run", "example3", "--summary", str(tmp_path / "s.json"), *extra, **kwargs
    )


def _summary_written(tmp_path: Path) -> None:
    assert json.loads((tmp_path / "s.json").read_text())["status"] == "completed"


@pytest.mark.slow
def test_stdout_on_a_full_device(tmp_path):
    with open("/dev/full", "w") as full:
        res = _command(tmp_path, stdout=full, stderr=subprocess.PIPE, text=True)
    assert res.returncode == 1
    assert (
        res.stderr
        == "mjconsensus: error: could not write to stdout (No space left on device); files were not affected\n"
    )
    _summary_written(tmp_path)


@pytest.mark.slow
def test_stdout_a_pipe_whose_reader_has_gone(tmp_path):
    read, write = os.pipe()
    os.close(read)  # as `mjconsensus run ... | head -1` once head has exited
    try:
        res = _command(tmp_path, stdout=write, stderr=subprocess.PIPE, text=True)
    finally:
        os.close(write)
    assert res.returncode == 141  # as if killed by SIGPIPE, which a shell pipeline expects
    assert "Traceback" not in res.stderr and "Broken pipe" in res.stderr and res.stderr.count("\n") == 1
    _summary_written(tmp_path)


@pytest.mark.slow
def test_stdout_closed_and_no_output_file_takes_its_place(tmp_path):
    """With descriptor 1 closed, the next file opened would get it; ffmpeg (which inherits it)
    or a print would then write into an output. It is held on /dev/null instead."""
    res = _command(
        tmp_path, "--plot", str(tmp_path / "p.png"), stderr=subprocess.PIPE, text=True, preexec_fn=lambda: os.close(1)
    )
    assert res.returncode == 1
    assert res.stderr == (
        "mjconsensus: error: could not write to stdout (it was closed when the command started); "
        "files were not affected\n"
    )
    _summary_written(tmp_path)
    assert (tmp_path / "p.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_stderr_on_a_full_device_still_gives_the_status(tmp_path):
    """A failed output is reported on stderr; if stderr cannot take it, the exit status still says so."""
    with open("/dev/full", "w") as full:
        res = _command(tmp_path, "--rrd", "/dev/full", stdout=subprocess.PIPE, stderr=full, text=True)
    assert res.returncode == 1
    assert "summary written to" in res.stdout
    _summary_written(tmp_path)


@pytest.mark.slow
def test_both_streams_closed(tmp_path):
    def close_both():
        os.close(1)
        os.close(2)

    res = _command(tmp_path, preexec_fn=close_both)
    assert res.returncode == 1
    _summary_written(tmp_path)


@pytest.mark.slow
def test_an_output_to_stdout_comes_in_order(tmp_path):
    """``--summary /dev/stdout``: the JSON is written as a stream, after the printed lines."""
    res = _python(
        tmp_path, "-m", "mjconsensus", "run", "example3", "--summary", "/dev/stdout", capture_output=True, text=True
    )
    assert res.returncode == 0, res.stderr
    head, _, rest = res.stdout.partition("{\n")
    body, _, tail = ("{\n" + rest).rpartition("}\n")
    assert head.startswith("example3 on reference: completed")
    assert json.loads(body + "}")["scenario"] == "example3"
    assert tail == "summary written to /dev/stdout\n"


def test_a_wrapped_stream_closed_later_leaves_the_descriptors_alone(tmp_path):
    """The guard around a stream that is not the process's descriptor (pytest's capture, a
    StringIO) touches no descriptor, even when that stream is closed and the guard collected later."""
    script = (
        "import gc, io, os, sys\n"
        "from mjconsensus._util.streams import guarded_streams\n"
        "wrapped = io.TextIOWrapper(io.BytesIO())\n"
        "real, sys.stdout = sys.stdout, wrapped\n"
        "with guarded_streams() as streams:\n"
        "    print('into the buffer')\n"
        "sys.stdout = real\n"
        "wrapped.close()\n"
        "del streams\n"
        "gc.collect()\n"
        "print(os.readlink('/proc/self/fd/1'))\n"
    )
    with open(tmp_path / "out.txt", "w") as out:
        res = _python(tmp_path, "-c", script, stdout=out, stderr=subprocess.PIPE, text=True)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "out.txt").read_text() == f"{tmp_path / 'out.txt'}\n"


@pytest.mark.slow
def test_pytest_summary_survives_the_command_run_in_process(tmp_path):
    """Under pytest's capsys the command wraps the capture. A kept traceback holds the wrapper
    past the test; when it is collected after the capture was closed (here just before pytest's
    short summary, where the cycle collector may run), pytest's report must still reach the terminal."""
    (tmp_path / "conftest.py").write_text("import gc\n\ndef pytest_terminal_summary():\n    gc.collect()\n")
    (tmp_path / "test_inner.py").write_text(
        "import pytest\n"
        "from mjconsensus.cli import main\n\n"
        "def test_command(capsys):\n"
        "    with pytest.raises(SystemExit) as done:  # a cycle: the traceback holds this frame, and done\n"
        "        main(['--version'])\n"
        "    assert done.value.code == 0\n\n"
        "def test_after():\n"
        "    assert False, 'the failure pytest must report'\n"
    )
    res = _python(
        tmp_path, "-m", "pytest", "-q", "-p", "no:cacheprovider", "test_inner.py", capture_output=True, text=True
    )
    assert res.returncode == 1
    assert "short test summary info" in res.stdout and "1 failed, 1 passed" in res.stdout, res.stdout


def test_a_failure_holds_the_descriptor_on_dev_null_only_if_it_is_the_wrapped_streams(tmp_path):
    """What the BrokenPipeError handler and a failed write do: the descriptor of the wrapped file
    goes to /dev/null (so the interpreter's last flush succeeds); any other descriptor is kept."""
    with open(tmp_path / "own.txt", "w") as own, open(tmp_path / "other.txt", "w") as other:
        GuardedStream(io.StringIO(), "stdout", other.fileno()).fail(BrokenPipeError(errno.EPIPE, "Broken pipe"))
        assert os.readlink(f"/proc/self/fd/{other.fileno()}") == str(tmp_path / "other.txt")
        after_block = GuardedStream(own, "stdout", own.fileno())
        after_block.guarding = False
        after_block.fail(OSError(errno.ENOSPC, "No space left on device"))
        assert os.readlink(f"/proc/self/fd/{own.fileno()}") == str(tmp_path / "own.txt")
        guard = GuardedStream(own, "stdout", own.fileno())
        guard.fail(BrokenPipeError(errno.EPIPE, "Broken pipe"))
        assert os.readlink(f"/proc/self/fd/{own.fileno()}") == os.devnull
        assert guard.failure is not None and guard.failure.errno == errno.EPIPE


def _default_stop_signals() -> None:
    """``preexec_fn``: SIGINT, SIGTERM and SIGHUP at their defaults (a shell without job control
    or ``nohup`` may have started the suite with some ignored, and a child inherits that)."""
    for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(s, signal.SIG_DFL)


@pytest.mark.parametrize(("name", "status"), [("SIGINT", 130), ("SIGTERM", 143), ("SIGHUP", 129)])
def test_a_stop_signal_while_the_command_loads_is_one_line(tmp_path, name, status):
    """A real signal, sent to itself as the command's modules are imported (a Ctrl-C, a kill or a
    closed terminal in the first half second): one line and 128 + the signal's number, as the
    console script runs it (its import line first), not a traceback or a silent death."""
    script = (
        "import os, signal, sys\n"
        "class Stop:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'mjconsensus.cli.app':\n"
        f"            os.kill(os.getpid(), signal.{name})\n"
        "        return None\n"
        "sys.meta_path.insert(0, Stop())\n"
        "from mjconsensus.cli import main\n"
        "sys.exit(main(['run', 'example1']))\n"
    )
    res = _python(tmp_path, "-c", script, capture_output=True, text=True, preexec_fn=_default_stop_signals)
    assert res.stderr == f"mjconsensus: stopped by {name} before the command started; nothing was done\n"
    assert res.returncode == status
    assert res.stdout == ""


@pytest.mark.parametrize(("name", "status"), [("SIGTERM", 143), ("SIGHUP", 129)])
@pytest.mark.slow
def test_a_stop_signal_between_loading_and_the_commands_handlers_is_one_line(tmp_path, name, status):
    """The same signal once the command runs but before its own handlers: as ``sweep`` imports
    its modules (pyarrow and the sweep's code, about 0.1 s): one line and 128 + the number (it
    killed the process silently there)."""
    (tmp_path / "s.toml").write_text('base = "example1"\n[grid]\nduration = [0.01, 0.02]\n')
    script = (
        "import os, signal, sys\n"
        "class Stop:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'mjconsensus.studies.sweep_run':\n"
        f"            os.kill(os.getpid(), signal.{name})\n"
        "        return None\n"
        "from mjconsensus.cli import main\n"
        "import mjconsensus.cli.app\n"
        "sys.meta_path.insert(0, Stop())\n"
        "sys.exit(main(['sweep', 's.toml', '--out', 'r.parquet', '--workers', '1']))\n"
    )
    res = _python(tmp_path, "-c", script, capture_output=True, text=True, preexec_fn=_default_stop_signals)
    assert (res.returncode, res.stderr) == (status, f"mjconsensus: stopped by {name}\n")
    assert res.stdout == "" and sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]
