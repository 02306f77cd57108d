"""Which of the paper's sufficient conditions for consensus a scenario meets.

Theorem 1 (state feedback) and Theorem 2 (observer) need the polynomial
``s^{m-1} + a_{m-1} s^{m-2} + ... + a_2 s + a_1`` Hurwitz; the extension to general LTI
agents (protocol tmp7) needs the same. Theorem 3 (discrete time) needs
``s^{m-1} + b_{m-1} s^{m-2} + ... + b_1`` Schur. All need the switching graphs to be
uniformly jointly quasi-strongly connected (UJQSC); for a periodic schedule that is decided
exactly, for a random one it holds by construction, and an explicit one is checked over the
scenario's duration. (Observer gains, controllability and
detectability are checked by the loader as hard errors, not here.)
"""

from __future__ import annotations

import numpy as np

from .graphs import source_groups, union
from .scenarios import ChainScenario, DiscreteScenario, LTIScenario, RobotScenario
from .schedules import ExplicitSchedule, PeriodicSchedule, RandomSchedule, check_ujqsc

__all__ = ["theorem_for", "check_conditions", "polynomial_text", "source_groups", "values_text"]


def theorem_for(scenario) -> str:
    """The result of the paper that covers this scenario's protocol."""
    if isinstance(scenario, DiscreteScenario):
        return "Theorem 3 (discrete time)"
    if isinstance(scenario, LTIScenario):
        return "Theorem 2 as extended to general LTI agents (protocol tmp7)"
    if isinstance(scenario, ChainScenario) and scenario.observer:
        return "Theorem 2"
    return "Theorem 1"


def polynomial_text(coeffs, var: str = "s") -> str:
    """``(c_1, ..., c_{m-1})`` -> ``"s^3 + 3 s^2 + 3 s + 1"`` (monic, ``c_1`` the constant term)."""
    c = list(coeffs)[::-1]  # highest power first after the leading 1
    deg = len(c)
    parts = [f"{var}^{deg}" if deg > 1 else var]
    for k, x in enumerate(c):
        power = deg - 1 - k
        if x == 0:
            continue
        mag = f"{abs(x):g}"
        term = mag if power == 0 else (var if mag == "1" else f"{mag} {var}") + (f"^{power}" if power > 1 else "")
        parts.append(("- " if x < 0 else "+ ") + term)
    return " ".join(parts)


def values_text(values) -> str:
    """Complex numbers, sorted, to 4 digits: ``"-1-1i, -1+1i, 1"``."""
    out = []
    for z in sorted((complex(v) for v in values), key=lambda z: (round(z.real, 9), round(z.imag, 9))):
        if abs(z.imag) < 1e-9 * max(1.0, abs(z)):
            out.append(f"{z.real:.4g}")
        else:
            out.append(f"{z.real:.4g}{'+' if z.imag >= 0 else '-'}{abs(z.imag):.4g}i")
    return ", ".join(out)


def _gain_failure(scenario, theorem: str) -> str | None:
    if isinstance(scenario, DiscreteScenario):
        g = scenario.gains
        if g.schur:
            return None
        return (f"{theorem} needs all roots of s^{{m-1}} + b_{{m-1}} s^{{m-2}} + ... + b_1 strictly inside the unit "
                f"circle (Schur); with b = ({', '.join(f'{x:g}' for x in g.b)}) the polynomial {polynomial_text(g.b)} "
                f"has roots {values_text(g.roots())}")
    g = scenario.gains
    if g.hurwitz:
        return None
    return (f"{theorem} needs all roots of s^{{m-1}} + a_{{m-1}} s^{{m-2}} + ... + a_1 in the open left half-plane "
            f"(Hurwitz); with a = ({', '.join(f'{x:g}' for x in g.a)}) the polynomial {polynomial_text(g.a)} "
            f"has roots {values_text(g.roots())}")


def _ujqsc_failure(scenario, theorem: str) -> str | None:
    sch = scenario.schedule
    if isinstance(sch, RandomSchedule):
        # Every round visits every graph, so any 2 p max_dwell window holds one: UJQSC on all time
        # iff the union has a root (which constructing the schedule already required).
        return None
    periodic = isinstance(sch, PeriodicSchedule)
    rep = check_ujqsc(sch, horizon=None if periodic else float(scenario.duration))
    if rep.ujqsc:
        return None
    unit = "steps" if isinstance(scenario, DiscreteScenario) else "s"
    if periodic:
        used = sorted(set(sch.order))
        where = "in one period"
    else:
        used = sorted({iv.index for iv in sch.intervals(float(scenario.duration))})
        where = f"within the {scenario.duration:g} {unit} simulated"
    groups = source_groups(union(sch.graphs[k] for k in used).weights)
    if len(groups) == 1 and isinstance(sch, ExplicitSchedule):  # the union is fine: the last graph is not
        last = sch.indices[-1]
        groups = source_groups(sch.graphs[last].weights)
        what = (f"the last graph, {sch.graphs[last].name or f'G{last + 1}'}, holds from t = "
                f"{sch.switch_times[-1]:g} {unit} on forever and alone has no root")
    else:
        names = ", ".join(sch.graphs[k].name or f"G{k + 1}" for k in used)
        what = f"the union of the graphs active {where} ({names}) has no root"
    text = " and ".join("{" + ", ".join(str(i + 1) for i in grp) + "}" for grp in groups)
    return (f"{theorem} needs the switching graphs to be uniformly jointly quasi-strongly connected (UJQSC: some T "
            f"such that the union over every window [t, t+T) has a root); {what}: the agent groups {text} "
            f"(paper numbering) each receive from no one outside themselves")


def check_conditions(scenario) -> list[tuple[str, str]]:
    """``(field, explanation)`` for every theorem condition that does not hold (empty: all hold)."""
    if not isinstance(scenario, (RobotScenario, ChainScenario, LTIScenario, DiscreteScenario)):
        raise TypeError(f"expected a scenario, got {type(scenario).__name__}")
    theorem = theorem_for(scenario)
    out = []
    gain = _gain_failure(scenario, theorem)
    if gain:
        out.append(("gains", gain))
    top = _ujqsc_failure(scenario, theorem)
    if top:
        out.append(("schedule", top))
    return out
