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


def cmd_topology(args: argparse.Namespace) -> int:
    """Run ``mjconsensus topology``; the exit status."""
    from mjconsensus.theory.topology import topology_report

    sc = load_scenario(args.scenario, allow_unproven=True)  # reporting the verdict is the point
    report = topology_report(
        sc.schedule, horizon=getattr(sc, "duration", None), scenario=sc.name, discrete=sc.kind == "discrete"
    )
    print(json.dumps(report.as_dict(), indent=2) if args.json else report)
    return 0
