"""How long validating a sweep of 1e5 cases takes (issue 22: "1e5 cases validated in seconds").

Usage: ``python -m mjconsensus.studies.validation_bench [--cases 100000] [--sample 200] [--distinct 19960]``

The sweep is Example 1 over three axes, one of each group of fields that the loader's rules
read apart (docs/sweeps.md, "Validation"): ``schedule.dwell`` (the model: 20 values),
``initial.q_link`` (the start: 50 values) and ``description`` (a label: ``cases / 1000``
values). It prints the time :func:`mjconsensus.load_sweep` takes for all of them, and, for
comparison, the time of loading ``--sample`` of its cases one by one as every case was
before (the loader, its theorem conditions and the resolved scenario, each case alone),
scaled to all cases.

Then two sweeps in which every case is a model of its own: ``--cases`` cases over ``gains`` (10
values) x ``schedule.dwell`` (100) x ``graphs`` (``cases / 1000`` lists of three graphs), where
the gains are loaded apart from the rest of the model (10 + 100 x ``cases / 1000`` loads); and
``--distinct`` cases over ``schedule.dwell`` (40) x ``graphs``, one load a case (the default is
the largest such sweep that ``MAX_SCENARIO_LOADS`` accepts).
No assertion: the numbers go in docs/sweeps.md. The machine's load average is printed with them
(it is shared).
"""

from __future__ import annotations

import argparse
import itertools
import os
import random
import time
import tomllib

from mjconsensus.scenarios.loader import shipped
from mjconsensus.studies.sweep import _build_case, canonical, loads_sweep, package_version


def sweep_text(cases: int) -> str:
    dwells = [round(0.05 * (k + 1), 2) for k in range(20)]
    starts = [[2.5, 1.9, -2.4, 1.57, round(-3.0 + 0.1 * k, 1)] for k in range(50)]
    labels = [f"variant {k}" for k in range(max(1, cases // 1000))]
    return (
        'base = "example1"\n[grid]\n'
        f'"schedule.dwell" = {canonical(dwells)}\n"initial.q_link" = {canonical(starts)}\n'
        f'"description" = {canonical(labels)}\n'
    )


def distinct_sweep_text(gains: int, dwells: int, graphs: int) -> str:
    """A grid of Example 1 over ``gains`` x ``schedule.dwell`` x ``graphs`` (lists of three graphs, G1
    with one to three edges more): every case a model of its own (``gains = 0``: no gains axis)."""
    g1, g2, g3 = [[2, 1], [4, 1], [5, 3]], [[1, 5], [2, 3], [2, 4]], [[3, 2], [3, 4], [4, 5]]
    extra = [[r, s] for r in range(1, 6) for s in range(1, 6) if r != s and [r, s] not in g1]
    more = itertools.chain.from_iterable(itertools.combinations(extra, k) for k in (1, 2, 3))
    axes = {
        "gains": [{"roots": [round(-1.0 - 0.1 * k, 1), -1.0, -1.0]} for k in range(gains)],
        "schedule.dwell": [round(0.001 * (k + 1), 3) for k in range(dwells)],
        "graphs": [[{"edges": g1 + list(e)}, {"edges": g2}, {"edges": g3}] for e in itertools.islice(more, graphs)],
    }

    def toml(v) -> str:  # inline tables: JSON's text for the rest
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {toml(x)}" for k, x in v.items()) + " }"
        return "[" + ", ".join(map(toml, v)) + "]" if isinstance(v, list) else canonical(v)

    grid = "".join(f"{canonical(a)} = {toml(vs)}\n" for a, vs in axes.items() if vs)
    return f'base = "example1"\n[grid]\n{grid}'


def _timed(label: str, text: str) -> None:
    t0 = time.perf_counter()
    sweep = loads_sweep(text, progress=False)
    took = time.perf_counter() - t0
    k = len(sweep.cases)
    print(f"{label}: {k} cases validated in {took:.2f} s ({took / k * 1e6:.0f} us a case)")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    parser.add_argument("--cases", type=int, default=100_000, help="cases in the sweep (a multiple of 1000)")
    parser.add_argument("--sample", type=int, default=200, help="cases loaded one by one for the comparison")
    parser.add_argument("--distinct", type=int, default=19_960, help="cases of the one-group sweep (a multiple of 40)")
    args = parser.parse_args(argv)
    text = sweep_text(args.cases)
    print(f"load average before: {os.getloadavg()[0]:.1f}")
    t0 = time.perf_counter()
    sweep = loads_sweep(text, progress=False)
    grouped = time.perf_counter() - t0
    n = len(sweep.cases)
    print(f"load_sweep: {n} cases validated in {grouped:.2f} s ({grouped / n * 1e6:.0f} us a case)")
    base_doc = tomllib.loads(shipped()["example1"].read_text())
    sample = random.Random(0).sample(sweep.cases, min(args.sample, n))
    version = package_version()
    t0 = time.perf_counter()
    for c in sample:
        _build_case("<sweep>", c.index, c.values, c.fields, base_doc, "example1", False, version)
    alone = (time.perf_counter() - t0) / len(sample)
    print(
        f"each case alone: {alone * 1e3:.2f} ms a case, {alone * n:.0f} s for {n} cases "
        f"({alone * n / grouped:.0f} x the grouped validation)"
    )
    _timed("distinct models, gains apart", distinct_sweep_text(10, 100, max(1, args.cases // 1000)))
    _timed("distinct models, one group", distinct_sweep_text(0, 40, max(1, args.distinct // 40)))
    print(f"load average after: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
