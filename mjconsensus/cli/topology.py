"""``mjconsensus topology``: the UJQSC verdict of a scenario's switching graphs."""

from __future__ import annotations

import argparse
import json

from mjconsensus.cli.common import load_scenario

__all__ = ["add_parser", "cmd_topology"]


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add the subcommand of this module to ``sub``."""
    t = sub.add_parser("topology", help="UJQSC verdict of a scenario's switching graphs")
    t.add_argument("scenario", help="a shipped scenario or a scenario .toml file")
    t.add_argument("--json", action="store_true", help="print JSON")
    t.set_defaults(handler=cmd_topology)


def _span(x: float | None) -> str:
    """A time or step count as the report rounded it (12 significant digits), without float noise."""
    if x is None:
        return "none"
    x = float(f"{x:.12g}")
    return str(int(x)) if x.is_integer() and abs(x) < 1e15 else repr(x)


def cmd_topology(args: argparse.Namespace) -> int:
    """Run ``mjconsensus topology``; the exit status."""
    from mjconsensus.theory.schedules import ExplicitSchedule, PeriodicSchedule, RandomSchedule, check_ujqsc

    sc = load_scenario(args.scenario, allow_unproven=True)  # reporting the verdict is the point
    sch = sc.schedule
    rep = check_ujqsc(sch, horizon=getattr(sc, "duration", None))
    d = {"scenario": sc.name, **rep.as_dict(), "time_unit": "steps" if sc.kind == "discrete" else "s"}
    if args.json:
        print(json.dumps(d, indent=2))
        return 0
    unit = "steps" if sc.kind == "discrete" else "s"
    name = lambda k: sch.graphs[k].name or f"G{k + 1}"
    print(f"{sc.name}: {len(sch.graphs)} graphs on {sch.n_agents} agents (numbered 1..N)")
    how = (
        " (exact, periodic schedule)"
        if isinstance(sch, PeriodicSchedule)
        else f" (exact: one graph holds after the last switch, at {_span(sch.switch_times[-1])} {unit})"
        if rep.exact and isinstance(sch, ExplicitSchedule)
        else f" (checked over {_span(rep.horizon)} {unit})"
    )
    print(f"uniformly jointly quasi-strongly connected: {'yes' if rep.ujqsc else 'no'}{how}")
    if rep.ujqsc:
        where = "always suffices" if rep.exact else f"suffices within the {_span(rep.horizon)} {unit} checked"
        print(
            f"min_intervals: {rep.min_intervals} consecutive dwell intervals; "
            f"a window of {_span(rep.window_s)} {unit} {where}"
        )
        stretch = ""
        if rep.rootless_stretch is not None:
            a, b = rep.rootless_stretch
            stretch = f" (the longest stretch whose graphs' union has no root: [{_span(a)}, {_span(b)}) {unit})"
        print(f"UJQSC holds for every window length T > {_span(rep.window_infimum_s)} {unit}{stretch}")
        if isinstance(sch, ExplicitSchedule):
            print(
                f"from t = {_span(sch.switch_times[-1])} {unit} on the last graph, {name(sch.indices[-1])}, "
                "holds and has a root by itself, so it never needs a longer window"
            )
        if isinstance(sch, RandomSchedule):
            print(
                f"by construction every window of 2 p max_dwell = {_span(2 * len(sch.graphs) * sch.max_dwell)} {unit} "
                f"holds a whole round of the {len(sch.graphs)} graphs, so UJQSC holds for all time"
            )
    elif isinstance(sch, ExplicitSchedule) and rep.union_roots and rep.exact:
        print(
            f"from t = {_span(sch.switch_times[-1])} {unit} on the last graph, {name(sch.indices[-1])}, "
            "holds, and it has no root by itself"
        )
    used = ", ".join(name(k) for k in rep.used_graphs)
    print(
        f"roots of the union of the graphs the schedule uses ({used}):",
        ", ".join(map(str, d["union_roots_paper"])) or "none",
    )
    return 0
