"""``mjconsensus scenarios`` and ``mjconsensus show``: what is shipped, and a scenario resolved."""

from __future__ import annotations

import argparse

from mjconsensus.cli.common import load_scenario

__all__ = ["add_parsers", "cmd_scenarios", "cmd_show"]


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Add the subcommands of this module to ``sub``."""
    sub.add_parser("scenarios", help="list the shipped scenarios").set_defaults(handler=cmd_scenarios)
    s = sub.add_parser("show", help="print a scenario, resolved, as a scenario file")
    s.add_argument("scenario", help="a shipped scenario or a scenario .toml file")
    s.add_argument("--allow-unproven", action="store_true", help="show it even if the theorems' conditions fail")
    s.set_defaults(handler=cmd_show)


def cmd_scenarios(args: argparse.Namespace) -> int:
    """Run ``mjconsensus scenarios``; the exit status."""
    from mjconsensus.scenarios.loader import load_named, shipped

    for name in shipped():
        sc = load_named(name, allow_unproven=True)
        print(f"{name:<10} {sc.kind:<8} {sc.n_agents} agents  {sc.description}")
    return 0


def cmd_show(args: argparse.Namespace) -> int:
    """Run ``mjconsensus show``; the exit status."""
    from mjconsensus.scenarios.loader import dumps

    print(dumps(load_scenario(args.scenario, allow_unproven=args.allow_unproven)), end="")
    return 0
