"""Watching a run as it happens: the recording streamed to rerun viewers while the run goes.

:class:`LiveTargets` says where the stream goes (a desktop viewer it spawns, a viewer or gRPC
server at a URL, a gRPC server with rerun's web viewer that the command hosts) and checks,
before the run, that it can go there. :class:`LiveRecording` takes the MuJoCo engine's
``on_chunk`` calls; a thread of its own sends the new samples about every ``interval_s`` of
wall time, as columns, while the engine steps on. After the run, :meth:`LiveRecording.finish`
sends what is left (the whole run, for the reference engine, which takes well under a
second) and the video frames. The ``.rrd`` file, if asked for, is a sink of the same stream,
so it holds exactly what the viewers got.

A viewer that connects late gets everything from the server that buffers it (the hosted one,
or a ``rerun --serve-web`` at the URL); a viewer that goes away costs the run nothing: rerun
sends from its own threads and drops what no one takes. A failure in here never stops the
run: the stream stops, and :meth:`LiveRecording.finish` says why.
"""

from __future__ import annotations

import ipaddress
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, fields, replace
from pathlib import Path
from urllib.parse import unquote, urlsplit

import numpy as np

from mjconsensus._util.processes import stop_group
from mjconsensus.outputs.scene3d import SCENE_RATE_HZ, Scene3D, VideoFrames
from mjconsensus.outputs.viewer import (
    DEFAULT_GRPC_PORT,
    DEFAULT_SPAWN_PORT,
    DEFAULT_WEB_PORT,
    GRPC_PATHS,
    VIEWER_TIMEOUT_S,
    grpc_path,
    grpc_url,
    relay_flag,
    rerun_binary,
)
from mjconsensus.scenarios.types import Scenario
from mjconsensus.simulation.trajectory import Trajectory, sample_rows

__all__ = [
    "LiveTargets",
    "LiveRecording",
    "local_grpc_server",
    "rerun_binary",
    "DEFAULT_WEB_PORT",
    "DEFAULT_GRPC_PORT",
    "DEFAULT_SPAWN_PORT",
]

SCHEMES = ("rerun", "rerun+http", "rerun+https")
# Wall time between two sends while a run goes: 4 updates a second in the viewer. Each send costs
# its pieces' per-column overhead (rerun's time column, row ids, a chunk per entity) whatever its
# size: at 0.1 s the stream cost Example 1 about 0.1 s more CPU per 60 s run (1.2 s of raw physics).
SEND_INTERVAL_S = 0.25


def _port_free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind(("0.0.0.0", port))  # where rerun's servers listen
        except OSError:
            return False
    return True


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("0.0.0.0", 0))
        return int(s.getsockname()[1])


def _listening(host: str, port: int, timeout_s: float) -> bool:
    try:
        socket.create_connection((host, port), timeout=timeout_s).close()
    except OSError:
        return False
    return True


def connect_url(url: str) -> tuple[str, str, int]:
    """``(url, host, port)`` for ``--connect URL``; ``ValueError`` (one line) for a URL that is none.

    Accepted: a rerun gRPC URL ``rerun+http://HOST:PORT/relay`` (``rerun://``, ``rerun+https://``;
    ``/proxy``, as rerun up to 0.46 prints it, or ``/relay``, as 0.47 does), and the web viewer
    link that ``rerun --serve-web`` (and ``run --serve-web``) print, ``http://HOST:PORT/?url=<that
    URL>``, for its ``url``. The URL returned has the endpoint path of the installed rerun.
    """
    expected = (
        f"expected rerun+http://HOST:PORT{grpc_path()} (or rerun:// or rerun+https://; "
        f"{' or '.join(GRPC_PATHS)}), or a web viewer link http://HOST:PORT/?url=rerun+http://..."
    )
    try:  # a malformed IPv6 host ("[::1", "[zz::1]") raises here
        parts = urlsplit(url.strip())
        parts.hostname  # noqa: B018
    except ValueError as e:
        raise ValueError(f"--connect {url!r}: {e}; {expected}") from None
    if parts.scheme in ("http", "https"):
        # unquote, not parse_qs: a '+' in an unencoded link is rerun+http's, not a space
        inner = [unquote(q[4:]) for q in parts.query.split("&") if q.startswith("url=")]
        if len(inner) != 1 or urlsplit(inner[0]).scheme not in SCHEMES:
            raise ValueError(f"--connect {url!r}: a web link without ?url=rerun+http://...; {expected}")
        try:
            parts = urlsplit(inner[0])
            parts.hostname  # noqa: B018
        except ValueError as e:
            raise ValueError(f"--connect {url!r}: {e}; {expected}") from None
    if parts.scheme not in SCHEMES or not parts.hostname or (parts.path.rstrip("/") or "/") not in GRPC_PATHS:
        raise ValueError(f"--connect {url!r}: {expected}")
    try:
        port = parts.port
    except ValueError:
        raise ValueError(f"--connect {url!r}: the port is not a number; {expected}") from None
    if port is None:
        port = 443 if parts.scheme == "rerun+https" else DEFAULT_GRPC_PORT
    host = f"[{parts.hostname}]" if ":" in parts.hostname else parts.hostname
    return grpc_url(host, port, parts.scheme), parts.hostname, port


