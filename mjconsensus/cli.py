"""The ``mjconsensus`` command."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

from .config import ScenarioError

__all__ = ["main"]


class UsageError(Exception):
    """Bad input: reported in one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, no usage dump
        raise UsageError(message)


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not np.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive finite number, got {text!r}")
    return v


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="mjconsensus", description="Consensus of high-order agents under switching directed graphs.")
    sub = p.add_subparsers(dest="command", parser_class=_Parser)
    r = sub.add_parser("run", help="simulate a scenario and print a summary")
    r.add_argument("scenario", help="a shipped scenario (see 'mjconsensus scenarios') or a scenario .toml file")
    r.add_argument("--duration", type=_positive_float, help="simulated time [s] (a number of steps for discrete-time scenarios)")
    r.add_argument("--dt", type=_positive_float, help="sample/step time [s]")
    r.add_argument("--engine", choices=("reference", "mujoco"), help="default: mujoco for robot arms, reference otherwise")
    r.add_argument("--summary", type=Path, metavar="PATH", help="write the JSON summary here (default: the file's [outputs] summary)")
    r.add_argument("--allow-unproven", action="store_true",
                   help="run even if the theorems' conditions (Hurwitz/Schur gains, UJQSC) fail; the summary lists them")
    r.add_argument("--rrd", type=Path, metavar="PATH", help="write a rerun recording (open with: rerun PATH)")
    r.add_argument("--rrd-max-rate", type=_positive_float, metavar="HZ",
                   help="record at most HZ samples per simulated second (default: every sample)")
    r.add_argument("--plot", type=Path, metavar="PATH", help="write the paper-style figure (.png, .pdf or .svg)")
    r.add_argument("--video", type=Path, metavar="PATH", help="render the arms offscreen to MP4 (mujoco engine)")
    r.add_argument("--video-fps", type=_positive_float, default=20.0, metavar="FPS", help="video frame rate (default 20)")
    r.add_argument("--no-progress", action="store_true", help="no progress bar (it is off anyway when not on a terminal)")
    r.add_argument("--controller", choices=("auto", "native", "python"),
                   help="mujoco engine: compiled C callback (native), the readable Python one, or native "
                        "falling back to Python if it cannot be built (auto, the default)")
    t = sub.add_parser("topology", help="UJQSC verdict of a scenario's switching graphs")
    t.add_argument("scenario", help="a shipped scenario or a scenario .toml file")
    t.add_argument("--json", action="store_true", help="print JSON")
    from .bench import add_arguments as add_bench_arguments  # cheap: MuJoCo is imported only to run

    b = sub.add_parser("bench", help="time the MuJoCo demo against raw physics (--json PATH for the results)")
    add_bench_arguments(b)
    sub.add_parser("scenarios", help="list the shipped scenarios")
    s = sub.add_parser("show", help="print a scenario, resolved, as a scenario file")
    s.add_argument("scenario", help="a shipped scenario or a scenario .toml file")
    s.add_argument("--allow-unproven", action="store_true", help="show it even if the theorems' conditions fail")
    return p


def load_scenario(spec: str, *, allow_unproven: bool = False, overrides: dict | None = None):
    """A shipped name or a .toml path; bad input raises ScenarioError (exit status 2)."""
    from .config import resolve

    return resolve(spec, allow_unproven=allow_unproven, overrides=overrides)


def _fmt_row(v) -> str:
    return "[" + ", ".join(f"{x: .6g}" for x in v) + "]"


def _output_paths(args, sc):
    from .outputs import OutputPaths

    def pick(flag, key):
        value = getattr(args, flag)
        if value is None and key in sc.outputs:
            value = Path(sc.outputs[key])
        return value

    return OutputPaths(summary=pick("summary", "summary"), rrd=pick("rrd", "rrd"), plot=pick("plot", "plot"),
                       video=pick("video", "video"), rrd_max_rate_hz=args.rrd_max_rate, video_fps=args.video_fps,
                       progress=False if args.no_progress else None)


