"""Live streaming to a real rerun gRPC server in another process (``rerun --serve-relay --save``).

The server saves everything it receives; what it saved is read back with rerun's own reader
and compared with the ``.rrd`` of the same run. No mock anywhere: the run is the MuJoCo
engine, the stream is rerun's gRPC sink, the server is the ``rerun`` binary.
"""

from __future__ import annotations

import time
from importlib.metadata import version
from urllib.parse import urlsplit

import numpy as np
import pytest
from rrd_reader import Recording, row_counts

from mjconsensus.outputs.live import LiveRecording, LiveTargets, connect_url, local_grpc_server
from mjconsensus.outputs.viewer import grpc_path
from mjconsensus.outputs.writers import write_recording
from mjconsensus.scenarios.examples import example1
from mjconsensus.simulation.mujoco_engine import simulate_mujoco
from mjconsensus.simulation.runner import RunResult
from mjconsensus.theory.schedules import n_steps

DURATION = 4.0  # simulated seconds: a few tenths of a second of wall time, several sends


def _result(sc, tr) -> RunResult:
    return RunResult(sc, tr, "mujoco", sc.duration, sc.dt, len(tr.times) - 1, 0.0)


@pytest.fixture(scope="module")
def plain(tmp_path_factory):
    """The same run without a live stream, and its .rrd written after the run."""
    sc = example1(duration=DURATION)
    tr, _ = simulate_mujoco(sc)
    path = write_recording(_result(sc, tr), tmp_path_factory.mktemp("plain") / "plain.rrd")
    return sc, tr, path


def _stream(sc, url, rrd, *, on_chunk=None, lives=None):
    live = LiveRecording(
        sc,
        LiveTargets(connect=url).check(),
        rrd=rrd,
        planned_steps=n_steps(sc.duration, sc.dt),
        dt=sc.dt,
        interval_s=0.02,  # several sends in a short run
    )
    calls = []
    if lives is not None:
        lives.append(live)

    def hook(done, samples):
        calls.append(done)
        live.on_chunk(done, samples)
        if on_chunk is not None:
            on_chunk(done)

    try:
        tr, _ = simulate_mujoco(sc, on_chunk=hook)
        live.finish(tr)
    finally:
        live.close()
    return tr, live, calls


@pytest.mark.slow
def test_a_streamed_run_arrives_complete_and_as_it_goes(plain, tmp_path, capfd):
    sc, tr_plain, plain_rrd = plain
    saved, rrd = tmp_path / "server.rrd", tmp_path / "tee.rrd"
    sizes, lives = [], []

    def seen(done: int) -> None:
        # the first two chunks: the run waits until the sender has sent each (as a slow run's
        # would be), so that "sent while the run went" does not hang on the machine's speed
        deadline = time.monotonic() + 60
        while len(sizes) < 2 and lives[0].sends <= len(sizes) and time.monotonic() < deadline:
            time.sleep(0.005)
        sizes.append((done, saved.stat().st_size if saved.exists() else 0))

    with local_grpc_server(save=saved) as url:
        total = n_steps(sc.duration, sc.dt)
        tr, live, calls = _stream(sc, url, rrd, on_chunk=seen, lives=lives)
    assert live.error is None and live.flush_problem is None
    assert tr.status == "completed"
    np.testing.assert_array_equal(tr.joints, tr_plain.joints)  # streaming changes nothing of the run
    # What the server got is what the .rrd of the same stream holds, and what a post-run .rrd holds.
    got, tee, ref = row_counts(saved), row_counts(rrd), row_counts(plain_rrd)
    assert got == tee == ref
    assert got["arms/arm_3/q_link"] == len(tr.times) + 1  # every sample, and the static series style
    assert {"world/graph/arrows", "world/graph/tails", "consensus/log10_spread_q_link"} <= set(got)
    server = Recording(saved)
    _, q = server.scalars("arms/arm_3/q_link")
    np.testing.assert_array_equal(q, tr.joints[:, 2, 0])
    # Sent in pieces while the run went: several sends, and data on the server before the run's end.
    assert live.sends >= 2, live.sends
    assert any(size > 0 and done < total for done, size in sizes), sizes[-5:]
    assert "Arms (MuJoCo) and the active graph" in server.blueprint_text
    out, err = capfd.readouterr()
    assert err == "", err  # no rerun log lines


