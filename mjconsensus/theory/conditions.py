"""The paper's sufficient conditions for consensus, each checked on plain arrays and schedules.

Theorem 1 (state feedback) and Theorem 2 (observer) need the polynomial
``s^{m-1} + a_{m-1} s^{m-2} + ... + a_2 s + a_1`` Hurwitz; the extension to general LTI
agents (protocol tmp7) needs the same, ``(A, B)`` controllable (for the canonical transform
``T_g``) and ``A + K3 C`` Hurwitz. Theorem 2 needs ``A + K3 C`` Hurwitz, which some ``K3``
achieves iff ``(A, C)`` is detectable. Theorem 3 (discrete time) needs
``s^{m-1} + b_{m-1} s^{m-2} + ... + b_1`` Schur and ``A + K6 C`` Schur. All need the
switching graphs to be uniformly jointly quasi-strongly connected (UJQSC): decided exactly
for a periodic schedule, by construction for a random one, over the run for an explicit one.

Each ``*_failure`` function returns ``None`` when its condition holds, else one sentence that
says what the theorem needs and what was found. :func:`mjconsensus.scenarios.check_conditions`
applies the ones that fit a scenario.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from mjconsensus.theory.gains import (
    controllability_rank,
    is_hurwitz,
    is_schur,
    polynomial_roots,
    unobservable_modes,
)
from mjconsensus.theory.graphs import source_groups, union
from mjconsensus.theory.schedules import ExplicitSchedule, PeriodicSchedule, RandomSchedule, Schedule, check_ujqsc

__all__ = [
    "polynomial_text",
    "values_text",
    "values_in_parens",
    "hurwitz_gain_failure",
    "schur_gain_failure",
    "ujqsc_failure",
    "controllability_failure",
    "detectability_failure",
    "observer_failure",
]


def polynomial_text(coeffs: ArrayLike, var: str = "s") -> str:
    """``(c_1, ..., c_{m-1})`` -> ``"s^3 + 3 s^2 + 3 s + 1"`` (monic, ``c_1`` the constant term)."""
    c = [float(x) for x in np.ravel(coeffs)][::-1]  # highest power first after the leading 1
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


def values_text(values: ArrayLike) -> str:
    """Complex numbers, sorted, to 4 digits: ``"-1-1i, -1+1i, 1"``."""
    out = []
    for z in sorted((complex(v) for v in np.ravel(values)), key=lambda z: (round(z.real, 9), round(z.imag, 9))):
        if abs(z.imag) < 1e-9 * max(1.0, abs(z)):
            out.append(f"{z.real:.4g}")
        else:
            out.append(f"{z.real:.4g}{'+' if z.imag >= 0 else '-'}{abs(z.imag):.4g}i")
    return ", ".join(out)


def values_in_parens(values: ArrayLike) -> str:
    """``values`` as ``(v1, v2, ...)`` (what :func:`values_text` writes, in parentheses)."""
    return "(" + values_text(values) + ")"


def hurwitz_gain_failure(a: ArrayLike, theorem: str) -> str | None:
    """``s^{m-1} + a_{m-1} s^{m-2} + ... + a_1`` must be Hurwitz (Theorems 1 and 2)."""
    if is_hurwitz(a):
        return None
    a = np.ravel(a)
    return (
        f"{theorem} needs all roots of s^{{m-1}} + a_{{m-1}} s^{{m-2}} + ... + a_1 in the open left half-plane "
        f"(Hurwitz); with a = ({', '.join(f'{x:g}' for x in a)}) the polynomial {polynomial_text(a)} "
        f"has roots {values_text(polynomial_roots(a))}"
    )


def schur_gain_failure(b: ArrayLike, theorem: str) -> str | None:
    """``s^{m-1} + b_{m-1} s^{m-2} + ... + b_1`` must be Schur (Theorem 3)."""
    if is_schur(b):
        return None
    b = np.ravel(b)
    return (
        f"{theorem} needs all roots of s^{{m-1}} + b_{{m-1}} s^{{m-2}} + ... + b_1 strictly inside the unit "
        f"circle (Schur); with b = ({', '.join(f'{x:g}' for x in b)}) the polynomial {polynomial_text(b)} "
        f"has roots {values_text(polynomial_roots(b))}"
    )


def ujqsc_failure(schedule: Schedule, duration: float, theorem: str, *, unit: str = "s") -> str | None:
    """The switching graphs must be UJQSC; an explicit schedule is judged over ``[0, duration)``."""
    sch = schedule
    if isinstance(sch, RandomSchedule):
        # Every round visits every graph, so any 2 p max_dwell window holds one: UJQSC on all time
        # iff the union has a root (which constructing the schedule already required).
        return None
    periodic = isinstance(sch, PeriodicSchedule)
    rep = check_ujqsc(sch, horizon=None if periodic else float(duration))
    if rep.ujqsc:
        return None
    if isinstance(sch, PeriodicSchedule):
        used = sorted(set(sch.order))
        where = "in one period"
    else:
        used = sorted({iv.index for iv in sch.intervals(float(duration))})
        where = f"within the {duration:g} {unit} simulated"
    groups = source_groups(union(sch.graphs[k] for k in used).weights)
    if len(groups) == 1 and isinstance(sch, ExplicitSchedule):  # the union is fine: the last graph is not
        last = sch.indices[-1]
        groups = source_groups(sch.graphs[last].weights)
        what = (
            f"the last graph, {sch.graphs[last].name or f'G{last + 1}'}, holds from t = "
            f"{sch.switch_times[-1]:g} {unit} on forever and alone has no root"
        )
    else:
        names = ", ".join(sch.graphs[k].name or f"G{k + 1}" for k in used)
        what = f"the union of the graphs active {where} ({names}) has no root"
    text = " and ".join("{" + ", ".join(str(i + 1) for i in grp) + "}" for grp in groups)
    return (
        f"{theorem} needs the switching graphs to be uniformly jointly quasi-strongly connected (UJQSC: some T "
        f"such that the union over every window [t, t+T) has a root); {what}: the agent groups {text} "
        f"(paper numbering) each receive from no one outside themselves"
    )


def controllability_failure(A: np.ndarray, B: np.ndarray) -> str | None:
    """``(A, B)`` must be controllable: the canonical transform ``T_g`` of protocol tmp7 needs it."""
    m = np.asarray(A).shape[0]
    rank = controllability_rank(A, B)
    if rank == m:
        return None
    return (
        f"expected (A, B) controllable (the canonical transform T_g needs it), found rank {rank} < {m} of "
        f"[B, AB, ..., A^{m - 1} B]"
    )


def detectability_failure(A: np.ndarray, C: np.ndarray, *, discrete: bool, gain: str = "K3") -> str | None:
    """``(A, C)`` must be detectable, or no observer gain makes the estimate converge."""
    bad = unobservable_modes(A, C, discrete=discrete)
    if not bad:
        return None
    region = "|lambda| >= 1" if discrete else "Re >= 0"
    return (
        f"expected (A, C) detectable (every mode with {region} seen in y = C x), found unobservable mode(s) "
        f"lambda = {values_in_parens(bad)}: no {gain} can make the observer converge"
    )


def observer_failure(A: np.ndarray, K: np.ndarray, C: np.ndarray, *, discrete: bool) -> str | None:
    """``A + K C`` must be Hurwitz (Theorem 2, ``K = K3``) or Schur (Theorem 3, ``K = K6``)."""
    closed = np.asarray(A, float) + np.outer(np.ravel(K), np.ravel(C))
    ev = np.linalg.eigvals(closed)
    if discrete:
        if is_schur(closed, matrix=True):
            return None
        return (
            "expected A + K6 C to be Schur (all eigenvalues inside the unit circle, as Theorem 3 assumes), found "
            f"eigenvalues {values_in_parens(ev)}"
        )
    if is_hurwitz(closed, matrix=True):
        return None
    return (
        "expected A + K3 C to be Hurwitz (all eigenvalues with Re < 0, as Theorem 2 assumes), found eigenvalues "
        f"{values_in_parens(ev)}"
    )