def cmd_run(args) -> int:
    from .config import scenario_file
    from .outputs import write_outputs
    from .progress import progress_hook
    from .runner import default_engine, run, summary
    from .schedules import n_steps

    # --duration/--dt go through the loader, so they are validated like the file's values.
    sc = load_scenario(args.scenario, allow_unproven=args.allow_unproven,
                       overrides={"duration": args.duration, "dt": args.dt})
    paths = _output_paths(args, sc)
    engine = args.engine or default_engine(sc)
    if args.controller is not None and engine != "mujoco":
        raise UsageError(f"--controller chooses the MuJoCo control callback; this run is on the {engine} engine")
    try:
        paths.check_options(engine=engine, discrete=sc.kind == "discrete", dt=sc.dt)
        _check_memory(sc, engine, paths)
        paths.check_files(inputs=(scenario_file(args.scenario),))  # last: it creates missing folders
    except ValueError as e:
        raise UsageError(str(e)) from None
    total = n_steps(sc.duration, sc.dt)
    unavailable: tuple[type[BaseException], ...] = ()
    if engine == "mujoco":
        from .native import NativeUnavailable

        unavailable = (NativeUnavailable,)
    with progress_hook(total, enabled=False if args.no_progress else None) as hook:
        try:
            options = {"controller": args.controller or "auto"} if engine == "mujoco" else {}
            res = run(sc, engine=engine, progress=hook, **options)
        except ValueError as e:
            raise UsageError(str(e)) from None
        except unavailable as e:
            raise UsageError(f"the native controller is unavailable ({e}); use --controller auto or python") from None
    s = summary(res)
    _print_summary(s, "steps" if res.trajectory.discrete else "s")
    if res.trajectory.status != "completed":
        print(f"mjconsensus: {res.trajectory.message}; writing what was computed up to t = {s['time_reached']:g}",
              file=sys.stderr)
    out = write_outputs(res, paths, summary_data=s)
    for kind, path in out.written.items():
        print(f"{kind} written to {path}")
    for message in out.failed.values():
        print(f"mjconsensus: error: {message}", file=sys.stderr)
    if out.interrupted:
        print(f"mjconsensus: {out.interrupted}", file=sys.stderr)
        return 130
    code = {"completed": 0, "diverged": 1, "interrupted": 130}[s["status"]]
    return 1 if out.failed and code == 0 else code


def _check_memory(sc, engine: str, paths) -> None:
    """``ValueError`` for a run whose arrays would not fit in this machine's physical memory."""
    from .memory import check_fits, estimate_run_memory

    need = estimate_run_memory(sc, engine, video_fps=paths.video_fps if paths.video is not None else None,
                               video_size=paths.video_size)
    check_fits(need, discrete=sc.kind == "discrete")


def _print_summary(s: dict, unit: str) -> None:
    reached = f"{s['steps']} steps" if unit == "steps" else f"{s['time_reached']:g} s in {s['steps']} steps"
    print(f"{s['scenario']} on {s['engine']}: {s['status']}, {reached}, {s['wall_time_s']:.2f} s wall")
    print(f"spread of the final states (max over components of max_i - min_i): {s['spread']:.3e}")
    if "final_q_link" in s:
        print("final link angles  [rad]:", _fmt_row(s["final_q_link"]))
        print("final rotor angles [rad]:", _fmt_row(s["final_q_rotor"]))
        tta = s["time_to_agreement_s"]
        print(f"time to agreement (link spread < {s['time_to_agreement_tol_rad']:g} rad): "
              + ("not reached" if tta is None else f"{tta:g} s"))
    else:
        print("final state of agent 1:", _fmt_row(s["final_state"][0]))
    if "final_estimate_error" in s:
        print(f"largest observer error at the end: {s['final_estimate_error']:.3e}")
    if "mujoco_warnings" in s:
        raised = {k: v for k, v in s["mujoco_warnings"].items() if v}
        print("MuJoCo warnings:", ", ".join(f"{k}={v}" for k, v in raised.items()) if raised else "none")
    for reason in s.get("unproven", []):
        print(f"theorem condition that does not hold (run allowed by --allow-unproven): {reason}")


def _span(x: float) -> str:
    """A time or step count as the report rounded it (12 significant digits), without float noise."""
    x = float(f"{x:.12g}")
    return str(int(x)) if x.is_integer() and abs(x) < 1e15 else repr(x)


