"""``mjconsensus run``: simulate a scenario, print its summary, write its outputs."""

from __future__ import annotations

import argparse
import ipaddress
import sys
from pathlib import Path

from mjconsensus.cli.common import UsageError, load_scenario, output_path, positive_float
from mjconsensus.outputs.registry import OUTPUTS, output  # the output options, and the keys of a file's [outputs]
from mjconsensus.outputs.viewer import DEFAULT_SPAWN_PORT, DEFAULT_WEB_PORT, VIEWER_TIMEOUT_S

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
    for o in OUTPUTS:  # --summary, --trajectory, --video, --rrd, --plot: each also a key of a file's [outputs]
        r.add_argument(
            o.flag, type=output_path, metavar="PATH", help=f"{o.help} (default: the file's [outputs] {o.name})"
        )
    r.add_argument(
        "--allow-unproven",
        action="store_true",
        help="run even if the theorems' conditions (Hurwitz/Schur gains, UJQSC) fail; the summary lists them",
    )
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
        "'rerun --serve-web' on another machine: rerun+http://HOST:9876/relay (or /proxy, or the web viewer "
        "link it prints)",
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
        "--viewer-timeout",
        type=positive_float,
        metavar="S",
        help=f"at the end of the run, how long a viewer or server may take to receive the data (default "
        f"{VIEWER_TIMEOUT_S:g} s), then to close the connection (at most 5 s); one that takes longer is given up "
        "on with a warning",
    )
    live.add_argument(
        "--grpc-bind",
        metavar="ADDRESS",
        help="with --serve-web: the address that gRPC server listens on (default 0.0.0.0, every interface; "
        "127.0.0.1: this machine only). The web viewer's page (no data) always listens on every interface",
    )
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
    for o in OUTPUTS:
        r.add_argument(
            f"--no-{o.name}", action="store_true", help=f"do not write the scenario file's [outputs] {o.name}"
        )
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


