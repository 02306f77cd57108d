"""``mjconsensus run``: simulate a scenario, print its summary, write its outputs."""

from __future__ import annotations

import argparse
import ipaddress
import sys
from collections.abc import Set as AbstractSet
from pathlib import Path
from typing import Any

from mjconsensus.cli.common import UsageError, load_scenario, output_path, positive_float
from mjconsensus.outputs.live import DEFAULT_SPAWN_PORT, DEFAULT_WEB_PORT
from mjconsensus.scenarios.fields import OUTPUT_KEYS  # the output options, and the keys of a file's [outputs]

__all__ = ["add_parser", "cmd_run"]


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add the subcommand of this module to ``sub``."""
    r = sub.add_parser("run", help="simulate a scenario and print a summary")
    r.add_argument("scenario", help="a shipped scenario (see 'mjconsensus scenarios') or a scenario .toml file")
    r.add_argument(
        "--duration", type=positive_float, help="simulated time [s] (a number of steps for discrete-time scenarios)"
    )
    r.add_argument("--dt", type=positive_float, help="sample/step time [s]")
    r.add_argument(
        "--engine", choices=("reference", "mujoco"), help="default: mujoco for robot arms, reference otherwise"
    )
    r.add_argument(
        "--summary",
        type=output_path,
        metavar="PATH",
        help="write the JSON summary here (default: the file's [outputs] summary)",
    )
    r.add_argument(
        "--allow-unproven",
        action="store_true",
        help="run even if the theorems' conditions (Hurwitz/Schur gains, UJQSC) fail; the summary lists them",
    )
    r.add_argument("--rrd", type=output_path, metavar="PATH", help="write a rerun recording (open with: rerun PATH)")
    r.add_argument(
        "--rrd-max-rate",
        type=positive_float,
        metavar="HZ",
        help="record at most HZ samples per simulated second (default: every sample)",
    )
    live = r.add_argument_group("watching the run as it goes (rerun viewer; each combines with --rrd)")
    live.add_argument(
        "--spawn",
        nargs="?",
        const=DEFAULT_SPAWN_PORT,
        type=_port,
        metavar="PORT",
        help=f"start rerun's desktop viewer listening on PORT (default {DEFAULT_SPAWN_PORT}; a viewer already "
        "there is used) and stream the run into it",
    )
    live.add_argument(
        "--connect",
        metavar="URL",
        help="stream the run to a rerun viewer or gRPC server already running, e.g. one started with "
        "'rerun --serve-web' on another machine: rerun+http://HOST:9876/proxy",
    )
    live.add_argument(
        "--serve-web",
        nargs="?",
        const=0,
        type=_port,
        metavar="PORT",
        help=f"host rerun's web viewer on PORT (default {DEFAULT_WEB_PORT}, or a free port) and a gRPC server, "
        "print the URL, stream the run, and keep serving after it until Ctrl-C",
    )
    live.add_argument(
        "--grpc-port",
        type=_port,
        metavar="PORT",
        help="with --serve-web: the port of the gRPC server that holds the recording (default 9876, or a free port)",
    )
    live.add_argument(
        "--grpc-bind",
        metavar="ADDRESS",
        help="with --serve-web: the address that gRPC server listens on (default 0.0.0.0, every interface; "
        "127.0.0.1: this machine only). The web viewer's page (no data) always listens on every interface",
    )
    r.add_argument("--plot", type=output_path, metavar="PATH", help="write the paper-style figure (.png, .pdf or .svg)")
    r.add_argument("--video", type=output_path, metavar="PATH", help="render the arms offscreen to MP4 (mujoco engine)")
    r.add_argument(
        "--video-fps", type=positive_float, default=20.0, metavar="FPS", help="video frame rate (default 20)"
    )
    r.add_argument(
        "--no-overlay",
        action="store_true",
        help="video without its text overlay (time, sigma(t), link-angle spread); the graph's arrows stay",
    )
    # --- the scenario file's [outputs], switched off from the command line ---
    r.add_argument(
        "--no-outputs",
        action="store_true",
        help="write none of the scenario file's [outputs] (an output option given here is still written)",
    )
    for key in OUTPUT_KEYS:
        r.add_argument(f"--no-{key}", action="store_true", help=f"do not write the scenario file's [outputs] {key}")
    # ---
    r.add_argument(
        "--no-progress", action="store_true", help="no progress bar (it is off anyway when not on a terminal)"
    )
    r.add_argument(
        "--controller",
        choices=("auto", "native", "python"),
        help="mujoco engine: compiled C callback (native), the readable Python one, or native "
        "falling back to Python if it cannot be built (auto, the default)",
    )
    r.set_defaults(handler=cmd_run)


def _port(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a port number 1..65535, got {text!r}") from None
    if not 1 <= v <= 65535:
        raise argparse.ArgumentTypeError(f"expected a port number 1..65535, got {text!r}")
    return v


def _file_outputs(args, sc) -> dict[str, Path]:
    """The scenario file's ``[outputs]`` that this run writes: none with ``--no-outputs``, and
    none that ``--no-<key>`` switches off; an option giving a path replaces the file's."""
    for key in OUTPUT_KEYS:
        if getattr(args, f"no_{key}") and getattr(args, key) is not None:
            raise UsageError(f"--no-{key} and --{key} contradict each other: give one of them")
    if args.no_outputs:
        return {}
    return {k: Path(v) for k, v in sc.outputs.items() if k in OUTPUT_KEYS and not getattr(args, f"no_{k}")}