def cmd_topology(args) -> int:
    from .schedules import ExplicitSchedule, PeriodicSchedule, RandomSchedule, check_ujqsc

    sc = load_scenario(args.scenario, allow_unproven=True)  # reporting the verdict is the point
    sch = sc.schedule
    rep = check_ujqsc(sch, horizon=getattr(sc, "duration", None))
    d = {"scenario": sc.name, **rep.as_dict(), "time_unit": "steps" if sc.kind == "discrete" else "s"}
    if args.json:
        print(json.dumps(d, indent=2))
        return 0
    unit = "steps" if sc.kind == "discrete" else "s"
    name = lambda k: sch.graphs[k].name or f"G{k + 1}"  # noqa: E731
    explicit = isinstance(sch, ExplicitSchedule)
    print(f"{sc.name}: {len(sch.graphs)} graphs on {sch.n_agents} agents (numbered 1..N)")
    how = (" (exact, periodic schedule)" if isinstance(sch, PeriodicSchedule) else
           f" (exact: one graph holds after the last switch, at {_span(sch.switch_times[-1])} {unit})" if rep.exact else
           f" (checked over {_span(rep.horizon)} {unit})")
    print(f"uniformly jointly quasi-strongly connected: {'yes' if rep.ujqsc else 'no'}{how}")
    if rep.ujqsc:
        where = "always suffices" if rep.exact else f"suffices within the {_span(rep.horizon)} {unit} checked"
        print(f"min_intervals: {rep.min_intervals} consecutive dwell intervals; a window of {_span(rep.window_s)} {unit} {where}")
        stretch = ""
        if rep.rootless_stretch is not None:
            a, b = rep.rootless_stretch
            stretch = f" (the longest stretch whose graphs' union has no root: [{_span(a)}, {_span(b)}) {unit})"
        print(f"UJQSC holds for every window length T > {_span(rep.window_infimum_s)} {unit}{stretch}")
        if explicit:
            print(f"from t = {_span(sch.switch_times[-1])} {unit} on the last graph, {name(sch.indices[-1])}, holds and has "
                  "a root by itself, so it never needs a longer window")
        if isinstance(sch, RandomSchedule):
            print(f"by construction every window of 2 p max_dwell = {_span(2 * len(sch.graphs) * sch.max_dwell)} {unit} "
                  f"holds a whole round of the {len(sch.graphs)} graphs, so UJQSC holds for all time")
    elif explicit and rep.union_roots and rep.exact:
        print(f"from t = {_span(sch.switch_times[-1])} {unit} on the last graph, {name(sch.indices[-1])}, holds, and it has "
              "no root by itself")
    used = ", ".join(name(k) for k in rep.used_graphs)
    print(f"roots of the union of the graphs the schedule uses ({used}):",
          ", ".join(map(str, d["union_roots_paper"])) or "none")
    return 0


def cmd_bench(args) -> int:
    from .bench import run_from_args

    try:
        return run_from_args(args)
    except ValueError as e:
        raise UsageError(str(e)) from None


def cmd_scenarios(args) -> int:
    from .config import load_named, shipped

    for name in shipped():
        sc = load_named(name, allow_unproven=True)
        print(f"{name:<10} {sc.kind:<8} {sc.n_agents} agents  {sc.description}")
    return 0


def cmd_show(args) -> int:
    from .config import dumps

    print(dumps(load_scenario(args.scenario, allow_unproven=args.allow_unproven)), end="")
    return 0


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"mjconsensus: warning: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    import warnings

    with warnings.catch_warnings():  # restores the process's warning display afterwards
        warnings.showwarning = _one_line_warning  # e.g. the native controller falling back to Python
        return _main(argv)


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            raise UsageError("a command is needed: run, scenarios, show, topology or bench (see --help)")
        handler = {"run": cmd_run, "topology": cmd_topology, "scenarios": cmd_scenarios, "show": cmd_show,
                   "bench": cmd_bench}[args.command]
        return handler(args)
    except (UsageError, ScenarioError) as e:
        print(f"mjconsensus: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("mjconsensus: interrupted", file=sys.stderr)
        return 130
    except MemoryError as e:  # e.g. numpy's "Unable to allocate ..." where the estimate before the run fell short
        print(f"mjconsensus: error: out of memory: {' '.join(str(e).split()) or 'an allocation failed'}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # stdout closed early (e.g. piped into head): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
