"""A real X server for a test (Xvfb on a free display number) and its screenshots (xwd).

Skipped where Xvfb is missing; failed instead where CI says it is installed
(``MJCONSENSUS_REQUIRE_XVFB``, set by .ci/run).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import struct
import subprocess
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

__all__ = ["xvfb_display", "screenshot"]


def _require(tool: str) -> str:
    path = shutil.which(tool)
    if path is None:
        if os.environ.get("MJCONSENSUS_REQUIRE_XVFB"):
            pytest.fail(f"MJCONSENSUS_REQUIRE_XVFB is set, but {tool} is not on PATH")
        pytest.skip(f"{tool} is not installed (apt-get install xvfb x11-apps)")
    return path


@contextlib.contextmanager
def xvfb_display(width: int = 1024, height: int = 768) -> Iterator[str]:
    """Start Xvfb on a display number it picks itself (``-displayfd``); yield ``":N"``; stop it after."""
    xvfb = _require("Xvfb")
    _require("xwd")
    read, write = os.pipe()
    proc = subprocess.Popen(
        [xvfb, "-displayfd", str(write), "-screen", "0", f"{width}x{height}x24", "-nolisten", "tcp"],
        pass_fds=(write,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(write)
    try:
        with os.fdopen(read) as pipe:
            number = pipe.readline().strip()
        if not number:
            pytest.fail(f"Xvfb did not start (exit status {proc.poll()})")
        yield f":{number}"
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def screenshot(display: str, path: Path) -> np.ndarray:
    """The whole screen of ``display`` as an ``(H, W, 3)`` uint8 array (``xwd -root``, ZPixmap, 24/32 bits)."""
    with open(path, "wb") as f:
        subprocess.run(["xwd", "-root", "-silent", "-display", display], stdout=f, check=True, timeout=30)
    data = path.read_bytes()
    header = struct.unpack(">25I", data[:100])
    header_size, width, height, byte_order, bytes_per_line, ncolors = (
        header[0],
        header[4],
        header[5],
        header[7],
        header[12],
        header[19],
    )
    depth = bytes_per_line // width
    assert depth in (3, 4), f"unexpected xwd layout: {bytes_per_line} bytes per line of {width} pixels"
    pixels = np.frombuffer(data, np.uint8, count=bytes_per_line * height, offset=header_size + 12 * ncolors)
    pixels = pixels.reshape(height, bytes_per_line)[:, : width * depth].reshape(height, width, depth)
    # LSBFirst (0): B, G, R(, pad); MSBFirst: (pad,) R, G, B
    return pixels[..., [2, 1, 0]] if byte_order == 0 else pixels[..., depth - 3 :]
