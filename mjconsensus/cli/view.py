"""``mjconsensus view``: MuJoCo's interactive viewer with the controller running in real time."""

from __future__ import annotations

import argparse
import os
import sys

from mjconsensus.cli.common import UsageError, load_scenario, positive_float

__all__ = ["add_parser", "cmd_view", "display_problem"]


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add the subcommand of this module to ``sub``."""
    v = sub.add_parser(
        "view",
        help="watch a robot scenario run in MuJoCo's interactive viewer (needs a display)",
        description="Open MuJoCo's viewer with the scenario's controller running at --speed times real time, the "
        "active graph drawn as arrows from sender to receiver, arm numbers, t, sigma(t) and the link spread. "
        "Keys: Space pauses and resumes, Right arrow steps 10 ms while paused; the mouse turns the camera, "
        "Tab and Shift-Tab show the viewer's panels. Ends at --duration (simulated seconds) or when the window "
        "is closed.",
    )
    v.add_argument("scenario", help="a shipped robot scenario or a scenario .toml file of robot arms")
    v.add_argument("--duration", type=positive_float, help="simulated time [s] (default: the scenario's)")
    v.add_argument("--speed", type=positive_float, default=1.0, help="simulated seconds per wall second (default 1)")
    v.set_defaults(handler=cmd_view)


def display_problem() -> str | None:
    """Why no window can be opened here, in a few words, or None: the display is set and GLFW
    connects to it."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return "no display: DISPLAY (or WAYLAND_DISPLAY) is not set"
    try:
        import glfw
    except Exception as e:  # the library itself is missing or broken
        return f"GLFW, which opens the window, could not be loaded ({type(e).__name__}: {e})"
    errors: list[str] = []
    glfw.set_error_callback(lambda code, text: errors.append(text.decode() if isinstance(text, bytes) else str(text)))
    ok = glfw.init()
    glfw.set_error_callback(None)  # type: ignore[arg-type]  # None removes it (GLFW's API)
    if not ok:
        where = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
        return f"no display: GLFW could not connect to {where!r}" + (f" ({errors[-1]})" if errors else "")
    return None


def cmd_view(args: argparse.Namespace) -> int:
    """Run ``mjconsensus view``; the exit status."""
    problem = display_problem()  # before anything is built
    if problem is not None:
        print(f"mjconsensus: error: view needs a window: {problem}", file=sys.stderr)
        return 2
    from mjconsensus.scenarios.types import RobotScenario

    sc = load_scenario(args.scenario)
    if not isinstance(sc, RobotScenario):
        raise UsageError(f"view shows robot arms in MuJoCo; scenario {sc.name!r} is of kind {sc.kind!r}")
    from mjconsensus.outputs.interactive import watch

    def ready() -> None:
        print(f"{sc.name}: viewer open (Space pauses, Right arrow steps, closing the window stops)", flush=True)

    res = watch(sc, duration=args.duration, speed=args.speed, on_ready=ready)
    print(f"{sc.name}: viewer {res.status} at t = {res.t:.6g} s")
    if res.status == "diverged":
        print(f"mjconsensus: error: {res.message}", file=sys.stderr)
        return 1
    return 0