def _output_plan(args, sc, scenario_path: Path):
    """The outputs this run writes: each option given, else the scenario file's ``[outputs]``
    entry unless ``--no-outputs`` or ``--no-<name>`` switches it off."""
    from mjconsensus.outputs.registry import OutputPlan

    files, sources, hints = {}, {}, {}
    for o in OUTPUTS:
        given, off = getattr(args, o.name), getattr(args, f"no_{o.name}")
        if off and given is not None:
            raise UsageError(f"--no-{o.name} and {o.flag} contradict each other: give one of them")
        if given is not None:
            files[o.name], sources[o.name] = given, o.flag
        elif o.name in sc.outputs and not (off or args.no_outputs):
            files[o.name], sources[o.name] = Path(sc.outputs[o.name]), f"the scenario file's [outputs] {o.name}"
            hints[o.name] = f"{o.flag} PATH replaces it; --no-{o.name} or --no-outputs skips the file's outputs"
    return OutputPlan(
        files=files,
        sources=sources,
        skip_hint=hints,
        inputs=(scenario_path,),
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


# how the request's messages spell the options of this command
OPTION_NAMES = {"engine": "--engine", "controller": "--controller", "duration": "--duration", "dt": "--dt"}


def _run(args: argparse.Namespace, stop) -> int:
    from mjconsensus.scenarios.loader import scenario_file
    from mjconsensus.simulation.request import make_request

    # --duration/--dt go through the loader, so they are validated like the file's values.
    sc = load_scenario(
        args.scenario,
        allow_unproven=args.allow_unproven,
        overrides={"duration": args.duration, "dt": args.dt},
        options={"duration": "--duration", "dt": "--dt"},
    )
    plan = _output_plan(args, sc, scenario_file(args.scenario))
    targets = _live_targets(args)
    try:
        # every rule of the run, its outputs and the machine's limits: checked once, as mc.run checks them
        request = make_request(
            sc,
            engine=args.engine,
            controller=args.controller,
            outputs=plan,
            names=OPTION_NAMES,
            label=args.scenario,
            allow_unproven=args.allow_unproven,
        )
        if request.engine == "mujoco":
            from mjconsensus._util.gl import check_gl_choice

            check_gl_choice()
        if targets is not None:
            targets = targets.check()  # the viewer or server is there, the ports are free
    except ValueError as e:
        raise UsageError(str(e)) from None
    if stop():
        print(f"mjconsensus: stopped by {stop.name} before the run started; nothing was written", file=sys.stderr)
        return stop.exit_status
    live = _open_live(
        targets, request.scenario, plan, request.steps
    )  # before the run: a viewer shows it from the start
    try:
        return _run_live(args, stop, request, plan, live)
    finally:
        if live is not None:
            live.close()  # a problem a viewer had was said above


def _run_live(args: argparse.Namespace, stop, request, plan, live) -> int:
    """The run and its outputs (and its live stream, if ``live``); the exit status."""
    from mjconsensus._util.progress import progress_hook
    from mjconsensus.outputs.registry import write_outputs
    from mjconsensus.outputs.summary import summary
    from mjconsensus.simulation.request import with_options
    from mjconsensus.simulation.runner import run_request

    unavailable: tuple[type[BaseException], ...] = ()
    if request.engine == "mujoco":
        from mjconsensus.simulation.native import NativeUnavailable

        unavailable = (NativeUnavailable,)
        if live is not None:
            request = with_options(request, on_chunk=live.on_chunk)
    try:
        with progress_hook(request.steps, enabled=False if args.no_progress else None) as hook:
            try:
                res = run_request(request, progress=hook)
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
    print(s.format_text())
    reached = f"t = {s.time_reached:g} s" if not s.discrete else f"step {s.steps}"
    if res.trajectory.status == "diverged" or (res.trajectory.status == "interrupted" and not stop()):
        print(f"mjconsensus: {res.trajectory.message}; writing what was computed up to {reached}", file=sys.stderr)
    if s.out_of_memory is not None:
        print(f"mjconsensus: error: {s.out_of_memory}", file=sys.stderr)
    out = write_outputs(res, plan, summary_data=s, live=live)
    if live is not None and live.flush_problem is not None:  # a viewer closed: the run and the files are whole
        print(f"mjconsensus: warning: a viewer did not take the whole run: {live.flush_problem}", file=sys.stderr)
    for name, path in out.written.items():
        print(f"{name} written to {path}")
    for message in out.failed.values():
        print(f"mjconsensus: error: {message}", file=sys.stderr)
    if stop():
        print(f"mjconsensus: {_stopped_message(stop, res, out, reached)}", file=sys.stderr)
        return stop.exit_status
    code = {"completed": 0, "diverged": 1, "interrupted": 130}[s.status]
    code = 1 if (out.failed or s.out_of_memory is not None) and code == 0 else code
    if live is not None and "web" in live.urls:
        _serve_until_stopped(live.urls["web"], stop)  # Ctrl-C ends the serving: the run's own status
    return code


def _live_targets(args):
    """Where the live stream goes, or None when no viewer is asked for (the live module is then not imported)."""
    for flag, given in (("--grpc-port", args.grpc_port), ("--grpc-bind", args.grpc_bind)):
        if given is not None and args.serve_web is None:
            raise UsageError(f"{flag} sets the gRPC server that --serve-web hosts; it needs --serve-web")
    if args.spawn is None and args.connect is None and args.serve_web is None:
        if args.viewer_timeout is not None:
            raise UsageError(
                "--viewer-timeout sets how long a live viewer is waited for; it needs --spawn, --connect or --serve-web"
            )
        return None
    from mjconsensus.outputs.live import LiveTargets

    return LiveTargets(
        spawn=args.spawn is not None,
        spawn_port=args.spawn or DEFAULT_SPAWN_PORT,
        connect=args.connect,
        serve_web=args.serve_web is not None,
        web_port=args.serve_web or None,
        grpc_port=args.grpc_port,
        grpc_bind=args.grpc_bind or "0.0.0.0",
        viewer_timeout_s=VIEWER_TIMEOUT_S if args.viewer_timeout is None else args.viewer_timeout,
    )


def _open_live(targets, sc, plan, total: int):
    """The run's live stream (which also writes the .rrd), or None when no viewer was asked for."""
    if targets is None or not targets.any:
        return None
    from mjconsensus.outputs.live import LiveRecording

    try:
        live = LiveRecording(
            sc,
            targets,
            rrd=plan.path("rrd"),
            planned_steps=total,
            dt=sc.dt,
            max_rate_hz=plan.rrd_max_rate_hz,
            camera="front" if plan.path("video") is not None else None,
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
    kept = [f"the {output(name).label} ({path})" for name, path in out.written.items()]
    if out.interrupted and "video" in out.written:
        kept[list(out.written).index("video")] = f"the video ({out.written['video']}; {out.interrupted})"
    text = f"stopped by {stop.name} {when}; kept " + (", ".join(kept) if kept else "nothing")
    if out.not_written:
        text += f"; not written (a second signal): {', '.join(output(k).label for k in out.not_written)}"
    if out.failed:
        text += f"; failed: {', '.join(output(k).label for k in out.failed)}"
    return text
