"""rerun's own programs: finding the ``rerun`` executable and starting its desktop viewer.

The viewer is started here rather than by ``rerun.spawn``, which looks for ``rerun`` on PATH
only (so it fails when the command is called by its path without activating its virtual
environment, as pipx installs it), lets the viewer's own error lines reach the terminal, and
waits its whole timeout for a viewer that exited at once (no X server, say).
"""

from __future__ import annotations

import functools
import importlib.util
import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

__all__ = [
    "rerun_binary",
    "spawn_viewer",
    "grpc_path",
    "grpc_url",
    "relay_flag",
    "GRPC_PATHS",
    "ViewerError",
    "DEFAULT_WEB_PORT",
    "DEFAULT_GRPC_PORT",
    "DEFAULT_SPAWN_PORT",
    "VIEWER_TIMEOUT_S",
]

# rerun's own default ports (here, not in the live module, so that the command's parser does not
# import the live stream's machinery to print them in --help)
DEFAULT_WEB_PORT = 9090
DEFAULT_GRPC_PORT = 9876
DEFAULT_SPAWN_PORT = 9876
# at the end of a run: how long a viewer or server may take to receive the data (run --viewer-timeout)
VIEWER_TIMEOUT_S = 10.0

# The path of rerun's gRPC endpoint, as each rerun-sdk minor prints it: ``/proxy`` up to 0.46,
# ``/relay`` from 0.47 (which still accepts ``/proxy``). A URL with either is accepted
# (``--connect``), and the one the installed rerun uses is printed and connected to.
GRPC_PATHS = ("/proxy", "/relay")
_RELAY_SINCE = (0, 47)

SETTLE_S = 0.5  # a viewer alive this long after it started listening has opened its window
_VIEWERS: list[subprocess.Popen] = []  # they outlive the command, as a user's window does


class ViewerError(ValueError):
    """The desktop viewer could not be started; the message is one line."""


def rerun_binary() -> str:
    """The ``rerun`` executable: ``RERUN_CLI_PATH`` (rerun's own override) if set, else the binary
    rerun-sdk ships (not its Python launcher, which kills the server outright on Ctrl-C, before it
    has saved what it holds), else ``rerun`` beside this Python, else ``rerun`` on PATH."""
    override = os.environ.get("RERUN_CLI_PATH")
    if override:
        return override
    exe_name = "rerun.exe" if sys.platform.startswith("win") else "rerun"
    spec = importlib.util.find_spec("rerun_cli")
    if spec is not None and spec.origin is not None:
        bundled = Path(spec.origin).parent / exe_name
        if bundled.is_file():
            return str(bundled)
    beside = Path(sys.executable).parent / exe_name  # a virtual environment's bin/, even if not activated
    if beside.is_file() and os.access(beside, os.X_OK):
        return str(beside)
    exe = shutil.which("rerun")
    if exe is None:
        raise FileNotFoundError("the rerun command (from rerun-sdk) is not installed")
    return exe


def grpc_path() -> str:
    """The gRPC endpoint's path for the installed rerun-sdk (read from its metadata: no import)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        found = version("rerun-sdk")
    except PackageNotFoundError:
        return GRPC_PATHS[-1]
    numbers = tuple(int(m) for m in re.findall(r"\d+", found)[:2])
    return "/relay" if numbers >= _RELAY_SINCE else "/proxy"


@functools.cache
def relay_flag() -> str:
    """The installed ``rerun``'s option for a gRPC server without a viewer: ``--serve-relay``
    where its help lists it (rerun 0.47 deprecated ``--serve-grpc`` for it), else ``--serve-grpc``."""
    try:
        shown = subprocess.run([rerun_binary(), "--help"], capture_output=True, text=True, timeout=30).stdout
    except (OSError, subprocess.SubprocessError):
        shown = ""
    return "--serve-relay" if "--serve-relay" in shown else "--serve-grpc"


def grpc_url(host: str, port: int, scheme: str = "rerun+http") -> str:
    """``scheme://host:port/<path>`` with the endpoint path of the installed rerun."""
    return f"{scheme}://{host}:{port}{grpc_path()}"


def _listening(port: int) -> bool:
    try:
        socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
    except OSError:
        return False
    return True


def spawn_viewer(port: int, *, timeout_s: float = 20.0, memory_limit: str = "75%") -> str:
    """Start rerun's desktop viewer listening on ``port`` (a viewer already listening there is
    used instead); returns its URL once it listens and is still running :data:`SETTLE_S` later.

    Its stdout is discarded and its stderr kept aside: a viewer that exits (or does not listen
    within ``timeout_s``) is a :class:`ViewerError` whose one line ends with the viewer's own
    last error line.
    """
    url = grpc_url("127.0.0.1", port)
    if _listening(port):
        return url
    try:
        exe = rerun_binary()
    except FileNotFoundError as e:
        raise ViewerError(f"--spawn: {e}; use --serve-web and open the printed URL in a browser") from None
    cmd = [exe, f"--port={port}", f"--memory-limit={memory_limit}", "--expect-data-soon"]
    env = dict(os.environ, RERUN_APP_ONLY="true")  # no analytics notice
    err = tempfile.TemporaryFile()
    try:
        proc = subprocess.Popen(
            cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=err, env=env, start_new_session=True
        )
    except OSError as e:
        err.close()
        raise ViewerError(f"--spawn: cannot start {exe} ({e.strerror or e})") from None
    start = time.monotonic()
    listening_since: float | None = None
    while True:
        code = proc.poll()
        if code is not None:
            reason = _last_error(err)
            err.close()
            display = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") or "none"
            raise ViewerError(
                f"--spawn: the rerun viewer exited (status {code}"
                + (f": {reason}" if reason else "")
                + f"; display {display}); use --serve-web and open the printed URL in a browser"
            )
        now = time.monotonic()
        if listening_since is None and _listening(port):
            listening_since = now
        if listening_since is not None and now - listening_since >= SETTLE_S:
            err.close()  # the viewer keeps writing to the (unlinked) file; nothing reaches the terminal
            _VIEWERS.append(proc)
            return url
        if now - start > timeout_s:
            err.close()
            proc.kill()
            proc.wait()
            raise ViewerError(
                f"--spawn: the rerun viewer did not listen on port {port} within {timeout_s:g} s; "
                "use --serve-web and open the printed URL in a browser"
            )
        time.sleep(0.05)


_ANSI = re.compile(r"\x1b\[[0-9;]*m")
_SOURCE = re.compile(r" at \S+\.rs:\d+(:\d+)?")  # "os error at /usr/local/cargo/.../mod.rs:788"


def _last_error(err) -> str:
    """The viewer's last error line (``Error: ...``, else its last line), short and on one line."""
    err.seek(0)
    lines = [_ANSI.sub("", ln).strip() for ln in err.read()[-20000:].decode(errors="replace").splitlines()]
    lines = [ln for ln in lines if ln]
    errors = [ln for ln in lines if ln.startswith("Error")]
    line = (errors or lines or [""])[-1]
    line = _SOURCE.sub("", line.removeprefix("Error:").strip())
    return line if len(line) <= 200 else line[:197] + "..."
