"""Switching signals sigma(t): which graph is active when, and the UJQSC check.

Every schedule is a sequence of dwell intervals ``[t_k, t_{k+1})`` with a graph index
each. Dwell times have a positive lower bound (the paper's Assumption 1); schedules that
violate it are rejected on construction. A discrete-time schedule is a periodic one with
dwell 1 (one step).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from mjconsensus.theory.graphs import Digraph, is_quasi_strongly_connected, roots, union

__all__ = [
    "Interval",
    "Schedule",
    "PeriodicSchedule",
    "ExplicitSchedule",
    "RandomSchedule",
    "UJQSCReport",
    "check_ujqsc",
    "step_segments",
    "graph_at_step",
    "n_steps",
    "is_multiple_of",
    "STEP_TOL",
]

_TIME_EPS = 1e-9
STEP_TOL = 1e-6  # how far (in steps) a switching instant or a duration may sit off the step grid


def is_multiple_of(x: float, dt: float) -> bool:
    """True if ``x`` is a whole number of steps ``dt`` (to ``STEP_TOL`` of a step)."""
    r = x / dt
    return abs(r - round(r)) <= STEP_TOL


def n_steps(duration: float, dt: float) -> int:
    """``duration / dt`` as a whole number of steps; ``ValueError`` if it is not one."""
    if not is_multiple_of(duration, dt):
        raise ValueError(f"duration {duration!r} is not a whole number of steps of dt = {dt!r}")
    return int(round(duration / dt))


@dataclass(frozen=True)
class Interval:
    """Graph ``index`` is active on ``[start, stop)`` (seconds, or steps in discrete time)."""

    start: float
    stop: float
    index: int


def _check_graphs(graphs: Sequence[Digraph]) -> tuple[Digraph, ...]:
    graphs = tuple(graphs)
    if not graphs:
        raise ValueError("a schedule needs at least one graph")
    if not all(isinstance(g, Digraph) for g in graphs):
        raise TypeError("graphs must be Digraph instances")
    n = graphs[0].n
    for k, g in enumerate(graphs):
        if g.n != n:
            raise ValueError(f"graph {k + 1} has {g.n} agents, graph 1 has {n}")
    return graphs


class Schedule:
    """Base class. Subclasses provide ``graphs``, ``min_dwell`` and ``intervals(t_end)``."""

    graphs: tuple[Digraph, ...]
    if TYPE_CHECKING:  # a field or a property in each subclass

        @property
        def min_dwell(self) -> float: ...

    @property
    def n_agents(self) -> int:
        return self.graphs[0].n

    def intervals(self, t_end: float) -> list[Interval]:  # pragma: no cover - abstract
        """The dwell intervals that start before ``t_end``, in order."""
        raise NotImplementedError

    def index_at(self, t: float) -> int:
        """Active graph index at time ``t`` (0-based index into ``graphs``)."""
        if t < 0:
            raise ValueError(f"time must be >= 0, got {t}")
        for iv in self.intervals(t + 2 * self.min_dwell + _TIME_EPS):
            if iv.start - _TIME_EPS <= t < iv.stop - _TIME_EPS:
                return iv.index
        raise AssertionError("intervals do not cover t")  # pragma: no cover

    def laplacians(self) -> list[np.ndarray]:
        """The Laplacian of each graph, in the order of ``graphs``."""
        return [g.laplacian() for g in self.graphs]


@dataclass(frozen=True, eq=False)
class PeriodicSchedule(Schedule):
    """``sigma(t) = order[floor(t / dwell) mod len(order)]``.

    The paper's ``sigma(t) = mod(10 t, 3) + 1`` is ``PeriodicSchedule((G1, G2, G3), 0.1)``;
    ``sigma[k] = mod(k, 4) + 1`` is ``PeriodicSchedule(graphs, 1)`` in steps.
    """

    graphs: tuple[Digraph, ...]
    dwell: float
    order: tuple[int, ...] = None  # type: ignore[assignment]  # None: each graph once, in turn (set on construction)

    if TYPE_CHECKING:  # what the constructor takes; the fields hold tuples

        def __init__(self, graphs: Sequence[Digraph], dwell: float, order: Sequence[int] | None = None) -> None: ...

    def __post_init__(self) -> None:
        object.__setattr__(self, "graphs", _check_graphs(self.graphs))
        if not np.isfinite(self.dwell) or self.dwell <= 0:
            raise ValueError(f"dwell must be positive and finite, got {self.dwell}")
        order = tuple(range(len(self.graphs))) if self.order is None else tuple(int(k) for k in self.order)
        if not order or any(not 0 <= k < len(self.graphs) for k in order):
            raise ValueError(f"order must index the {len(self.graphs)} graphs, got {order}")
        object.__setattr__(self, "order", order)

    @property
    def min_dwell(self) -> float:
        return float(self.dwell)

    def index_at(self, t: float) -> int:
        if t < 0:
            raise ValueError(f"time must be >= 0, got {t}")
        k = int(np.floor(t / self.dwell + _TIME_EPS))
        return self.order[k % len(self.order)]

    def intervals(self, t_end: float) -> list[Interval]:
        n = int(np.ceil(t_end / self.dwell - _TIME_EPS))
        return [
            Interval(k * self.dwell, (k + 1) * self.dwell, self.order[k % len(self.order)]) for k in range(max(n, 0))
        ]


@dataclass(frozen=True, eq=False)
class ExplicitSchedule(Schedule):
    """Graph ``indices[k]`` from ``switch_times[k]`` until ``switch_times[k+1]``.

    ``switch_times[0]`` must be 0. The last graph holds forever after its switch; the
    dwell-time bound ``min_dwell`` applies to every interval before it.
    """

    graphs: tuple[Digraph, ...]
    switch_times: tuple[float, ...]
    indices: tuple[int, ...]
    min_dwell: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "graphs", _check_graphs(self.graphs))
        times = tuple(float(t) for t in self.switch_times)
        idx = tuple(int(k) for k in self.indices)
        if len(times) != len(idx) or not times:
            raise ValueError(
                f"switch_times ({len(times)}) and indices ({len(idx)}) must be non-empty and of equal length"
            )
        if not all(np.isfinite(times)):
            raise ValueError("switch times must be finite")
        if abs(times[0]) > _TIME_EPS:
            raise ValueError(f"the first switch time must be 0, got {times[0]}")
        if any(not 0 <= k < len(self.graphs) for k in idx):
            raise ValueError(f"indices must be in 0..{len(self.graphs) - 1}, got {idx}")
        dwells = np.diff(times)
        if self.min_dwell <= 0:
            if len(dwells) and dwells.min() <= 0:
                raise ValueError("switch times must be strictly increasing")
            object.__setattr__(self, "min_dwell", float(dwells.min()) if len(dwells) else np.inf)
        elif len(dwells) and dwells.min() < self.min_dwell - _TIME_EPS:
            k = int(np.argmin(dwells))
            raise ValueError(
                f"dwell time {dwells[k]:g} s at t = {times[k]:g} s is below the minimum {self.min_dwell:g} s "
                "(Assumption 1)"
            )
        object.__setattr__(self, "switch_times", times)
        object.__setattr__(self, "indices", idx)

    def intervals(self, t_end: float) -> list[Interval]:
        out = []
        times = list(self.switch_times) + [np.inf]
        for k, idx in enumerate(self.indices):
            start, stop = times[k], times[k + 1]
            if start >= t_end - _TIME_EPS:
                break
            out.append(Interval(start, stop if np.isfinite(stop) else max(t_end, start), idx))
        return out


@dataclass(frozen=True, eq=False)
class RandomSchedule(Schedule):
    """Seeded random switching that is UJQSC by construction.

    Time is divided into rounds; every round visits every graph once, in a random order,
    each for a random dwell drawn uniformly from the multiples of ``quantum`` in
    ``[min_dwell, max_dwell]``. Since the union of all graphs is required to be
    quasi-strongly connected and any window of two rounds' length contains a whole round,
    the schedule is UJQSC with ``T = 2 * len(graphs) * max_dwell``.
    """

    graphs: tuple[Digraph, ...]
    seed: int
    min_dwell: float
    max_dwell: float
    quantum: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "graphs", _check_graphs(self.graphs))
        if not (np.isfinite(self.min_dwell) and self.min_dwell > 0):
            raise ValueError(f"min_dwell must be positive, got {self.min_dwell}")
        if not (np.isfinite(self.max_dwell) and self.max_dwell >= self.min_dwell):
            raise ValueError(f"max_dwell must be >= min_dwell = {self.min_dwell}, got {self.max_dwell}")
        if self.quantum < 0:
            raise ValueError(f"quantum must be >= 0, got {self.quantum}")
        if not is_quasi_strongly_connected(union(self.graphs)):
            raise ValueError("the union of the graphs has no root: no switching order can make it UJQSC")

    def _dwell_multiples(self) -> tuple[int, int] | None:
        """The dwell times are ``k * quantum`` for ``k`` in ``[lo, hi]`` (None: continuous)."""
        if self.quantum == 0:
            return None
        lo = int(np.ceil(self.min_dwell / self.quantum - _TIME_EPS))
        hi = int(np.floor(self.max_dwell / self.quantum + _TIME_EPS))
        if hi < lo:
            raise ValueError(f"no multiple of quantum {self.quantum} lies in [{self.min_dwell}, {self.max_dwell}]")
        return lo, hi

    def intervals(self, t_end: float) -> list[Interval]:
        rng = np.random.default_rng(self.seed)
        multiples = self._dwell_multiples()
        out: list[Interval] = []
        t = 0.0
        while t < t_end - _TIME_EPS:
            for idx in rng.permutation(len(self.graphs)):
                if multiples is not None:
                    # The same draws as rng.choice over the multiples, without building that array.
                    d = int(rng.integers(multiples[0], multiples[1] + 1)) * self.quantum
                    stop = round((t + d) / self.quantum) * self.quantum  # switches exactly on the quantum grid
                else:
                    stop = t + rng.uniform(self.min_dwell, self.max_dwell)
                out.append(Interval(t, stop, int(idx)))
                t = stop
        return out


@dataclass(frozen=True)
class UJQSCReport:
    """Outcome of :func:`check_ujqsc`.

    Attributes:
      ujqsc: the verdict.
      min_intervals: smallest ``k`` such that the union over every ``k`` consecutive dwell
        intervals is quasi-strongly connected (``None`` if no such ``k``).
      window_s: a window length that suffices: ``window_infimum_s`` plus the shortest dwell
        (``min_intervals * dwell`` for a periodic schedule); ``None`` if not UJQSC.
      window_infimum_s: the length of the longest stretch of consecutive dwell intervals
        whose graphs' union has no root (``(min_intervals - 1) * dwell`` for a periodic
        schedule). A window ``[t, t + T)`` sees a root in its union iff it is not inside such
        a stretch, so the definition's ``T`` can be any number above this and none at or below
        it (a window of exactly this length at the stretch's start sees no root). ``None`` if
        not UJQSC. Both are rounded to 12 significant digits (sums of dwells carry rounding).
      union_roots: roots of the union of the graphs the schedule uses (0-based): those in a
        periodic schedule's order, or active in the intervals checked; a declared graph that
        is never active does not count.
      exact: True when the check covers all time: a periodic schedule (one period decides),
        or an explicit one whose switches all lie before the horizon (after the last one a
        single graph holds). False for a random schedule, checked over ``horizon`` only.
      horizon: the time span checked.
      rootless_stretch: non-periodic schedules: ``(start, stop)`` of the longest stretch
        above (``None`` if every single interval's graph has a root, or not UJQSC).
      used_graphs: the graphs (0-based) whose union ``union_roots`` is of.
    """

    ujqsc: bool
    min_intervals: int | None
    window_s: float | None
    union_roots: list[int]
    exact: bool
    horizon: float
    window_infimum_s: float | None = None
    used_graphs: list[int] = field(default_factory=list)
    rootless_stretch: tuple[float, float] | None = None

    def as_dict(self) -> dict:
        """The report as plain JSON values (what ``mjconsensus topology --json`` prints)."""
        return {
            "ujqsc": self.ujqsc,
            "min_intervals": self.min_intervals,
            "window_s": self.window_s,
            "window_infimum_s": self.window_infimum_s,
            "union_roots_paper": [r + 1 for r in self.union_roots],
            "graphs_used_paper": [k + 1 for k in self.used_graphs],
            "exact": self.exact,
            "longest_rootless_stretch": None if self.rootless_stretch is None else list(self.rootless_stretch),
            "horizon": self.horizon,
        }


def _min_window(seq: Sequence[int], graphs: Sequence[Digraph]) -> int | None:
    """Smallest k such that every k cyclically consecutive entries of seq give a QSC union."""
    n_seq = len(seq)
    for k in range(1, n_seq + 1):
        ok = True
        for s in range(n_seq):
            members = {seq[(s + j) % n_seq] for j in range(k)}
            if not is_quasi_strongly_connected(union(graphs[i] for i in sorted(members))):
                ok = False
                break
        if ok:
            return k
    return None


def _rooted_run_lengths(seq: Sequence[int], graphs: Sequence[Digraph]) -> list[int | None]:
    """``r[a]``: the fewest consecutive entries of ``seq`` from ``a`` whose union has a root
    (``None``: not even ``seq[a:]``). One pass with two pointers, since the end of the shortest
    rooted run from ``a`` never moves left as ``a`` grows; the verdict depends only on which
    graphs are in the window, so it is computed once per set of graphs."""
    verdicts: dict[frozenset[int], bool] = {}

    def rooted(window: Counter) -> bool:
        members = frozenset(window)
        if members not in verdicts:
            verdicts[members] = bool(members) and is_quasi_strongly_connected(union(graphs[i] for i in sorted(members)))
        return verdicts[members]

    window: Counter = Counter()  # the graphs in seq[a:b], with multiplicity
    out: list[int | None] = []
    b = 0
    for a in range(len(seq)):
        while b < len(seq) and not rooted(window):
            window[seq[b]] += 1
            b += 1
        out.append(b - a if rooted(window) else None)
        window[seq[a]] -= 1
        if not window[seq[a]]:
            del window[seq[a]]
    return out


def _sig12(x: float) -> float:
    return float(f"{x:.12g}")


def check_ujqsc(schedule: Schedule, horizon: float | None = None) -> UJQSCReport:
    """UJQSC verdict and ``min_intervals`` for a schedule.

    Exact for a :class:`PeriodicSchedule` (one period decides all time). For other
    schedules the check runs over the intervals that start before ``horizon``; a random
    schedule that always needs a window longer than the horizon shows up as not UJQSC.
    """
    graphs = schedule.graphs
    if isinstance(schedule, PeriodicSchedule):
        used = sorted(set(schedule.order))
        union_roots = roots(union(graphs[i] for i in used))
        k = _min_window(schedule.order, graphs) if union_roots else None
        period = len(schedule.order) * schedule.dwell
        window = None if k is None else _sig12(k * schedule.dwell)
        infimum = None if k is None else _sig12((k - 1) * schedule.dwell)
        return UJQSCReport(k is not None, k, window, union_roots, True, _sig12(period), infimum, used)
    if horizon is None:
        raise ValueError("a non-periodic schedule needs a horizon for the UJQSC check")
    ivs = schedule.intervals(horizon)
    seq = [iv.index for iv in ivs]
    used = sorted(set(seq))
    union_roots = roots(union(graphs[i] for i in used))
    exact = isinstance(schedule, ExplicitSchedule) and len(ivs) == len(schedule.indices)  # then one graph forever
    report = UJQSCReport(False, None, None, union_roots, exact, float(horizon), used_graphs=used)
    last_alone = isinstance(schedule, ExplicitSchedule) and not is_quasi_strongly_connected(
        graphs[schedule.indices[-1]]
    )
    if not union_roots or last_alone:
        return report  # no root at all, or the last graph holds forever and alone has none
    runs = _rooted_run_lengths(seq, graphs)
    # min_intervals: the smallest k such that every k consecutive intervals (that fit) have a rooted union.
    worst = np.maximum.accumulate([len(seq) + 1 if r is None else r for r in runs])  # worst[j] = max r[:j + 1]
    k = next((k for k in range(1, len(seq) + 1) if worst[len(seq) - k] <= k), None)
    if k is None:
        return report
    stretch, longest = None, 0.0
    for a, r in enumerate(runs):  # the rootless stretch from a: intervals a .. a + r - 2 (to the end if r is None)
        last = len(ivs) - 1 if r is None else a + r - 2
        if last >= a and ivs[last].stop - ivs[a].start > longest:
            stretch, longest = (_sig12(ivs[a].start), _sig12(ivs[last].stop)), ivs[last].stop - ivs[a].start
    shortest = min(iv.stop - iv.start for iv in ivs)
    return replace(
        report,
        ujqsc=True,
        min_intervals=k,
        window_s=_sig12(longest + shortest),
        window_infimum_s=_sig12(longest),
        rootless_stretch=stretch,
    )


def graph_at_step(schedule: Schedule, k: int, dt: float) -> int:
    """Index of the graph active on step ``k``, ``[k dt, (k+1) dt)``, as :func:`step_segments` has it.

    Read at mid-step, away from any switch on the step grid. It gives the graph of a sample
    no step starts from: the last one of a run (``sigma(t_end)``, the graph after a switch at
    ``t_end``).
    """
    return schedule.index_at((k + 0.5) * dt)


def step_segments(schedule: Schedule, n_steps: int, dt: float) -> list[tuple[int, int, int]]:
    """Constant-graph runs of steps: ``(first_step, stop_step, graph_index)``.

    Step ``k`` covers ``[k dt, (k+1) dt)``. Every switching instant must fall on the step
    grid (to ``STEP_TOL`` of a step), so that the graph is constant within each step and switches
    exactly at the instant; otherwise a ``ValueError`` says which switch does not.
    """
    if n_steps < 0 or dt <= 0:
        raise ValueError(f"need n_steps >= 0 and dt > 0, got {n_steps}, {dt}")
    segs: list[tuple[int, int, int]] = []
    for iv in schedule.intervals(n_steps * dt):
        ka = int(round(iv.start / dt))
        if not is_multiple_of(iv.start, dt):
            raise ValueError(f"switch at t = {iv.start:g} s is not a multiple of dt = {dt:g} s")
        kb = int(round(iv.stop / dt)) if np.isfinite(iv.stop) else n_steps
        if kb < n_steps and not is_multiple_of(iv.stop, dt):
            raise ValueError(f"switch at t = {iv.stop:g} s is not a multiple of dt = {dt:g} s")
        kb = min(kb, n_steps)
        if kb <= ka:
            continue
        if segs and segs[-1][2] == iv.index and segs[-1][1] == ka:
            segs[-1] = (segs[-1][0], kb, iv.index)
        else:
            segs.append((ka, kb, iv.index))
    return segs