def check_url(url: str) -> tuple[str, int]:
    """``(host, port)`` of a URL :func:`connect_url` accepts; ``ValueError`` otherwise."""
    _, host, port = connect_url(url)
    return host, port


def _check_bindable(address: str) -> None:
    """``ValueError`` unless a server can listen on ``address``: one of this machine's own addresses."""
    family = socket.AF_INET6 if ":" in address else socket.AF_INET
    try:
        with socket.socket(family, socket.SOCK_STREAM) as s:
            s.bind((address, 0))
    except OSError as e:
        raise ValueError(
            f"--grpc-bind {address!r}: cannot listen there ({e.strerror or e}): expected an address of this "
            "machine (0.0.0.0 for every interface, 127.0.0.1 for this machine only)"
        ) from None


@dataclass(frozen=True)
class LiveTargets:
    """Where a run is streamed while it runs.

    Attributes:
      spawn: start rerun's desktop viewer (on ``spawn_port``) and stream to it.
      connect: the URL of a running viewer or gRPC server, ``rerun+http://host:port/relay``
        (any form :func:`connect_url` accepts; :meth:`check` gives the installed rerun's form).
      serve_web: host a gRPC server and rerun's web viewer on ``web_port`` (HTTP) in this
        process, and keep serving after the run until Ctrl-C.
      web_port: None: 9090 if free, else a free port; given: that port or an error.
      grpc_port: the hosted gRPC server's port; None: 9876 if free, else a free port.
      grpc_bind: the address the hosted gRPC server (which holds the recording) listens on:
        every interface by default, ``127.0.0.1`` for this machine only. rerun's web viewer
        (its page and code, no data) always listens on every interface: rerun has no option.
      viewer_timeout_s: at the end of the run, how long a viewer or server may take to receive
        the data, and then (no longer than this, at most 5 s) to close the connection; a peer
        that takes longer is given up on with a warning (docs/promises.md).
    """

    spawn: bool = False
    connect: str | None = None
    serve_web: bool = False
    web_port: int | None = None
    grpc_port: int | None = None
    spawn_port: int = DEFAULT_SPAWN_PORT
    connect_timeout_s: float = 3.0
    grpc_bind: str = "0.0.0.0"
    viewer_timeout_s: float = VIEWER_TIMEOUT_S

    @property
    def any(self) -> bool:
        return self.spawn or self.connect is not None or self.serve_web

    def check(self) -> LiveTargets:
        """Refuse, before the run (``ValueError``, one line), a stream that cannot go where asked;
        returns the targets with the ports chosen (the same targets if none is asked for)."""
        if not self.any:
            return self
        connect = self.connect
        if connect is not None:
            connect, host, port = connect_url(connect)
            try:
                socket.create_connection((host, port), timeout=self.connect_timeout_s).close()
            except OSError as e:
                reason = e.strerror or type(e).__name__
                raise ValueError(
                    f"--connect {self.connect}: cannot reach {host}:{port} ({reason}); start a viewer there "
                    f"first (e.g. 'rerun --serve-web' on that machine)"
                ) from None
        if self.spawn and sys.platform.startswith("linux"):
            if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
                raise ValueError(
                    "--spawn opens rerun's desktop viewer, but there is no display (neither DISPLAY nor "
                    "WAYLAND_DISPLAY is set); use --serve-web and open the printed URL in a browser"
                )
        web: int | None = self.web_port
        grpc: int | None = self.grpc_port
        if self.serve_web:
            try:
                ipaddress.ip_address(self.grpc_bind)
            except ValueError:
                raise ValueError(f"--grpc-bind {self.grpc_bind!r}: expected an IP address, e.g. 127.0.0.1") from None
            _check_bindable(self.grpc_bind)
            for flag, given in (("--serve-web", web), ("--grpc-port", grpc)):
                if given is not None and not (1 <= given <= 65535):
                    raise ValueError(f"{flag} {given}: expected a port number 1..65535")
                if given is not None and not _port_free(given):
                    raise ValueError(f"{flag} {given}: the port is in use (choose another, or leave it out)")
            if web is None:
                web = DEFAULT_WEB_PORT if _port_free(DEFAULT_WEB_PORT) else _free_port()
            if grpc is None:
                grpc = DEFAULT_GRPC_PORT if _port_free(DEFAULT_GRPC_PORT) and web != DEFAULT_GRPC_PORT else _free_port()
            if grpc == web:
                raise ValueError(f"--serve-web {web}: the web viewer and the gRPC server need two ports")
        return replace(self, connect=connect, web_port=web, grpc_port=grpc)


