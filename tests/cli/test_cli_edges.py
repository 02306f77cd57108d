"""Output paths at the edges (folders, names the OS rejects, pipes, devices, sockets), the
durations of less than a step, MUJOCO_GL, and the compiled controller's cache."""

from __future__ import annotations

import json
import os
import socket
import threading
import time

import pytest
from ci_requirements import require_native
from scenario_texts import CHAIN
from test_cli_core import assert_one_line_error

from mjconsensus._util import gl
from mjconsensus.cli import main
from mjconsensus.simulation import runner


@pytest.fixture
def no_run(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("the simulation ran")

    monkeypatch.setattr(runner, "run_request", refuse)  # what mc.run and the command call


@pytest.mark.parametrize("flag", ["--summary", "--rrd", "--plot", "--video"])
@pytest.mark.parametrize("path", ["out/", "out/.", ".."])
def test_a_path_naming_a_folder_is_never_a_file(flag, path, tmp_path, capsys, monkeypatch, no_run):
    monkeypatch.chdir(tmp_path)
    code = main(["run", "example1", "--duration", "0.1", flag, path])
    assert_one_line_error(capsys, code, f"argument {flag}: expected a file name, got {path!r}, which names a folder")
    assert list(tmp_path.iterdir()) == []


def test_bench_json_naming_a_folder_is_refused(capsys, monkeypatch):
    from mjconsensus.studies import bench

    monkeypatch.setattr(bench, "run_bench", lambda **kw: pytest.fail("the benchmark ran"))
    assert_one_line_error(capsys, main(["bench", "--json", "results/", "--quiet"]), "argument --json", "names a folder")


def test_the_writers_refuse_a_path_naming_a_folder(tmp_path):
    import mjconsensus as mc

    res = mc.run(mc.load("example3"))
    with pytest.raises(IsADirectoryError, match="names a folder"):
        mc.write_summary(res, str(tmp_path / "out") + "/")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "make, needle",
    [
        (lambda d: d / ("a" * 300 + ".json"), "File name too long"),
        (lambda d: d / ("b" * 300) / "s.json", "File name too long"),
        (lambda d: d / "loop" / "s.json", "Too many levels of symbolic links"),
    ],
    ids=["long name", "long folder", "link loop"],
)
def test_an_os_error_while_checking_a_path_is_one_line(make, needle, tmp_path, capsys, no_run):
    (tmp_path / "loop").symlink_to(tmp_path / "loop")
    path = make(tmp_path)
    assert_one_line_error(capsys, main(["run", "example3", "--summary", str(path)]), "the summary", needle)


def test_a_nul_character_in_a_file_s_output_path_is_one_line(tmp_path, capsys, no_run):
    path = tmp_path / "s.toml"
    path.write_text(CHAIN + '\n[outputs]\nsummary = "a\\u0000b.json"\n')
    err = assert_one_line_error(capsys, main(["run", str(path)]), "cannot write the summary to 'a\\x00b.json'")
    assert "a path cannot hold a NUL character" in err


def test_an_os_error_on_the_scenario_path_is_one_line(capsys):
    assert_one_line_error(capsys, main(["run", "x" * 300]), "cannot read the scenario file: File name too long")


def test_a_refused_run_leaves_no_folders(tmp_path, capsys, no_run):
    """The checks make no folders: the summary's new folders pass, the recording's path is
    refused after them, and nothing is left behind."""
    target = tmp_path / "a" / "b" / "s.json"
    code = main(["run", "example3", "--summary", str(target), "--rrd", "/proc/mjconsensus-test.rrd"])
    assert_one_line_error(capsys, code, "cannot write the rrd to /proc/mjconsensus-test.rrd")
    assert list(tmp_path.iterdir()) == []


def test_a_socket_is_refused_before_the_run(tmp_path, capsys, no_run):
    path = tmp_path / "s.sock"
    with socket.socket(socket.AF_UNIX) as s:
        s.bind(str(path))
        code = main(["run", "example3", "--summary", str(path)])
    assert_one_line_error(capsys, code, f"summary path {path} is a socket")


