"""A progress bar for long runs: tqdm on a terminal, nothing otherwise."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager

__all__ = ["progress_hook", "count_bar"]


@contextmanager
def progress_hook(
    total_steps: int,
    *,
    enabled: bool | None = None,
    desc: str = "simulating",
    min_steps: int = 2000,
    unit: str = "step",
) -> Iterator[Callable[[int, int], None] | None]:
    """Yield a ``hook(done, total)`` that drives a tqdm bar, or None when there is no bar.

    The bar is shown only when ``enabled`` is not False, stderr and stdout are terminals
    (not a pipe or file, so logs and CI stay clean) and the run has at least ``min_steps``
    steps (a second or two of MuJoCo at 1 ms).
    """
    if enabled is None:
        enabled = sys.stdout.isatty() and sys.stderr.isatty()
    if not enabled or total_steps < min_steps:
        yield None
        return
    from tqdm import tqdm

    bar = tqdm(total=total_steps, desc=desc, unit=unit, unit_scale=True, leave=False, file=sys.stderr)
    last = [0]

    def hook(done: int, total: int) -> None:
        bar.update(done - last[0])
        last[0] = done

    try:
        yield hook
    finally:
        bar.close()


@contextmanager
def count_bar(
    total: int, *, enabled: bool | None = None, desc: str = "", unit: str = "case", delay: float = 0.0
) -> Iterator[Callable[[int], None]]:
    """Yield ``hook(failures)``, which counts one more item done and shows the failures so far.

    A tqdm bar (done of ``total``, rate, time left) on a terminal, as :func:`progress_hook`
    decides; otherwise the hook does nothing. ``delay``: the bar appears only once the work has
    taken that many seconds (work that is quick shows none).
    """
    if enabled is None:
        enabled = sys.stdout.isatty() and sys.stderr.isatty()
    if not enabled or total <= 0:
        yield lambda failures: None
        return
    from tqdm import tqdm

    bar = tqdm(total=total, desc=desc, unit=unit, leave=False, file=sys.stderr, dynamic_ncols=True, delay=delay)

    def hook(failures: int) -> None:
        bar.set_postfix_str(f"{failures} failed" if failures else "", refresh=False)
        bar.update(1)

    try:
        yield hook
    finally:
        bar.close()