def _output_paths(args, sc):
    from mjconsensus.outputs.paths import OutputPaths

    from_file = _file_outputs(args, sc)

    def pick(flag, key):
        value = getattr(args, flag)
        return from_file.get(key) if value is None else value

    return OutputPaths(
        summary=pick("summary", "summary"),
        rrd=pick("rrd", "rrd"),
        plot=pick("plot", "plot"),
        video=pick("video", "video"),
        rrd_max_rate_hz=args.rrd_max_rate,
        video_fps=args.video_fps,
        video_overlay=not args.no_overlay,
        progress=False if args.no_progress else None,
    )


def cmd_run(args: argparse.Namespace) -> int:
    """Run ``mjconsensus run``; the exit status.

    SIGINT, SIGTERM and SIGHUP from here on: the first stops the simulation (or the video
    rendering) where it is and what was computed is written; a second stops at once
    (docs/promises.md).
    """
    from mjconsensus._util.signals import stop_requests

    with stop_requests() as stop:
        return _run(args, stop)


def _run(args: argparse.Namespace, stop) -> int:
    from mjconsensus.scenarios.loader import scenario_file
    from mjconsensus.simulation.runner import default_engine
    from mjconsensus.theory.schedules import n_steps

    # --duration/--dt go through the loader, so they are validated like the file's values.
    sc = load_scenario(
        args.scenario,
        allow_unproven=args.allow_unproven,
        overrides={"duration": args.duration, "dt": args.dt},
        options={"duration": "--duration", "dt": "--dt"},
    )
    paths = _output_paths(args, sc)
    engine = args.engine or default_engine(sc)
    _check_engine_takes(sc, engine, args.scenario)
    if args.controller is not None and engine != "mujoco":
        raise UsageError(f"--controller chooses the MuJoCo control callback; this run is on the {engine} engine")
    if paths.video is not None and args.video is None and engine != "mujoco":
        raise UsageError(
            f"the scenario file's [outputs] video ({paths.video}) renders the MuJoCo arms; this run is on the "
            f"{engine} engine (--no-video or --no-outputs skips the file's outputs)"
        )
    targets = _live_targets(args)
    try:
        if engine == "mujoco":
            from mjconsensus._util.gl import check_gl_choice

            check_gl_choice()
        paths.check_options(engine=engine, discrete=sc.kind == "discrete", dt=sc.dt)
        _check_memory(sc, engine, paths)
        targets = targets.check()  # the viewer or server is there, the ports are free
        paths.check_files(inputs=(scenario_file(args.scenario),))
    except ValueError as e:
        raise UsageError(str(e)) from None
    if stop():
        print(f"mjconsensus: stopped by {stop.name} before the run started; nothing was written", file=sys.stderr)
        return stop.exit_status
    total = n_steps(sc.duration, sc.dt)
    live = _open_live(targets, sc, paths, total)  # before the run: a viewer shows it from the start
    try:
        return _run_live(args, stop, sc, engine, paths, total, live)
    finally:
        if live is not None:
            live.close()  # a problem a viewer had was said above


