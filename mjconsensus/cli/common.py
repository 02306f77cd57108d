"""What every subcommand shares: the one-line usage error, the parser class, option types."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from mjconsensus._util.files import names_directory
from mjconsensus.scenarios.loader import resolve
from mjconsensus.scenarios.types import Scenario

__all__ = ["UsageError", "Parser", "positive_float", "positive", "output_path", "load_scenario"]


class UsageError(Exception):
    """Bad input: reported in one line, exit status 2.

    ``usage``: for a command line argparse could not parse, the usage line of the (sub)command,
    printed after the error.
    """

    def __init__(self, message: str, *, usage: str | None = None):
        super().__init__(message)
        self.usage = usage


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are a :class:`UsageError` carrying a short usage line."""

    def error(self, message: str) -> NoReturn:  # raises instead of exiting
        """Raise :class:`UsageError` with ``message`` and this parser's short usage line."""
        raise UsageError(message, usage=self.short_usage())

    def short_usage(self) -> str:
        """``usage: PROG ARGS [options]; see 'PROG --help'``: one line, however many options there are."""
        positionals = [a for a in self._actions if not a.option_strings and a.help is not argparse.SUPPRESS]
        words = []
        for a in positionals:
            words.append(f"{a.metavar} ..." if isinstance(a, argparse._SubParsersAction) else a.dest.upper())
        return f"usage: {' '.join([self.prog, *words])} [options]; see '{self.prog} --help'"


def positive_float(text: str) -> float:
    """An argparse type: a positive finite float."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not np.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive finite number, got {text!r}")
    return v


def positive(kind: type) -> Callable[[str], Any]:
    """An argparse type: a positive ``kind`` (int or float)."""

    def parse(text: str):
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a positive {kind.__name__}, got {text!r}") from None
        if not (np.isfinite(v) and v > 0):
            raise argparse.ArgumentTypeError(f"expected a positive {kind.__name__}, got {text!r}")
        return v

    return parse


def output_path(text: str) -> Path:
    """An argparse type: the path of a file to write. One that names a folder (``out/``) is refused
    here, since ``Path`` would drop the trailing ``/``."""
    if not text:
        raise argparse.ArgumentTypeError("expected a file name, got an empty string")
    if names_directory(text):
        raise argparse.ArgumentTypeError(f"expected a file name, got {text!r}, which names a folder")
    return Path(text)


def load_scenario(
    spec: str, *, allow_unproven: bool = False, overrides: dict | None = None, options: dict | None = None
) -> Scenario:
    """A shipped name or a .toml path; bad input raises ScenarioError (exit status 2).

    ``options`` maps an overridden field to the option that set it (``{"dt": "--dt"}``), so an
    error the option causes names the option.
    """
    return resolve(spec, allow_unproven=allow_unproven, overrides=overrides, options=options)