class LiveRecording:
    """The recording of a run, sent while the run goes (see the module docstring).

    Args:
      scenario: the scenario being run.
      targets: where the stream goes (:meth:`LiveTargets.check` ed).
      rrd: the ``.rrd`` file to write from the same stream, or None.
      planned_steps: the run's number of steps, for the sample rows of a full run.
      dt: the run's step time [s].
      max_rate_hz: at most this many time-series samples per simulated second (None: all).
      scene_rate_hz: 3D poses per simulated second.
      camera: the name of the video frames that will be sent after the run, if any.
      interval_s: wall time between two sends while the run goes.
    """

    def __init__(
        self,
        scenario: Scenario,
        targets: LiveTargets,
        *,
        rrd: str | Path | None = None,
        planned_steps: int,
        dt: float,
        max_rate_hz: float | None = None,
        scene_rate_hz: float = SCENE_RATE_HZ,
        camera: str | None = None,
        interval_s: float = SEND_INTERVAL_S,
    ) -> None:
        from mjconsensus.outputs.recording import Recorder

        self.scenario = scenario
        self.targets = targets
        self.interval_s = interval_s
        self.camera = camera
        self.max_rate_hz = max_rate_hz
        self.scene_rate_hz = scene_rate_hz
        planned = np.arange(planned_steps + 1) * dt
        self._rows = sample_rows(planned, max_rate_hz)
        self._scene_rows = sample_rows(planned, scene_rate_hz)
        self.recorder = Recorder.open(
            rrd=rrd,
            connect=targets.connect,
            spawn_port=targets.spawn_port if targets.spawn else None,
            serve_grpc_port=targets.grpc_port if targets.serve_web else None,
            serve_grpc_bind=targets.grpc_bind,
            web_port=targets.web_port if targets.serve_web else None,
            viewer_timeout_s=targets.viewer_timeout_s,
        )
        self.recorder.between_sends = lambda: time.sleep(0)  # releases the GIL for the engine's thread
        self.sent = 0  # samples 0..sent-1 are out
        self.sends = 0  # how many times samples went out while the run went
        self.error: str | None = None
        self.flush_problem: str | None = None
        self._begun = False
        self._scene0: Scene3D | None = None
        self._ready: tuple[int, Callable[[int, int], Trajectory] | None] = (0, None)
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()

    @property
    def urls(self) -> dict[str, str]:
        return self.recorder.urls

    def on_chunk(self, done: int, samples: Callable[[int, int], Trajectory]) -> None:
        """The engine's hook: note that samples up to ``done - 1`` are ready. Cheap; never raises.

        A sender thread takes them about every ``interval_s`` and sends them, while the engine
        steps on (the native controller's C loop releases the GIL, so the two overlap).
        """
        self._ready = (done, samples)
        if self._thread is None and self.error is None:
            self._thread = threading.Thread(target=self._sender, name="mjconsensus-live", daemon=True)
            self._thread.start()

    def _sender(self) -> None:
        while True:
            # the first samples go out after one interval; at the end, finish() sends the rest in
            # one piece (a send here too would add its fixed cost to the run's end)
            if self._stop.wait(self.interval_s):
                return
            done, samples = self._ready
            if samples is not None and done > self.sent:
                try:
                    self._send(samples(self.sent, done))
                    self.sends += 1
                except Exception as e:
                    self.error = f"live stream stopped at sample {self.sent}: {type(e).__name__}: {e}"
                    return

    def _join(self) -> None:
        """Stop the sender thread after what it is sending (called once the run is over)."""
        if self._thread is not None:
            self._stop.set()
            self._thread.join()
            self._thread = None

    def _send(self, piece: Trajectory, rows: np.ndarray | None = None, scene_rows: np.ndarray | None = None) -> None:
        """Samples ``sent..sent+len(piece)-1``; ``rows``/``scene_rows``: absolute sample rows to send."""
        a, b = self.sent, self.sent + len(piece.times)
        if rows is None:
            rows = self._rows[(self._rows >= a) & (self._rows < b)]
        if scene_rows is None:
            scene_rows = self._scene_rows[(self._scene_rows >= a) & (self._scene_rows < b)]
        time.sleep(0)  # the GIL to the engine's thread, between the pieces of work below
        scene = self._scene(piece, scene_rows - a)
        time.sleep(0)
        if not self._begun:
            from mjconsensus.outputs.video import graph_anchors

            world = None if piece.mujoco is None else piece.mujoco.world
            anchors = graph_anchors(world) if world is not None else None
            self.recorder.begin(self.scenario, piece, scene=scene, anchors=anchors, camera=self.camera)
            self._begun = True
        self.recorder.send(piece, rows - a, scene=scene)
        self.sent = b

    def _scene(self, piece: Trajectory, rows: np.ndarray):
        world, qpos = (None, None) if piece.mujoco is None else (piece.mujoco.world, piece.mujoco.qpos)
        if world is None or qpos is None:
            return None
        from mjconsensus.outputs.video import scene_from_qpos, scene_poses

        if self._scene0 is None:  # geometry once, then only poses
            self._scene0 = scene_from_qpos(world.model, qpos[rows], times=piece.times[rows])
            return self._scene0
        return scene_poses(world.model, self._scene0, qpos[rows], times=piece.times[rows])

    def finish(self, trajectory: Trajectory, *, frames: VideoFrames | None = None) -> None:
        """Send the rest of ``trajectory`` (the run's final one), the ``frames`` and flush.

        Afterwards ``error`` says why not all of the run was sent (to any sink, the file too),
        ``flush_problem`` why a viewer or server did not take all of it in time (the file is
        not affected). Hosted servers keep serving until :meth:`close`.
        """
        self._join()
        if self.error is None:
            try:
                tr = trajectory
                n = len(tr.times)
                rows = sample_rows(tr.times, self.max_rate_hz)
                scene_rows = sample_rows(tr.times, self.scene_rate_hz)
                rest = _tail(tr, self.sent)
                self._send(rest, rows[rows >= self.sent], scene_rows[scene_rows >= self.sent])
                assert self.sent == n
                self.recorder.end()
                if frames is not None:
                    self.recorder.send_frames(frames)
            except Exception as e:
                self.error = f"live stream stopped at sample {self.sent}: {type(e).__name__}: {e}"
        self.flush_problem = self.recorder.flush()

    def save(self) -> Path | None:
        """Write the ``.rrd`` file (if one was asked for) with all that was sent: after :meth:`finish`."""
        return self.recorder.save()

    def close(self) -> str | None:
        """Close every sink (a hosted server stops); None, or why a sink did not take everything."""
        self._join()
        return self.recorder.close()