def _run_live(args: argparse.Namespace, stop, sc, engine: str, paths, total: int, live) -> int:
    """The run and its outputs (and its live stream, if ``live``); the exit status."""
    from mjconsensus._util.progress import progress_hook
    from mjconsensus.outputs.summary import summary
    from mjconsensus.outputs.writers import write_outputs
    from mjconsensus.simulation.runner import run

    unavailable: tuple[type[BaseException], ...] = ()
    if engine == "mujoco":
        from mjconsensus.simulation.native import NativeUnavailable

        unavailable = (NativeUnavailable,)
    try:
        with progress_hook(total, enabled=False if args.no_progress else None) as hook:
            try:
                options: dict[str, Any] = {"controller": args.controller or "auto"} if engine == "mujoco" else {}
                if live is not None and engine == "mujoco":
                    options["on_chunk"] = live.on_chunk
                res = run(sc, engine=engine, progress=hook, **options)
            except ValueError as e:
                raise UsageError(str(e)) from None
            except unavailable as e:
                raise UsageError(
                    f"the native controller is unavailable ({e}); use --controller auto or python"
                ) from None
        if stop.count >= 2:  # a second signal during the run: stop at once
            raise KeyboardInterrupt
        s = summary(res)
    except KeyboardInterrupt:
        print(f"mjconsensus: stopped by {stop.name or 'SIGINT'} during the run; nothing was written", file=sys.stderr)
        return stop.exit_status or 130
    _print_summary(
        s,
        "steps" if res.trajectory.discrete else "s",
        beyond_paper=_beyond_paper(res.scenario),
        measured=_measured_component(res.scenario),
    )
    reached = f"t = {s['time_reached']:g} s" if not res.trajectory.discrete else f"step {s['steps']}"
    if res.trajectory.status == "diverged" or (res.trajectory.status == "interrupted" and not stop()):
        print(f"mjconsensus: {res.trajectory.message}; writing what was computed up to {reached}", file=sys.stderr)
    if "out_of_memory" in res.trajectory.extra:
        print(f"mjconsensus: error: {res.trajectory.extra['out_of_memory']}", file=sys.stderr)
    out = write_outputs(res, paths, summary_data=s, live=live)
    if live is not None and live.flush_problem is not None:  # a viewer closed: the run and the files are whole
        print(f"mjconsensus: warning: a viewer did not take the whole run: {live.flush_problem}", file=sys.stderr)
    for kind, path in out.written.items():
        print(f"{kind} written to {path}")
    for message in out.failed.values():
        print(f"mjconsensus: error: {message}", file=sys.stderr)
    if stop():
        print(f"mjconsensus: {_stopped_message(stop, res, out, reached)}", file=sys.stderr)
        return stop.exit_status
    code = {"completed": 0, "diverged": 1, "interrupted": 130}[s["status"]]
    code = 1 if (out.failed or "out_of_memory" in res.trajectory.extra) and code == 0 else code
    if live is not None and "web" in live.urls:
        _serve_until_stopped(live.urls["web"], stop)  # Ctrl-C ends the serving: the run's own status
    return code


def _check_engine_takes(sc, engine: str, label: str) -> None:
    """``--engine reference`` on arms with effects the reference does not model: refused, naming the file."""
    from mjconsensus.scenarios.robot_effects import reference_refusal
    from mjconsensus.scenarios.types import RobotScenario

    if engine == "reference" and isinstance(sc, RobotScenario):
        refusal = reference_refusal(sc)
        if refusal is not None:
            raise UsageError(f"{label}: --engine reference: {refusal.reason}")


