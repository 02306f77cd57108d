"""``mjconsensus run --connect / --spawn / --serve-web``: real rerun processes, real ports, a real browser.

Each command runs in its own process, as a user runs it, so its stderr is exactly what a user
sees (rerun's own log lines must not be there). Servers and viewers are ``rerun`` binaries
started here on free ports and stopped again by their process ids.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from cli_checks import assert_one_line_error
from rrd_reader import Recording, row_counts

from mjconsensus.cli import main
from mjconsensus.outputs.live import _free_port, _settle, local_grpc_server, rerun_binary

RUN = [sys.executable, "-m", "mjconsensus", "run", "example1", "--duration", "3", "--no-progress"]


def _run(args, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(RUN + args, capture_output=True, text=True, timeout=300, **kw)


def test_connect_streams_the_run_to_a_running_server(tmp_path):
    saved, rrd, summary = tmp_path / "server.rrd", tmp_path / "run.rrd", tmp_path / "s.json"
    with local_grpc_server(save=saved) as url:
        p = _run(["--connect", url, "--rrd", str(rrd), "--summary", str(summary)])
    assert p.returncode == 0, p.stderr
    assert p.stderr == ""  # nothing from rerun
    assert f"streaming to {url}" in p.stdout and f"rrd written to {rrd}" in p.stdout
    assert json.loads(summary.read_text())["status"] == "completed"
    assert row_counts(saved) == row_counts(rrd)
    assert row_counts(saved)["arms/arm_1/q_link"] == 3001 + 1


def test_a_refused_or_malformed_url_is_a_one_line_error_before_the_run(tmp_path, capsys):
    port = _free_port()  # nothing listens there
    summary = tmp_path / "out" / "s.json"
    code = main(
        ["run", "example1", "--duration", "1", "--connect", f"rerun+http://127.0.0.1:{port}/proxy"]
        + ["--summary", str(summary)]
    )
    assert_one_line_error(capsys, code, f"--connect rerun+http://127.0.0.1:{port}/proxy: cannot reach", "refused")
    assert not summary.exists() and not summary.parent.exists()  # refused before anything ran or was written
    code = main(["run", "example1", "--duration", "1", "--connect", "localhost:9876"])
    assert_one_line_error(capsys, code, "expected rerun+http://HOST:PORT/proxy")


def test_spawn_without_a_display_and_a_busy_web_port_are_one_line_errors(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    code = main(["run", "example1", "--duration", "1", "--spawn"])
    assert_one_line_error(capsys, code, "--spawn", "no display", "--serve-web")
    with socket.socket() as busy:
        busy.bind(("0.0.0.0", 0))
        busy.listen()
        port = busy.getsockname()[1]
        code = main(["run", "example1", "--duration", "1", "--serve-web", str(port)])
        assert_one_line_error(capsys, code, f"--serve-web {port}: the port is in use")
    code = main(["run", "example1", "--duration", "1", "--serve-web", "70000"])
    assert_one_line_error(capsys, code, "expected a port number 1..65535")


def test_spawn_starts_a_viewer_and_streams_into_it(tmp_path):
    """``rerun`` on PATH is, here, a script that starts the real binary as a gRPC server (no
    window: there is no screen) on the port the viewer would listen on, saving what it gets."""
    saved, pidfile, port = tmp_path / "viewer.rrd", tmp_path / "viewer.pid", _free_port()
    fake = tmp_path / "bin" / "rerun"
    fake.parent.mkdir()
    fake.write_text(
        "#!/bin/sh\n"
        f'case "$1" in --version) exec "{rerun_binary()}" "$@";; esac\n'  # rerun checks the viewer's version first
        'port=9876\nfor a in "$@"; do case "$a" in --port=*) port="${a#--port=}";; esac; done\n'
        'echo $$ > "$MJC_PIDFILE"\n'
        # no window (there is no screen) and none of the command's output pipes: it outlives the command
        f'exec "{rerun_binary()}" --serve-grpc --port "$port" --save "$MJC_SAVE" </dev/null >/dev/null 2>&1\n'
    )
    fake.chmod(0o755)
    env = dict(
        os.environ,
        PATH=f"{fake.parent}{os.pathsep}{os.environ['PATH']}",
        DISPLAY=os.environ.get("DISPLAY", ":99"),
        MJC_PIDFILE=str(pidfile),
        MJC_SAVE=str(saved),
    )
    try:
        p = _run(["--spawn", str(port), "--rrd", str(tmp_path / "run.rrd")], env=env)
        assert p.returncode == 0, p.stderr
        assert p.stderr == ""
        assert f"streaming to the rerun viewer at rerun+http://127.0.0.1:{port}/proxy" in p.stdout
        _settle(saved, 20.0)
    finally:
        if pidfile.exists():  # the viewer outlives the command, as a user's window does
            _stop_pid(int(pidfile.read_text()))
    assert row_counts(saved) == row_counts(tmp_path / "run.rrd")


def _stop_pid(pid: int) -> None:
    for sig in (signal.SIGINT, signal.SIGKILL):
        try:
            os.kill(pid, sig)
        except ProcessLookupError:
            return
        for _ in range(100):
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                return
            time.sleep(0.05)


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    """``run --serve-web PORT --rrd``: the run, then serving until Ctrl-C. Yields (process, web URL, rrd)."""
    tmp = tmp_path_factory.mktemp("served")
    rrd, web = tmp / "run.rrd", _free_port()
    proc = subprocess.Popen(
        RUN + ["--serve-web", str(web), "--rrd", str(rrd)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    lines = []
    try:
        for line in proc.stdout:
            lines.append(line)
            if line.startswith("serving the recording at"):
                break
        url = next((ln.split()[2] for ln in lines if ln.startswith("web viewer:")), None)
        assert url is not None and lines[-1].startswith("serving"), "".join(lines) + proc.stderr.read()
        yield proc, url, rrd
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_serve_web_prints_the_url_and_serves_the_page_after_the_run(served):
    proc, url, rrd = served
    assert url.startswith("http://localhost:") and "?url=rerun+http://localhost:" in url and url.endswith("/proxy")
    page = urllib.request.urlopen(url.split("?")[0], timeout=10).read().decode()
    assert "<html" in page.lower() and "rerun" in page.lower()
    grpc_port = int(url.rsplit(":", 1)[1].split("/")[0])
    socket.create_connection(("127.0.0.1", grpc_port), timeout=5).close()  # the gRPC server is up too
    assert proc.poll() is None  # still serving after the run


def test_the_web_viewer_shows_the_recording_in_a_real_browser(served, tmp_path):
    """Headless Chromium loads the served page; the screenshot shows the recording's plots.

    Manual check where Chromium is absent: docs/live-viewing.md ("Checking the web viewer")."""
    from chromium import chromium, chromium_path

    if chromium_path() is None:
        assert not os.environ.get("MJCONSENSUS_REQUIRE_CHROMIUM"), "chromium was to be installed (.ci/run)"
        pytest.skip("chromium is not installed (Debian: apt-get install chromium); see docs/live-viewing.md")
    proc, url, _ = served
    imageio = pytest.importorskip("imageio.v2")
    shot = tmp_path / "viewer.png"
    colours = np.array([(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189)], float)
    counts = np.zeros(len(colours))
    with chromium(width=1200, height=750) as page:  # small: Chromium draws in software here
        page.goto(url, width=1200, height=750)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            time.sleep(2)
            shot.write_bytes(page.screenshot())
            img = imageio.imread(shot)[..., :3].astype(float)
            dist = np.linalg.norm(img[:, :, None, :] - colours[None, None], axis=-1)
            counts = (dist < 40).sum(axis=(0, 1))
            if counts.min() > 1000:  # every arm's colour, in lines across the plots
                break
        title = page.title()
    assert title == "Rerun Viewer"
    assert counts.min() > 1000, f"the arms' colours in the screenshot ({shot}): {counts.tolist()}"


def test_ctrl_c_ends_the_serving_and_the_recording_is_complete(served):
    proc, _, rrd = served
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert err == ""
    rec = Recording(rrd)
    idx, _ = rec.scalars("arms/arm_2/q_link")
    assert len(idx) == 3001
    assert Path(rrd).stat().st_size > 0


def test_no_overlay_reaches_the_video_options():
    from mjconsensus.cli.app import build_parser
    from mjconsensus.cli.run import _output_paths
    from mjconsensus.scenarios.examples import example1

    for flags, overlay in (([], True), (["--no-overlay"], False)):
        args = build_parser().parse_args(["run", "example1", "--video", "v.mp4", *flags])
        assert _output_paths(args, example1()).video_overlay is overlay
