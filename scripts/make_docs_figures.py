#!/usr/bin/env python
"""Make the figures in docs/ from runs of the shipped scenarios, through the public API.

Usage: python scripts/make_docs_figures.py [--out docs] [--duration S] [--viewer]

- docs/example1.png: Example 1 in MuJoCo (RK4, dt = 1 ms, 60 s), the paper's Fig. 3, with the
  consensus error on a log scale;
- docs/mujoco-vs-reference.png: ``mjconsensus compare --plot`` (every integrator, dt = 4, 2,
  1 ms, 20 s): the difference per arm, and RK4's fourth order;
- docs/video-frame.png: a frame of ``mjconsensus run example1 --video`` at t = 1.5 s, with the
  active graph's arrows and the overlay;
- with ``--viewer``, docs/rerun-viewer.png: rerun's web viewer served by ``mjconsensus run
  example1 --serve-web`` (30 s), in headless Chromium (Debian's ``chromium``) at 1600 x 1000,
  once the whole recording is drawn (a minute or two in Chromium's software renderer).

``--duration`` shortens every run (for a quick check; the docs' figures use the defaults).
"""

from __future__ import annotations

import argparse
import io
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import mjconsensus as mc
from mjconsensus.cli import main as command

ROOT = Path(__file__).resolve().parents[1]
AGENT_RGB = np.array([(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189)], float)


def example1(out: Path, duration: float | None) -> None:
    result = mc.run("example1", duration=duration)
    print(f"example1 on {result.engine}: {result.trajectory.status}, spread {mc.summary(result)['spread_q_link']:.2e}")
    print(f"written: {mc.write_figure(result, out / 'example1.png')}")


def compare(out: Path, duration: float | None) -> None:
    path = out / "mujoco-vs-reference.png"
    code = command(["compare", "--duration", str(duration or 20.0), "--plot", str(path), "--quiet"])
    if code != 0:
        raise RuntimeError(f"mjconsensus compare exited with status {code}")


def video_frame(out: Path, duration: float | None) -> None:
    import imageio.v2 as imageio

    result = mc.run("example1", duration=min(duration or 4.0, 4.0))
    frames = mc.render_video(result, fps=20, size=(640, 360), progress=False)
    k = min(30, len(frames.images) - 1)  # t = 1.5 s: G1 active, the arms far apart
    imageio.imwrite(out / "video-frame.png", frames.images[k])
    print(f"written: {out / 'video-frame.png'} (t = {frames.times[k]:g} s)")


def viewer(out: Path, duration: float | None, *, wait_s: float = 240.0) -> None:
    sys.path.insert(0, str(ROOT / "tests" / "support"))  # the Chromium driver the web-viewer test uses
    from chromium import chromium

    run = [sys.executable, "-m", "mjconsensus", "run", "example1", "--no-progress", "--duration", str(duration or 30)]
    proc = subprocess.Popen(run + ["--serve-web"], stdout=subprocess.PIPE, text=True)  # last: PORT is optional
    try:
        url = None
        assert proc.stdout is not None
        for line in proc.stdout:
            if line.startswith("web viewer:"):
                url = line.split()[2]
            if line.startswith("serving the recording at"):
                break
        if url is None:
            raise RuntimeError("the command printed no web viewer URL")
        with chromium(width=1600, height=1000) as page:
            page.goto(url, width=1600, height=1000)
            deadline, shot, shown = time.monotonic() + wait_s, b"", False
            while time.monotonic() < deadline:
                time.sleep(3)
                last, shot = shot, page.screenshot()
                shown = shown or _shows_every_arm(shot)
                if shown and shot == last:  # all of the recording is in and drawn: nothing moves any more
                    break
            else:
                raise RuntimeError("the web viewer did not show the whole recording in time")
        (out / "rerun-viewer.png").write_bytes(shot)
        print(f"written: {out / 'rerun-viewer.png'}")
    finally:
        proc.send_signal(2)  # Ctrl-C ends the serving
        proc.wait(60)


def _shows_every_arm(png: bytes) -> bool:
    """The screenshot has every arm's colour in quantity (the plots' lines), not a loading screen."""
    import imageio.v2 as imageio

    img = imageio.imread(io.BytesIO(png))[..., :3].astype(float)
    dist = np.linalg.norm(img[:, :, None, :] - AGENT_RGB[None, None], axis=-1)
    return bool((dist < 40).sum(axis=(0, 1)).min() > 1500)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs")
    ap.add_argument("--duration", type=float, help="simulated seconds of every run (default: each figure's own)")
    ap.add_argument("--viewer", action="store_true", help="also the web viewer's screenshot (needs chromium)")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    example1(args.out, args.duration)
    compare(args.out, args.duration)
    video_frame(args.out, args.duration)
    if args.viewer:
        viewer(args.out, args.duration)
    return 0


if __name__ == "__main__":
    sys.exit(main())