def _live_targets(args):
    from mjconsensus.outputs.live import LiveTargets

    for flag, given in (("--grpc-port", args.grpc_port), ("--grpc-bind", args.grpc_bind)):
        if given is not None and args.serve_web is None:
            raise UsageError(f"{flag} sets the gRPC server that --serve-web hosts; it needs --serve-web")
    return LiveTargets(
        spawn=args.spawn is not None,
        spawn_port=args.spawn or DEFAULT_SPAWN_PORT,
        connect=args.connect,
        serve_web=args.serve_web is not None,
        web_port=args.serve_web or None,
        grpc_port=args.grpc_port,
        grpc_bind=args.grpc_bind or "0.0.0.0",
    )


def _open_live(targets, sc, paths, total: int):
    """The run's live stream (which also writes the .rrd), or None when no viewer was asked for."""
    from mjconsensus.outputs.live import LiveRecording

    if not targets.any:
        return None
    try:
        live = LiveRecording(
            sc,
            targets,
            rrd=paths.rrd,
            planned_steps=total,
            dt=sc.dt,
            max_rate_hz=paths.rrd_max_rate_hz,
            camera="front" if paths.video is not None else None,
        )
    except (ValueError, RuntimeError) as e:  # RuntimeError: rerun could not listen on a port
        raise UsageError(" ".join(str(e).split())) from None
    for kind, label in (("spawn", "streaming to the rerun viewer at"), ("connect", "streaming to")):
        if kind in live.urls:
            print(f"{label} {live.urls[kind]}", flush=True)
    if "web" in live.urls:
        print(f"web viewer: {live.urls['web']}", flush=True)
        forward = f"forward ports {targets.web_port} and {targets.grpc_port} with ssh -L"
        local = ipaddress.ip_address(targets.grpc_bind).is_loopback
        print(
            f"  (from another machine: {forward}; the gRPC server listens on {targets.grpc_bind} only)"
            if local
            else f"  (from another machine: put this machine's name for localhost, or {forward})",
            flush=True,
        )
    return live


def _serve_until_stopped(url: str, stop) -> None:
    import time

    print(f"serving the recording at {url} until Ctrl-C", flush=True)
    while not stop():
        time.sleep(0.1)


def _stopped_message(stop, res, out, reached: str) -> str:
    """One line: which signal stopped the run, where, what was kept and what was not written."""
    when = f"at {reached}" if res.trajectory.status == "interrupted" else "after the run"
    kept = [f"the {OUTPUT_NAMES[kind]} ({path})" for kind, path in out.written.items()]
    if out.interrupted and "video" in out.written:
        kept[list(out.written).index("video")] = f"the video ({out.written['video']}; {out.interrupted})"
    text = f"stopped by {stop.name} {when}; kept " + (", ".join(kept) if kept else "nothing")
    if out.not_written:
        text += f"; not written (a second signal): {', '.join(OUTPUT_NAMES[k] for k in out.not_written)}"
    if out.failed:
        text += f"; failed: {', '.join(OUTPUT_NAMES[k] for k in out.failed)}"
    return text


OUTPUT_NAMES = {"summary": "summary", "rrd": "recording", "plot": "plot", "video": "video"}


def _beyond_paper(sc) -> set[str]:
    """The ``unproven`` entries that are settings beyond the paper, not failed conditions."""
    from mjconsensus.scenarios.conditions import check_conditions

    return {f.reason for f in check_conditions(sc) if f.advisory}


def _check_memory(sc, engine: str, paths) -> None:
    """``ValueError`` for a run whose arrays would not fit in this machine's physical memory."""
    from mjconsensus.simulation.limits import check_recording, check_run

    check_run(sc, engine, video_fps=paths.video_fps if paths.video is not None else None, video_size=paths.video_size)
    if paths.rrd is not None:
        check_recording(sc, option="--rrd")


SHOWN_AGENTS = 6  # rows of the final-state table; the summary JSON has them all
NUMBER_WIDTH = 13  # the longest "%.6g": -1.23457e-100


