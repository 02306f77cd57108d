"""How long validating a sweep of 1e5 cases takes (issue 22: "1e5 cases validated in seconds").

Usage: ``python -m mjconsensus.studies.validation_bench [--cases 100000] [--sample 200] [--distinct 19600]``

The sweep is Example 1 over three axes, one of each group of fields that the loader's rules
read apart (docs/sweeps.md, "Validation"): ``schedule.dwell`` (the model: 20 values),
``initial.q_link`` (the start: 50 values) and ``description`` (a label: ``cases / 1000``
values). It prints the time :func:`mjconsensus.load_sweep` takes for all of them, and, for
comparison, the time of loading ``--sample`` of its cases one by one as every case was
before (the loader, its theorem conditions and the resolved scenario, each case alone),
scaled to all cases.

Then a sweep in which every case is a model of its own, ``--distinct`` cases of Example 1 over
``gains`` (10 values) x ``schedule.dwell`` (40) x ``graphs`` (``distinct / 400`` lists of three
graphs): validation loads each case (the largest such sweep the limit ``MAX_SCENARIO_LOADS``
accepts is the default), with the theorem conditions judged once per gains and once per graphs.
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


def distinct_sweep_text(cases: int) -> str:
    """``cases`` (a multiple of 400) distinct models: gains x schedule.dwell x graphs."""
    gains = [{"roots": [round(-1.0 - 0.1 * k, 1), -1.0, -1.0]} for k in range(10)]
    dwells = [round(0.05 * (k + 1), 2) for k in range(40)]
    g1, g2, g3 = [[2, 1], [4, 1], [5, 3]], [[1, 5], [2, 3], [2, 4]], [[3, 2], [3, 4], [4, 5]]
    extra = [[r, s] for r in range(1, 6) for s in range(1, 6) if r != s and [r, s] not in g1]
    pairs = itertools.islice(itertools.combinations(extra, 2), max(1, cases // 400))
    graphs = [[{"edges": g1 + list(more)}, {"edges": g2}, {"edges": g3}] for more in pairs]

    def toml(v) -> str:  # inline tables: JSON's text for the rest
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {toml(x)}" for k, x in v.items()) + " }"
        return "[" + ", ".join(map(toml, v)) + "]" if isinstance(v, list) else canonical(v)

    grid = f'gains = {toml(gains)}\n"schedule.dwell" = {toml(dwells)}\ngraphs = {toml(graphs)}\n'
    return f'base = "example1"\n[grid]\n{grid}'


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    parser.add_argument("--cases", type=int, default=100_000, help="cases in the sweep (a multiple of 1000)")
    parser.add_argument("--sample", type=int, default=200, help="cases loaded one by one for the comparison")
    parser.add_argument("--distinct", type=int, default=19_600, help="cases of distinct models (a multiple of 400)")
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
    t0 = time.perf_counter()
    distinct = loads_sweep(distinct_sweep_text(args.distinct), progress=False)
    took = time.perf_counter() - t0
    k = len(distinct.cases)
    print(f"distinct models: {k} cases validated in {took:.2f} s ({took / k * 1e3:.2f} ms a case)")
    print(f"load average after: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
