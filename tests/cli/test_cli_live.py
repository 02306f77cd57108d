"""``mjconsensus run --connect / --spawn / --serve-web``: real rerun processes, real ports, a real browser.

Each command runs in its own process, as a user runs it, so its stderr is exactly what a user
sees (rerun's own log lines must not be there). Servers and viewers are ``rerun`` binaries
started here on free ports and stopped again by their process ids.
"""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path
from urllib.parse import urlsplit

import numpy as np
import pytest
from cli_checks import assert_one_line_error
from rrd_reader import Recording, row_counts

from mjconsensus._util.processes import stop_group
from mjconsensus.cli import main
from mjconsensus.outputs.live import _free_port, _settle, local_grpc_server, rerun_binary
from mjconsensus.outputs.viewer import grpc_path, relay_flag

# One xdist worker for the whole module: the served process is one: its tests run in order on one worker.
pytestmark = pytest.mark.xdist_group("served_web_viewer")

RUN = [sys.executable, "-m", "mjconsensus", "run", "example1", "--duration", "3", "--no-progress"]


def _run(args, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(RUN + args, capture_output=True, text=True, timeout=300, **kw)


@pytest.mark.slow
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


_PRINTED_URL = re.compile(r"(?:rerun(?:\+https?)?|https?)://[^\s`'\"]+")


def _printed_urls(mode: str, tmp_path: Path) -> tuple[int, set[str]]:
    """Start the installed ``rerun MODE`` (``--serve-web``, ``--serve-relay``) on free ports and
    collect the URLs it prints for connecting to it: its rerun gRPC URLs and its web viewer links
    with ``?url=`` (not the bare page address, which names no gRPC server). Returns (gRPC port, URLs)."""
    grpc, web = _free_port(), _free_port()
    log = tmp_path / f"rerun{mode}.log"
    env = dict(os.environ, RUST_LOG="info", RERUN_APP_ONLY="true", NO_COLOR="1")
    with log.open("w") as out:
        proc = subprocess.Popen(
            [rerun_binary(), mode, "--port", str(grpc), "--web-viewer-port", str(web)],
            stdin=subprocess.DEVNULL,
            stdout=out,
            stderr=subprocess.STDOUT,
            env=env,
            start_new_session=True,
        )
    try:
        want = 2 if mode == "--serve-web" else 1  # the gRPC URL, and for --serve-web the viewer link
        deadline = time.monotonic() + 60
        while True:
            text = re.sub(r"\x1b\[[0-9;]*m", "", log.read_text())
            urls = {u for u in _PRINTED_URL.findall(text) if u.startswith("rerun") or "url=" in u}
            if len(urls) >= want or proc.poll() is not None or time.monotonic() > deadline:
                break
            time.sleep(0.1)
        assert len(urls) >= want, f"rerun {mode} printed no URL to connect to:\n{text}"
        assert "deprecated" not in text, text  # the option the installed rerun has (relay_flag)
        for url in urls:
            code = main(["run", "example1", "--duration", "0.2", "--no-progress", "--connect", url])
            assert code == 0, f"--connect {url} (printed by rerun {mode}) was refused"
    finally:
        stop_group(proc, signal.SIGINT)
    return grpc, urls


@pytest.mark.parametrize("mode", ["--serve-web", "relay"])
def test_every_url_the_installed_rerun_prints_is_accepted_by_connect(mode, tmp_path, capsys):
    """The installed ``rerun``'s own output, scraped: each URL it prints for connecting to it is
    accepted by ``run --connect``, the run streams to it, and the URL this command prints has the
    endpoint path that rerun prints (``/proxy`` up to rerun 0.46, ``/relay`` from 0.47). "relay":
    its server without a viewer, under the option it has for it (``--serve-relay`` from 0.47,
    which deprecated ``--serve-grpc``)."""
    mode = relay_flag() if mode == "relay" else mode
    grpc, urls = _printed_urls(mode, tmp_path)
    out, err = capsys.readouterr()
    assert err == ""
    printed = {urlsplit(u).path for u in urls if u.startswith("rerun")}
    assert printed == {grpc_path()}, urls
    assert out.count("streaming to rerun+http://") == len(urls), out
    assert all(f":{grpc}{grpc_path()}" in line for line in out.splitlines() if line.startswith("streaming to")), out


def test_a_refused_or_malformed_url_is_a_one_line_error_before_the_run(tmp_path, capsys):
    port = _free_port()  # nothing listens there
    summary = tmp_path / "out" / "s.json"
    code = main(
        ["run", "example1", "--duration", "1", "--connect", f"rerun+http://127.0.0.1:{port}/relay"]
        + ["--summary", str(summary)]
    )
    assert_one_line_error(capsys, code, f"--connect rerun+http://127.0.0.1:{port}/relay: cannot reach", "refused")
    assert not summary.exists() and not summary.parent.exists()  # refused before anything ran or was written
    code = main(["run", "example1", "--duration", "1", "--connect", "localhost:9876"])
    assert_one_line_error(capsys, code, f"expected rerun+http://HOST:PORT{grpc_path()} ")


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
    code = main(["run", "example1", "--duration", "1", "--grpc-port", "19877"])
    assert_one_line_error(capsys, code, "--grpc-port", "needs --serve-web")
    code = main(["run", "example1", "--duration", "1", "--serve-web", "--grpc-bind", "localhost:1"])
    assert_one_line_error(capsys, code, "--grpc-bind 'localhost:1': expected an IP address")


@pytest.mark.slow
def test_spawn_finds_the_viewer_without_path_and_a_failed_viewer_is_one_line(tmp_path):
    """The command called by its path with a PATH that lacks its environment (as pipx users run
    it) still finds rerun's real viewer; on a display with no X server the viewer exits, and the
    user sees one line with its reason, not rerun's own error lines."""
    display = next(f":{n}" for n in range(917, 999) if not Path(f"/tmp/.X11-unix/X{n}").exists())
    env = {k: v for k, v in os.environ.items() if k not in ("WAYLAND_DISPLAY", "RERUN_CLI_PATH", "VIRTUAL_ENV")}
    env.update(PATH="/usr/bin:/bin", DISPLAY=display)
    command = Path(sys.executable).parent / "mjconsensus"  # the console script, by its path
    argv = [str(command)] if command.is_file() else [sys.executable, "-m", "mjconsensus"]
    p = subprocess.run(
        argv + ["run", "example1", "--duration", "1", "--spawn", str(_free_port())],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
        cwd=tmp_path,
    )
    assert p.returncode == 2 and p.stdout == ""
    assert p.stderr.startswith("mjconsensus: error: --spawn: the rerun viewer exited (status "), p.stderr
    assert len(p.stderr.splitlines()) == 1 and f"display {display}" in p.stderr and "X server" in p.stderr


@pytest.mark.slow
def test_spawn_starts_a_viewer_and_streams_into_it(tmp_path):
    """The viewer (``RERUN_CLI_PATH``, rerun's own override) is, here, a script that starts the
    real binary as a gRPC server (no window: there is no screen) on the port the viewer would
    listen on, saving what it gets."""
    saved, pidfile, port = tmp_path / "viewer.rrd", tmp_path / "viewer.pid", _free_port()
    fake = tmp_path / "bin" / "rerun"
    fake.parent.mkdir()
    fake.write_text(
        "#!/bin/sh\n"
        'port=9876\nfor a in "$@"; do case "$a" in --port=*) port="${a#--port=}";; esac; done\n'
        'echo $$ > "$MJC_PIDFILE"\n'
        # no window (there is no screen) and none of the command's output pipes: it outlives the command
        f'exec "{rerun_binary()}" {relay_flag()} --port "$port" --save "$MJC_SAVE" </dev/null >/dev/null 2>&1\n'
    )
    fake.chmod(0o755)
    env = dict(
        os.environ,
        RERUN_CLI_PATH=str(fake),
        DISPLAY=os.environ.get("DISPLAY", ":99"),
        MJC_PIDFILE=str(pidfile),
        MJC_SAVE=str(saved),
    )
    try:
        p = _run(["--spawn", str(port), "--rrd", str(tmp_path / "run.rrd")], env=env)
        assert p.returncode == 0, p.stderr
        assert p.stderr == ""
        assert f"streaming to the rerun viewer at rerun+http://127.0.0.1:{port}{grpc_path()}" in p.stdout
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
    """``run --serve-web PORT --grpc-port G --grpc-bind 127.0.0.1 --rrd``: the run, then serving until
    Ctrl-C. Yields (process, web URL, rrd, G)."""
    tmp = tmp_path_factory.mktemp("served")
    rrd, web, grpc = tmp / "run.rrd", _free_port(), _free_port()
    proc = subprocess.Popen(
        RUN + ["--serve-web", str(web), "--grpc-port", str(grpc), "--grpc-bind", "127.0.0.1", "--rrd", str(rrd)],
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
        assert "the gRPC server listens on 127.0.0.1 only" in "".join(lines)
        yield proc, url, rrd, grpc
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


@pytest.mark.slow
def test_serve_web_prints_the_url_and_serves_the_page_after_the_run(served):
    proc, url, rrd, grpc = served
    assert url.startswith("http://localhost:") and "?url=rerun+http://localhost:" in url and url.endswith(grpc_path())
    page = urllib.request.urlopen(url.split("?")[0], timeout=10).read().decode()
    assert "<html" in page.lower() and "rerun" in page.lower()
    assert int(url.rsplit(":", 1)[1].split("/")[0]) == grpc  # --grpc-port
    socket.create_connection(("127.0.0.1", grpc), timeout=5).close()  # the gRPC server is up too
    assert _listen_addresses(grpc) == {"127.0.0.1"}  # --grpc-bind: this machine only
    web = int(url.split("?")[0].rsplit(":", 1)[1].strip("/"))
    assert _listen_addresses(web) == {"0.0.0.0"}  # rerun's web viewer: every interface (docs/live-viewing.md)
    assert proc.poll() is None  # still serving after the run


def _listen_addresses(port: int) -> set[str]:
    """The IPv4 addresses on which some socket of this machine listens on ``port`` (Linux's /proc/net/tcp)."""
    found = set()
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        local, state = line.split()[1], line.split()[3]
        address, hex_port = local.split(":")
        if state == "0A" and int(hex_port, 16) == port:  # 0A: LISTEN
            found.add(socket.inet_ntoa(bytes.fromhex(address)[::-1]))
    return found


@pytest.mark.slow
def test_the_web_viewer_shows_the_recording_in_a_real_browser(served, tmp_path):
    """Headless Chromium loads the served page; the screenshot shows the recording's plots.

    Manual check where Chromium is absent: docs/live-viewing.md ("Checking the web viewer")."""
    from chromium import chromium, chromium_path

    if chromium_path() is None:
        assert not os.environ.get("MJCONSENSUS_REQUIRE_CHROMIUM"), "chromium was to be installed (.ci/run)"
        pytest.skip("chromium is not installed (Debian: apt-get install chromium); see docs/live-viewing.md")
    proc, url, _, _ = served
    imageio = pytest.importorskip("imageio.v2")
    shot = tmp_path / "viewer.png"
    colours = np.array([(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189)])
    counts = np.zeros(len(colours))
    with chromium(width=1200, height=750) as page:  # small: Chromium draws in software here
        page.goto(url, width=1200, height=750)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            time.sleep(1)  # a screenshot makes Chromium draw the page: seconds of CPU here
            shot.write_bytes(page.screenshot())
            img = imageio.imread(shot)[..., :3].astype(np.int32)
            # the pixels within 40 (RGB distance) of each arm's colour
            counts = np.array([np.count_nonzero(((img - c) ** 2).sum(axis=-1) < 40**2) for c in colours])
            if counts.min() > 1000:  # every arm's colour, in lines across the plots
                break
        title = page.title()
    assert title == "Rerun Viewer"
    assert counts.min() > 1000, f"the arms' colours in the screenshot ({shot}): {counts.tolist()}"


@pytest.mark.slow
def test_ctrl_c_ends_the_serving_and_the_recording_is_complete(served):
    proc, _, rrd, _ = served
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert err == ""
    rec = Recording(rrd)
    idx, _ = rec.scalars("arms/arm_2/q_link")
    assert len(idx) == 3001
    assert Path(rrd).stat().st_size > 0


def test_no_overlay_reaches_the_video_options():
    from pathlib import Path

    from mjconsensus.cli.app import build_parser
    from mjconsensus.cli.run import _output_plan
    from mjconsensus.scenarios.examples import example1

    for flags, overlay in (([], True), (["--no-overlay"], False)):
        args = build_parser().parse_args(["run", "example1", "--video", "v.mp4", *flags])
        assert _output_plan(args, example1(), Path("example1.toml")).video_overlay is overlay