def _table(label: str, columns: list[str], rows: list[list[float]]) -> list[str]:
    """Rows ``label 1..N`` under labelled columns, at most SHOWN_AGENTS of them; two spaces at
    least between columns, whatever the numbers."""
    width = max(NUMBER_WIDTH, *(len(c) for c in columns)) + 2
    lines = [" " * 10 + "".join(f"{c:>{width}}" for c in columns)]
    for i, row in enumerate(rows[:SHOWN_AGENTS]):
        lines.append(f"{label} {i + 1:<{9 - len(label)}}" + "".join(f"{x:>{width}.6g}" for x in row))
    if len(rows) > SHOWN_AGENTS:
        lines.append(f"... and {len(rows) - SHOWN_AGENTS} more {label}s (every one is in the summary JSON)")
    return lines


def _measured_component(sc) -> int | None:
    """The state component (0-based) the agents' output ``y = C x`` is, if ``C`` picks one out."""
    import numpy as np

    C = getattr(sc, "C", None)
    if C is None:
        return None
    picked = np.flatnonzero(np.asarray(C, float).ravel())
    return int(picked[0]) if len(picked) == 1 else None


def _print_summary(
    s: dict, unit: str, *, beyond_paper: AbstractSet[str] = frozenset(), measured: int | None = None
) -> None:
    reached = f"{s['steps']} steps" if unit == "steps" else f"{s['time_reached']:g} s in {s['steps']} steps"
    print(f"{s['scenario']} on {s['engine']}: {s['status']}, {reached}, {s['wall_time_s']:.2f} s wall")
    if "final_q_link" in s:  # the states x1..x4 of an arm mix rad, rad/s, rad/s^2, rad/s^3: the angles instead
        print(
            f"spread of the link angles (max_i - min_i): {s['spread_q_link']:.3e} rad, "
            f"of the rotor angles {s['spread_q_rotor']:.3e} rad"
        )
        print("final joint angles and velocities:")
        cols = ["q_link [rad]", "q_rotor [rad]", "dq_link [rad/s]", "dq_rotor [rad/s]"]
        keys = ("final_q_link", "final_q_rotor", "final_dq_link", "final_dq_rotor")
        rows = [list(r) for r in zip(*(s[k] for k in keys))]
        print("\n".join(_table("arm", cols, rows)))
        tta = s["time_to_agreement_s"]
        print(
            f"time to agreement (link spread < {s['time_to_agreement_tol_rad']:g} rad): "
            + ("not reached" if tta is None else f"{tta:g} s")
        )
    else:  # one spread per component: they have units of their own
        final = s["final_state"]
        m = len(final[0])
        spreads = [max(r[j] for r in final) - min(r[j] for r in final) for j in range(m)]
        print(
            "spread of the final states (max_i - min_i): "
            + ", ".join(f"x{j + 1} {v:.3e}" for j, v in enumerate(spreads))
        )
        output = "" if measured is None else f"; the agents measure x{measured + 1}"
        print(f"final state (x1..x{m} of each agent{output}):")
        print("\n".join(_table("agent", [f"x{j + 1}" for j in range(m)], final)))
    if "final_estimate_error" in s:
        print(
            f"largest observer error at the end (max over agents and components of |estimate - x|): "
            f"{s['final_estimate_error']:.3e}"
        )
    if "peak_torque" in s:
        print(f"largest torque applied: {s['peak_torque']:.4g} N m")
    if "messages_lost_fraction" in s:
        print(f"messages lost: {s['messages_lost_fraction']:.2%} of {s['messages_sent']}")
    if "mujoco_warnings" in s:
        raised = {k: v for k, v in s["mujoco_warnings"].items() if v}
        print("MuJoCo warnings:", ", ".join(f"{k}={v}" for k, v in raised.items()) if raised else "none")
    for reason in s.get("unproven", []):
        if reason in beyond_paper:
            print(f"beyond what the paper proves: {reason}")
        else:
            print(f"theorem condition that does not hold (run allowed by --allow-unproven): {reason}")