@contextmanager
def local_grpc_server(
    *, port: int | None = None, save: str | Path | None = None, timeout_s: float = 20.0
) -> Iterator[str]:
    """A ``rerun --serve-relay`` (``--serve-grpc`` before rerun 0.47) server in another process on
    this machine; yields its URL.

    ``port``: None picks a free one; ``save``: the server writes all it receives to this
    ``.rrd`` file (complete once the block ends: the file has stopped growing before the
    server is stopped with SIGINT, as by Ctrl-C; it has no footer, rerun's reader reads it
    through). Its own log lines are discarded.
    """
    exe = rerun_binary()
    port = _free_port() if port is None else port
    cmd = [exe, relay_flag(), "--port", str(port)] + ([] if save is None else ["--save", str(save)])
    env = dict(os.environ, RUST_LOG="off", RERUN_APP_ONLY="true")  # no analytics notice either
    proc = subprocess.Popen(
        cmd,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=env,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + timeout_s
        while not _listening("127.0.0.1", port, 0.5):
            if proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"rerun {relay_flag()} did not start on port {port}")
            time.sleep(0.05)
        yield grpc_url("127.0.0.1", port)
        if save is not None:
            _settle(Path(save), timeout_s)
    finally:
        stop_group(proc, signal.SIGINT)  # as Ctrl-C: it saves what it holds; SIGKILL if it does not stop


def _settle(path: Path, timeout_s: float, quiet_s: float = 0.3) -> None:
    """Wait until ``path`` has stopped growing for ``quiet_s`` (the server has written what it got)."""
    deadline = time.monotonic() + timeout_s
    size, since = -1, time.monotonic()
    while time.monotonic() < deadline:
        now = path.stat().st_size if path.exists() else 0
        if now != size:
            size, since = now, time.monotonic()
        elif time.monotonic() - since >= quiet_s:
            return
        time.sleep(0.05)


def _tail(tr: Trajectory, start: int) -> Trajectory:
    """Samples ``start..`` of ``tr``: every per-sample array cut, ``mujoco`` with their ``qpos``."""
    n = len(tr.times)
    cut = {
        f.name: getattr(tr, f.name)[start:]
        for f in fields(tr)
        if isinstance(getattr(tr, f.name), np.ndarray) and len(getattr(tr, f.name)) == n
    }
    report = tr.mujoco
    return replace(tr, **cut, mujoco=None if report is None else replace(report, qpos=report.qpos[start:]))