def test_a_server_that_goes_away_mid_run_leaves_the_run_and_the_file_unharmed(plain, tmp_path, capfd):
    sc, tr_plain, plain_rrd = plain
    rrd = tmp_path / "tee.rrd"
    total = n_steps(sc.duration, sc.dt)
    server = local_grpc_server()
    url = server.__enter__()
    stopped, lives = [], []

    def kill_after_the_first_send(done):
        if done > total // 4 and not stopped:
            deadline = time.monotonic() + 30
            while lives[0].sends < 1 and time.monotonic() < deadline:  # hold the run until data went out
                time.sleep(0.01)
            server.__exit__(None, None, None)  # the server process is gone (SIGINT, then SIGKILL)
            stopped.append(done)

    try:
        tr, live, calls = _stream(sc, url, rrd, on_chunk=kill_after_the_first_send, lives=lives)
    finally:
        if not stopped:
            server.__exit__(None, None, None)
    assert stopped and stopped[0] < total, "the server was to go away while the run went"
    assert tr.status == "completed"
    np.testing.assert_array_equal(tr.joints, tr_plain.joints)
    assert live.error is None  # everything was sent; the server was not there to take the end of it
    assert row_counts(rrd) == row_counts(plain_rrd)  # the file sink of the same stream got all of it
    out, err = capfd.readouterr()
    assert err == "", err


def test_on_chunk_samples_are_the_final_trajectorys_rows():
    """The engine's hook hands out samples a..b-1 exactly as the final trajectory has them."""
    for controller, duration in (("native", 1.0), ("python", 0.25)):
        sc = example1(duration=duration)
        pieces = []
        last = [0]

        def hook(done, samples, pieces=pieces, last=last):
            pieces.append((last[0], done, samples(last[0], done)))
            last[0] = done

        tr, _ = simulate_mujoco(sc, controller=controller, on_chunk=hook)
        assert len(pieces) >= 3 and pieces[-1][1] == len(tr.times) - 1
        for a, b, p in pieces:
            for name in ("times", "states", "inputs", "graph_index", "joints", "torques"):
                np.testing.assert_array_equal(getattr(p, name), getattr(tr, name)[a:b], err_msg=f"{controller} {name}")
            np.testing.assert_array_equal(p.mujoco.qpos, tr.mujoco.qpos[a:b])


def test_a_refused_url_and_a_bad_url_are_refused_before_the_run():
    from mjconsensus.outputs.live import _free_port

    port = _free_port()
    with pytest.raises(ValueError, match=rf"cannot reach 127.0.0.1:{port} \(Connection refused\)"):
        LiveTargets(connect=f"rerun+http://127.0.0.1:{port}/proxy").check()
    with pytest.raises(ValueError, match=f"expected rerun\\+http://HOST:PORT{grpc_path()} "):
        LiveTargets(connect="http://127.0.0.1:9876").check()
    with pytest.raises(ValueError, match="the port is not a number"):
        LiveTargets(connect="rerun+http://127.0.0.1:x/proxy").check()
    for bad in ("rerun+http://127.0.0.1:9876/", "rerun+http://127.0.0.1:9876/grpc", "grpc://127.0.0.1:9876/relay"):
        with pytest.raises(ValueError, match="expected rerun"):
            connect_url(bad)


@pytest.mark.parametrize(
    ("given", "host", "port"),
    [
        ("rerun+http://127.0.0.1:9876/proxy", "127.0.0.1", 9876),  # rerun <= 0.46
        ("rerun+http://127.0.0.1:9876/relay", "127.0.0.1", 9876),  # rerun >= 0.47
        ("rerun+http://example.org:9877/relay/", "example.org", 9877),
        ("rerun://localhost/proxy", "localhost", 9876),
        ("rerun+https://example.org/relay", "example.org", 443),
        ("rerun+http://[::1]:9876/relay", "::1", 9876),
        # the web viewer links: rerun 0.47's (encoded, no slash) and this command's / rerun 0.46's
        ("http://127.0.0.1:9090?url=rerun%2Bhttp%3A%2F%2Flocalhost%3A9877%2Frelay", "localhost", 9877),
        ("http://localhost:9090/?url=rerun+http://localhost:9878/proxy", "localhost", 9878),
    ],
)
def test_every_endpoint_form_is_accepted_and_given_the_installed_path(given, host, port):
    url, got_host, got_port = connect_url(given)
    assert (got_host, got_port) == (host, port)
    assert url.endswith(f":{port}{grpc_path()}") and urlsplit(url).hostname == host
    minor = tuple(int(n) for n in version("rerun-sdk").split(".")[:2])
    assert grpc_path() == ("/relay" if minor >= (0, 47) else "/proxy")
