"""What ``mjconsensus topology`` and ``mc.topology`` say of a scenario's switching graphs.

A :class:`TopologyReport` is the UJQSC report (:class:`~mjconsensus.theory.schedules.UJQSCReport`)
with the scenario's name, time unit and schedule; ``str()`` of it is the command's text, which
numbers agents and graphs 1..N as the paper and the scenario files do. Its attributes, as in
Python, number them from 0 (``union_roots``, ``used_graphs``); ``as_dict()`` has both.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from mjconsensus.theory.schedules import (
    ExplicitSchedule,
    PeriodicSchedule,
    RandomSchedule,
    Schedule,
    UJQSCReport,
    check_ujqsc,
)

__all__ = ["TopologyReport", "topology_report"]


@dataclass(frozen=True)
class TopologyReport(UJQSCReport):
    """:class:`~mjconsensus.theory.schedules.UJQSCReport` of a scenario, printed as the command prints it.

    Attributes (beyond the report's): ``scenario`` its name; ``time_unit`` ``"s"``, or
    ``"steps"`` in discrete time; ``schedule`` the schedule checked.
    """

    scenario: str = ""
    time_unit: str = "s"
    schedule: Schedule | None = field(default=None, compare=False, repr=False)

    def as_dict(self) -> dict:
        """What ``mjconsensus topology --json`` prints: the scenario, the report (agents and graphs
        1-based, as ``*_paper``) and the time unit."""
        return {"scenario": self.scenario, **super().as_dict(), "time_unit": self.time_unit}

    def __str__(self) -> str:
        return "\n".join(self.lines())

    def lines(self) -> list[str]:
        """The command's text, a line each (agents and graphs numbered 1..N)."""
        sch, unit = self.schedule, self.time_unit
        if sch is None:
            return [repr(self)]
        name = lambda k: sch.graphs[k].name or f"G{k + 1}"
        out = [f"{self.scenario}: {len(sch.graphs)} graphs on {sch.n_agents} agents (numbered 1..N)"]
        if isinstance(sch, PeriodicSchedule):
            how = " (exact, periodic schedule)"
        elif self.exact and isinstance(sch, ExplicitSchedule):
            how = f" (exact: one graph holds after the last switch, at {span(sch.switch_times[-1])} {unit})"
        else:
            how = f" (checked over {span(self.horizon)} {unit})"
        out.append(f"uniformly jointly quasi-strongly connected: {'yes' if self.ujqsc else 'no'}{how}")
        if self.ujqsc:
            where = "always suffices" if self.exact else f"suffices within the {span(self.horizon)} {unit} checked"
            out.append(
                f"min_intervals: {self.min_intervals} consecutive dwell intervals; "
                f"a window of {span(self.window_s)} {unit} {where}"
            )
            stretch = ""
            if self.rootless_stretch is not None:
                a, b = self.rootless_stretch
                stretch = f" (the longest stretch whose graphs' union has no root: [{span(a)}, {span(b)}) {unit})"
            out.append(f"UJQSC holds for every window length T > {span(self.window_infimum_s)} {unit}{stretch}")
            if isinstance(sch, ExplicitSchedule):
                out.append(
                    f"from t = {span(sch.switch_times[-1])} {unit} on the last graph, {name(sch.indices[-1])}, "
                    "holds and has a root by itself, so it never needs a longer window"
                )
            if isinstance(sch, RandomSchedule):
                out.append(
                    f"by construction every window of 2 p max_dwell = {span(2 * len(sch.graphs) * sch.max_dwell)} "
                    f"{unit} holds a whole round of the {len(sch.graphs)} graphs, so UJQSC holds for all time"
                )
        elif isinstance(sch, ExplicitSchedule) and self.union_roots and self.exact:
            out.append(
                f"from t = {span(sch.switch_times[-1])} {unit} on the last graph, {name(sch.indices[-1])}, "
                "holds, and it has no root by itself"
            )
        used = ", ".join(name(k) for k in self.used_graphs)
        roots = ", ".join(str(r + 1) for r in self.union_roots) or "none"
        out.append(f"roots of the union of the graphs the schedule uses ({used}): {roots}")
        return out


def span(x: float | None) -> str:
    """A time or step count as the report rounded it (12 significant digits), without float noise."""
    if x is None:
        return "none"
    x = float(f"{x:.12g}")
    return str(int(x)) if x.is_integer() and abs(x) < 1e15 else repr(x)


def topology_report(schedule: Schedule, *, horizon: float | None, scenario: str, discrete: bool) -> TopologyReport:
    """The :class:`TopologyReport` of ``schedule`` (checked over ``horizon`` where it is not periodic)."""
    rep = check_ujqsc(schedule, horizon=horizon)
    fields = {k: getattr(rep, k) for k in UJQSCReport.__dataclass_fields__}
    return TopologyReport(**fields, scenario=scenario, time_unit="steps" if discrete else "s", schedule=schedule)
