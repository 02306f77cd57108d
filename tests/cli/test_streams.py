"""The command's own stdout and stderr failing (a closed descriptor, /dev/full, a pipe whose
reader left) cost no outputs and give no traceback; the exit status says what failed."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _command(tmp_path: Path, *extra: str, **kwargs) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    argv = [sys.executable, "-m", "mjconsensus", "run", "example3", "--summary", str(tmp_path / "s.json"), *extra]
    return subprocess.run(argv, cwd=tmp_path, env=env, timeout=120, **kwargs)


def _summary_written(tmp_path: Path) -> None:
    assert json.loads((tmp_path / "s.json").read_text())["status"] == "completed"


def test_stdout_on_a_full_device(tmp_path):
    with open("/dev/full", "w") as full:
        res = _command(tmp_path, stdout=full, stderr=subprocess.PIPE, text=True)
    assert res.returncode == 1
    assert (
        res.stderr
        == "mjconsensus: error: could not write to stdout (No space left on device); files were not affected\n"
    )
    _summary_written(tmp_path)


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


def test_stderr_on_a_full_device_still_gives_the_status(tmp_path):
    """A failed output is reported on stderr; if stderr cannot take it, the exit status still says so."""
    with open("/dev/full", "w") as full:
        res = _command(tmp_path, "--rrd", "/dev/full", stdout=subprocess.PIPE, stderr=full, text=True)
    assert res.returncode == 1
    assert "summary written to" in res.stdout
    _summary_written(tmp_path)


def test_both_streams_closed(tmp_path):
    def close_both():
        os.close(1)
        os.close(2)

    res = _command(tmp_path, preexec_fn=close_both)
    assert res.returncode == 1
    _summary_written(tmp_path)


def test_an_output_to_stdout_comes_in_order(tmp_path):
    """``--summary /dev/stdout``: the JSON is written as a stream, after the printed lines."""
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    res = subprocess.run(
        [sys.executable, "-m", "mjconsensus", "run", "example3", "--summary", "/dev/stdout"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 0, res.stderr
    head, _, rest = res.stdout.partition("{\n")
    body, _, tail = ("{\n" + rest).rpartition("}\n")
    assert head.startswith("example3 on reference: completed")
    assert json.loads(body + "}")["scenario"] == "example3"
    assert tail == "summary written to /dev/stdout\n"
