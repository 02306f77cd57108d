#!/usr/bin/env python
"""Make the pictures in docs/ from the current code: run it after a change that alters them.

- ``docs/example1.png``: ``mjconsensus run example1 --plot`` (60 s);
- ``docs/mujoco-vs-reference.png``: ``mjconsensus compare --plot`` (20 s, every integrator);
- ``docs/video-frame.png``: a frame of ``mjconsensus run example1 --video`` (the graph's
  arrows and the overlay);
- ``docs/rerun-viewer.png``: rerun's web viewer, served by ``mjconsensus run example1
  --serve-web``, in headless Chromium (Debian's ``chromium``), at 1600 x 1000, once the
  recording is on screen.

Usage: python scripts/docs_figures.py [--only NAME ...] [--out DIR]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "support"))  # the Chromium driver the web-viewer test uses

RUN = [sys.executable, "-m", "mjconsensus", "run", "example1", "--no-progress"]
NAMES = ("example1", "compare", "video", "viewer")


def example1(out: Path) -> None:
    subprocess.run(RUN + ["--duration", "60", "--plot", str(out / "example1.png")], check=True)


def compare(out: Path) -> None:
    cmd = [sys.executable, "-m", "mjconsensus", "compare", "--duration", "20", "--quiet"]
    subprocess.run(cmd + ["--plot", str(out / "mujoco-vs-reference.png")], check=True)


def video(out: Path) -> None:
    import imageio.v2 as imageio

    with tempfile.TemporaryDirectory() as tmp:
        mp4 = Path(tmp) / "example1.mp4"
        subprocess.run(RUN + ["--duration", "4", "--video", str(mp4)], check=True, stdout=subprocess.DEVNULL)
        frames = imageio.mimread(mp4, format="FFMPEG", memtest=False)
    imageio.imwrite(out / "video-frame.png", frames[30])  # t = 1.5 s: G1 active, the arms far apart


def viewer(out: Path, *, wait_s: float = 180.0) -> None:
    from chromium import chromium

    proc = subprocess.Popen(
        RUN + ["--duration", "30", "--serve-web"],  # last: --serve-web takes an optional port
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        url = None
        for line in proc.stdout:
            if line.startswith("web viewer:"):
                url = line.split()[2]
            if line.startswith("serving the recording at"):
                break
        if url is None:
            raise RuntimeError("the command printed no web viewer URL")
        colours = np.array([(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189)], float)
        with chromium(width=1600, height=1000) as page:
            page.goto(url, width=1600, height=1000)
            deadline = time.monotonic() + wait_s
            shot = b""
            shown = False
            while time.monotonic() < deadline:
                time.sleep(3)
                last, shot = shot, page.screenshot()
                shown = shown or _shows_the_recording(shot, colours)
                if shown and shot == last:  # all of the recording is in and drawn: nothing moves any more
                    break
            else:
                raise RuntimeError("the web viewer did not show the whole recording in time")
        (out / "rerun-viewer.png").write_bytes(shot)
    finally:
        proc.send_signal(2)  # Ctrl-C ends the serving
        proc.wait(60)


def _shows_the_recording(png: bytes, colours: np.ndarray) -> bool:
    import io

    import imageio.v2 as imageio

    img = imageio.imread(io.BytesIO(png))[..., :3].astype(float)
    dist = np.linalg.norm(img[:, :, None, :] - colours[None, None], axis=-1)
    return bool((dist < 40).sum(axis=(0, 1)).min() > 1500)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="+", choices=NAMES, default=list(NAMES))
    ap.add_argument("--out", type=Path, default=ROOT / "docs")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for name in args.only:
        {"example1": example1, "compare": compare, "video": video, "viewer": viewer}[name](args.out)
        print(f"{name}: done")
    return 0


if __name__ == "__main__":
    sys.exit(main())
