"""Fault injection: a run interrupted or failing at any moment keeps what it finished, and no
destination ever holds a partial file (docs/promises.md).

Signals are real: ``tests/support/fault_run.py`` runs the command in a subprocess and, at the
chosen moment (the n-th call of a named function), the process sends itself SIGINT, SIGTERM or
SIGHUP, so the handler runs exactly there, as for a signal from outside arriving then. Write
failures are real too where they can be (a file size limit, EFBIG; ``/dev/full``, ENOSPC) and
injected in-process where they cannot (an ``OSError`` part way through a write or at fsync).

After each fault the same checks (:func:`check_destinations`): the documented exit status;
every destination holds either its previous content or a complete, valid new file (JSON parsed,
the recording read back, the image decoded, the MP4's frames counted); the outputs the command
says it wrote are exactly the new ones; no temporary file is left (beside the outputs or in the
system's temporary folder); nothing else new exists.
"""

from __future__ import annotations

import errno
import json
import os
import resource
import signal
import subprocess
import sys
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest
from process_limits import NO_BYTECODE, wait_until_cpu
from rrd_reader import Recording

from mjconsensus._util import files
from mjconsensus.cli import main

ROOT = Path(__file__).resolve().parents[2]
FAULT_RUN = ROOT / "tests" / "support" / "fault_run.py"
OLD = {"summary": b'{"old": "summary"}\n', "rrd": b"old recording", "plot": b"old plot", "video": b"old video"}
NAMES = {"summary": "s.json", "rrd": "r.rrd", "plot": "p.png", "video": "v.mp4"}
STATUS = {"INT": 130, "TERM": 143, "HUP": 129}
WORDS = {"summary": "summary", "rrd": "recording", "plot": "plot", "video": "video"}


def _env(tmp_path: Path) -> dict[str, str]:
    systmp = tmp_path / "systmp"
    systmp.mkdir(exist_ok=True)
    return dict(
        os.environ,
        PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""),
        TMPDIR=str(systmp),  # the command's own temporary files must be gone afterwards too
        MJCONSENSUS_STREAM_WAIT="1",
    )


def _prepare(tmp_path: Path, kinds) -> tuple[Path, dict[str, Path], list[str]]:
    """An output folder whose destinations already hold old content, and the options naming them."""
    out = tmp_path / "out"
    out.mkdir()
    dest = {kind: out / NAMES[kind] for kind in kinds}
    for kind, path in dest.items():
        path.write_bytes(OLD[kind])
    flag = {"summary": "--summary", "rrd": "--rrd", "plot": "--plot", "video": "--video"}
    return out, dest, [a for kind, path in dest.items() for a in (flag[kind], str(path))]


def _run(tmp_path, faults: list[str], argv: list[str], env=None, **kwargs) -> subprocess.CompletedProcess:
    cmd = [sys.executable, str(FAULT_RUN), *faults, "--", *argv]
    env = {**_env(tmp_path), **(env or {})}
    return subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=180, **kwargs)


def _valid(kind: str, path: Path, summary: dict | None, every_sample: bool) -> None:
    """Raise unless ``path`` is a complete file of its kind (consistent with the summary, if new)."""
    if kind == "summary":
        s = json.loads(path.read_text())
        assert {"status", "steps", "final_state"} <= set(s)
    elif kind == "rrd":
        rec = Recording(path)
        assert "topology/graph" in rec.entities
        if summary is not None and every_sample:
            series = "arms/arm_1/q_link" if "final_q_link" in summary else "agents/agent_1/u"
            timeline = "step" if summary["dt"] == 1 and "final_q_link" not in summary else "time"
            assert len(rec.scalars(series, timeline)[0]) == summary["steps"] + 1
    elif kind == "plot":
        img = iio.imread(path)
        assert img.ndim == 3 and img.shape[0] > 100
    else:
        frames = iio.imread(path)
        assert frames.ndim == 4 and frames.shape[0] >= 1


def check_destinations(
    out: Path, dest: dict[str, Path], written: set[str], tmp_path: Path, *, every_sample: bool = True
) -> dict | None:
    """The promise after any fault; ``written`` is what the command said it wrote (``every_sample``:
    the recording has every sample, so as many as the summary's steps + 1)."""
    new = {kind for kind, path in dest.items() if path.read_bytes() != OLD[kind]}
    assert new == written, f"changed {sorted(new)}, reported written {sorted(written)}"
    summary = json.loads(dest["summary"].read_text()) if "summary" in new else None
    for kind in new:
        _valid(kind, dest[kind], summary, every_sample)
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in dest.values())  # no temporaries
    assert list((tmp_path / "systmp").iterdir()) == []
    return summary