@pytest.mark.slow
def test_a_pipe_is_written_as_a_stream(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("MJCONSENSUS_STREAM_WAIT", "5")
    fifo = tmp_path / "summary.pipe"
    os.mkfifo(fifo)
    got = []

    def read_later():
        time.sleep(0.3)  # the reader comes after the run has started writing: the writer waits for it
        with open(fifo, "rb") as f:
            got.append(f.read())

    reader = threading.Thread(target=read_later)
    reader.start()
    assert main(["run", "example3", "--summary", str(fifo), "--plot", str(tmp_path / "p.png")]) == 0
    reader.join()
    assert json.loads(got[0])["scenario"] == "example3"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.png", "summary.pipe"]


def test_a_pipe_without_a_reader_is_given_up_after_the_wait(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("MJCONSENSUS_STREAM_WAIT", "0.5")
    fifo = tmp_path / "summary.pipe"
    os.mkfifo(fifo)
    code = main(["run", "example3", "--summary", str(fifo), "--rrd", str(tmp_path / "r.rrd")])
    assert code == 1  # given up after the wait the message names (0.5 s, not the default 10 s)
    out, err = capsys.readouterr()
    assert err == (
        f"mjconsensus: error: could not write the summary to {fifo}: no process opened the pipe for reading within 0.5 s\n"
    )
    assert "rrd written to" in out and (tmp_path / "r.rrd").stat().st_size > 0


def test_a_full_device_is_a_failed_output_not_a_failed_run(tmp_path, capsys):
    code = main(["run", "example3", "--summary", "/dev/full", "--plot", str(tmp_path / "p.png")])
    out, err = capsys.readouterr()
    assert code == 1
    assert err == "mjconsensus: error: could not write the summary to /dev/full: No space left on device\n"
    assert "plot written to" in out


def test_a_duration_shorter_than_one_step_is_refused_on_the_command_line(capsys, no_run):
    code = main(["run", "example2", "--duration", "1e-12"])
    assert_one_line_error(
        capsys, code, "--duration 1e-12: expected a whole number of steps of dt = 0.01 s, at least one"
    )


def test_run_refuses_a_duration_shorter_than_one_step():
    import mjconsensus as mc

    with pytest.raises(ValueError, match="shorter than one step of dt = 0.01"):
        mc.run(mc.load("example2"), duration=1e-12)


@pytest.mark.parametrize("value", ["foo", "glx", "EGL", "egl "])
def test_a_mujoco_gl_value_mujoco_rejects_is_one_line(value, capsys, monkeypatch, no_run):
    monkeypatch.setenv("MUJOCO_GL", value)
    err = assert_one_line_error(capsys, main(["run", "example1", "--duration", "0.1"]), f"MUJOCO_GL={value!r}")
    assert "expected egl" in err and "osmesa" in err and "glfw" in err


def test_mujoco_gl_does_not_matter_to_runs_without_mujoco(capsys, monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "foo")
    assert main(["run", "example3"]) == 0


def test_the_accepted_mujoco_gl_values_are_what_dm_control_and_mujoco_accept():
    from dm_control._render import constants

    dm = {v for names in (constants.OSMESA, constants.GLFW, constants.EGL, constants.NO_RENDERER) for v in names}
    assert set(gl.GL_CHOICES) | {""} == dm  # dm_control compares exactly; mujoco lower-cases, a superset on Linux


@pytest.mark.slow
def test_a_corrupt_cached_controller_is_rebuilt(tmp_path, monkeypatch):
    from mjconsensus.simulation import native

    require_native()
    monkeypatch.setenv("MJCONSENSUS_CACHE", str(tmp_path))
    built = native._build()
    good = built.read_bytes()
    built.write_bytes(good[: len(good) // 2])  # a truncated file, as a full disk or a crash leaves
    monkeypatch.setattr(native, "_LIB", None)  # as a new process would start
    monkeypatch.setattr(native, "_LIB_ERROR", None)
    lib = native.load_library()
    assert built.read_bytes() == good and lib.mjc_ctx_size() > 0