def _written(stdout: str) -> set[str]:
    return {line.split(" written to ")[0] for line in stdout.splitlines() if " written to " in line}


def _last_line(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert lines and "Traceback" not in stderr, stderr
    return lines[-1]


# (faults, expected status, outputs the command keeps) for `run example3 --summary --rrd [--plot]`.
EXAMPLE3_MOMENTS = {
    "INT while stepping (step 40)": (["mjconsensus.simulation.reference:discrete_observer_feedback#41=INT"], 130),
    "TERM after stepping, as the results are summarised": (["mjconsensus.outputs.summary:summary=TERM"], 143),
    "HUP while the summary is written": (["mjconsensus._util.files:_write_all=HUP"], 129),
    "INT twice while the recording is encoded": (
        ["mjconsensus.outputs.recording:Recorder._send_switches=INT"] * 2,
        130,
    ),
    "TERM twice as the summary is renamed into place": (["os:replace=TERM"] * 2, 143),
    "HUP twice while the figure is drawn": (["matplotlib.figure:Figure.savefig=HUP"] * 2, 129),
}


@pytest.mark.parametrize("moment", list(EXAMPLE3_MOMENTS))
@pytest.mark.slow
def test_a_signal_at_any_moment_keeps_what_was_finished(moment, tmp_path):
    faults, status = EXAMPLE3_MOMENTS[moment]
    kinds = ("summary", "rrd", "plot") if "figure" in moment else ("summary", "rrd")
    out, dest, options = _prepare(tmp_path, kinds)
    res = _run(tmp_path, faults, ["run", "example3", *options])
    assert res.returncode == status, res.stderr
    line = _last_line(res.stderr)
    name = {130: "SIGINT", 143: "SIGTERM", 129: "SIGHUP"}[status]
    assert res.stderr.count("\n") == 1 and line.startswith(f"mjconsensus: stopped by {name} ")
    written = _written(res.stdout)
    summary = check_destinations(out, dest, written, tmp_path)
    assert "summary" in written  # written first, before any of these moments could stop the rest
    for kind in written:
        assert f"the {WORDS[kind]} ({dest[kind]})" in line
    if len(faults) == 1:  # one signal: everything is written
        assert written == set(kinds)
    else:  # a second signal: the output in progress and the rest are not, and the message says so
        assert "not written (a second signal)" in line
        assert all(WORDS[k] in line.split("not written")[1] for k in set(kinds) - written)
    if "while stepping" in moment:
        assert summary["status"] == "interrupted" and summary["steps"] == 40 and "at step 40" in line
    else:
        assert summary["status"] == "completed" and summary["steps"] == 160
    if "renamed" in moment:  # the second signal waited for the rename: the summary is complete and kept
        assert written == {"summary"}


@pytest.mark.slow
def test_mujoco_signals_while_assembling_and_inside_ffmpeg(tmp_path):
    """MuJoCo with every output. INT as the results are assembled: the run is complete, and the
    video's rendering stops after its first frame (the MP4 is written with that frame). INT
    again inside ffmpeg, encoding the recording's copy of the video: ffmpeg is killed, the
    recording and the figure stay as they were."""
    out, dest, options = _prepare(tmp_path, ("summary", "video", "rrd", "plot"))
    faults = [
        "mjconsensus.simulation.mujoco_engine:_trajectory=INT",
        "mjconsensus.outputs.video:_ffmpeg_encode#2=INT",  # the first encodes the MP4, the second the recording's
    ]
    res = _run(tmp_path, faults, ["run", "example1", "--duration", "0.3", "--video-fps", "10", *options])
    assert res.returncode == 130, res.stderr
    line = _last_line(res.stderr)
    assert line.startswith("mjconsensus: stopped by SIGINT after the run; kept the summary")
    assert f"the video ({dest['video']}; the video has the first 1 of 4 frames (up to t = 0 s))" in line
    assert "not written (a second signal): recording, plot" in line
    summary = check_destinations(out, dest, _written(res.stdout), tmp_path)
    assert _written(res.stdout) == {"summary", "video"} and summary["steps"] == 300
    assert iio.imread(dest["video"]).shape[0] == 1


@pytest.mark.slow
def test_sigterm_from_outside_while_stepping_keeps_every_output(tmp_path):
    """A plain `mjconsensus run`, stopped by `kill` (as `timeout` does) while it steps a long run."""
    out, dest, options = _prepare(tmp_path, ("summary", "rrd"))
    env = _env(tmp_path)
    argv = [sys.executable, "-m", "mjconsensus", "run", "example1", "--duration", "600", "--rrd-max-rate", "10"]
    proc = subprocess.Popen([*argv, *options], cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    wait_until_cpu(proc, 2.0)  # start-up with a recording takes about 1.1 s of CPU, the 600 s of stepping about 20 s
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = (s.decode() for s in proc.communicate(timeout=120))
    assert proc.returncode == 143, stderr
    line = _last_line(stderr)
    assert line.startswith("mjconsensus: stopped by SIGTERM at t = ")
    summary = check_destinations(out, dest, _written(stdout), tmp_path, every_sample=False)
    assert _written(stdout) == {"summary", "rrd"}
    assert summary["status"] == "interrupted" and 0 < summary["time_reached"] < 600


@pytest.mark.slow
def test_sigkill_before_writing_leaves_no_folders(tmp_path):
    """The checks before the run make no folders, so a run killed outright leaves nothing behind."""
    target = tmp_path / "new" / "deeper" / "s.json"
    argv = [sys.executable, "-m", "mjconsensus", "run", "example1", "--duration", "600", "--summary", str(target)]
    proc = subprocess.Popen(argv, cwd=tmp_path, env=_env(tmp_path), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    wait_until_cpu(proc, 1.5)  # past the checks (about 0.5 s of CPU), stepping
    proc.kill()
    proc.wait(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    assert sorted(p.name for p in tmp_path.iterdir()) == ["systmp"]


def _limit_file_size(limit: int):
    def preexec():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, resource.RLIM_INFINITY))

    return preexec


@pytest.mark.slow
def test_a_file_size_limit_fails_each_large_output_alone(tmp_path):
    """``ulimit -f``: writes beyond 4 KiB fail with EFBIG (real, from the kernel; ffmpeg's too).

    The summary (2 KiB) is written; the recording, figure and video cannot be, and each is
    reported in one line naming its path and the reason; exit status 1; their old files stay.
    """
    out, dest, options = _prepare(tmp_path, ("summary", "video", "rrd", "plot"))
    fresh = out / "fresh" / "r.rrd"  # the recording into a new folder: it is removed with the failed file
    options[options.index(str(dest["rrd"]))] = str(fresh)
    argv = ["run", "example1", "--duration", "0.2", "--video-fps", "10", *options]
    res = _run(tmp_path, [], argv, preexec_fn=_limit_file_size(4096), env=NO_BYTECODE)
    assert res.returncode == 1, res.stderr
    errors = res.stderr.strip().splitlines()
    assert "Traceback" not in res.stderr and len(errors) == 3, res.stderr
    for kind, line in zip(("video", "rrd", "plot"), errors):
        assert line.startswith(
            f"mjconsensus: error: could not write the {kind} to {fresh if kind == 'rrd' else dest[kind]}: "
        )
        assert "File too large" in line
    assert not fresh.parent.exists()
    assert check_destinations(out, dest, _written(res.stdout), tmp_path)["status"] == "completed"
    assert _written(res.stdout) == {"summary"}


def _fail_part_way(code: int):
    """``_write_all`` that writes half of the data, then fails as a full disk would."""
    real = files._write_all

    def write_half(fd, data):
        real(fd, bytes(data)[: len(data) // 2])
        raise OSError(code, os.strerror(code))

    return write_half


@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EIO])
@pytest.mark.slow
def test_a_write_failing_part_way_leaves_the_old_file(code, tmp_path, capsys, monkeypatch):
    out, dest, options = _prepare(tmp_path, ("summary", "rrd", "plot"))
    monkeypatch.setattr(files, "_write_all", _fail_part_way(code))  # the summary and the recording
    monkeypatch.setenv("TMPDIR", str(tmp_path / "systmp"))
    (tmp_path / "systmp").mkdir()
    assert main(["run", "example3", *options]) == 1
    stdout, stderr = capsys.readouterr()
    reason = os.strerror(code)
    assert stderr.splitlines() == [
        f"mjconsensus: error: could not write the summary to {dest['summary']}: {reason}",
        f"mjconsensus: error: could not write the rrd to {dest['rrd']}: {reason}",
    ]
    check_destinations(out, dest, _written(stdout), tmp_path)
    assert _written(stdout) == {"plot"}


def test_fsync_failing_keeps_the_old_file(tmp_path, capsys, monkeypatch):
    """A delayed write error (EIO at fsync, as NFS or a failing disk report it) is a failed write."""
    out, dest, options = _prepare(tmp_path, ("summary", "rrd"))
    real = os.fsync
    calls = []

    def fsync_fails_for_the_recording(fd):
        calls.append(fd)
        if len(calls) == 3:  # the summary's file, its folder, then the recording's file
            raise OSError(errno.EIO, os.strerror(errno.EIO))
        return real(fd)

    monkeypatch.setattr(os, "fsync", fsync_fails_for_the_recording)
    (tmp_path / "systmp").mkdir()
    assert main(["run", "example3", *options]) == 1
    stdout, stderr = capsys.readouterr()
    assert stderr == f"mjconsensus: error: could not write the rrd to {dest['rrd']}: Input/output error\n"
    check_destinations(out, dest, _written(stdout), tmp_path)


def test_out_of_memory_after_stepping_keeps_the_summary(tmp_path, capsys, monkeypatch):
    """The results of a finished MuJoCo run need 3.5 times the memory of its stepping; if that
    fails, the summary of the final state is still written, and the command says so."""
    from mjconsensus.simulation import mujoco_engine

    out, dest, options = _prepare(tmp_path, ("summary", "rrd", "plot"))
    assert main(["run", "example1", "--duration", "0.2", "--summary", str(tmp_path / "full.json")]) == 0
    full = json.loads((tmp_path / "full.json").read_text())
    capsys.readouterr()
    real = mujoco_engine._trajectory

    def out_of_memory_for_all_samples(world, scenario, plan, records, rows, *args, **kwargs):
        if len(np.arange(len(records.u))[rows]) > 2:  # every sample, not the first and last only
            raise MemoryError("Unable to allocate 74.5 GiB for an array")
        return real(world, scenario, plan, records, rows, *args, **kwargs)

    monkeypatch.setattr(mujoco_engine, "_trajectory", out_of_memory_for_all_samples)
    (tmp_path / "systmp").mkdir()
    assert main(["run", "example1", "--duration", "0.2", *options]) == 1
    stdout, stderr = capsys.readouterr()
    lines = stderr.splitlines()
    assert lines[0].startswith("mjconsensus: error: out of memory assembling the results of 200 steps")
    assert "the summary has the final state only" in lines[0] and len(lines) == 3
    check_destinations(out, dest, _written(stdout), tmp_path)
    s = json.loads(dest["summary"].read_text())
    assert s["steps"] == 200 and s["time_to_agreement_s"] is None and "out_of_memory" in s
    for key in ("final_q_link", "final_q_rotor", "final_state", "spread", "time_reached"):
        assert s[key] == full[key]  # the same run: MuJoCo is deterministic
    assert np.isfinite(s["spread_q_link"])


@pytest.mark.slow
def test_compare_fails_each_output_alone(tmp_path):
    """``mjconsensus compare``: a file size limit stops the figure but not the JSON, and
    ``/dev/full`` the JSON but not the figure; one line each, exit status 1, the old file stays."""
    out = tmp_path / "out"
    out.mkdir()
    plot, js = out / "c.png", out / "c.json"
    plot.write_bytes(OLD["plot"])
    js.write_bytes(b'{"old": "results"}\n')
    argv = ["compare", "--duration", "0.2", "--dt", "0.004", "0.002", "--integrators", "RK4", "--quiet"]
    res = _run(
        tmp_path,
        [],
        [*argv, "--plot", str(plot), "--json", str(js)],
        preexec_fn=_limit_file_size(4096),
        env=NO_BYTECODE,
    )
    assert res.returncode == 1, res.stderr
    assert _last_line(res.stderr).startswith(f"mjconsensus: error: could not write the plot to {plot}: File too large")
    assert res.stderr.count("\n") == 1 and _written(res.stdout) == {"results"}
    assert plot.read_bytes() == OLD["plot"] and [c["dt"] for c in json.loads(js.read_text())["cases"]] == [0.004, 0.002]
    res = _run(tmp_path, [], [*argv, "--plot", str(plot), "--json", "/dev/full"])
    assert res.returncode == 1, res.stderr
    assert res.stderr == "mjconsensus: error: could not write the results to /dev/full: No space left on device\n"
    assert _written(res.stdout) == {"plot"} and iio.imread(plot).ndim == 3
    assert sorted(p.name for p in out.iterdir()) == ["c.json", "c.png"] and list((tmp_path / "systmp").iterdir()) == []
