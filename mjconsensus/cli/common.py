"""What every subcommand shares: the one-line usage error, the parser class, option types."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from mjconsensus._util.files import names_directory
from mjconsensus.scenarios.loader import resolve
from mjconsensus.scenarios.types import Scenario

__all__ = ["UsageError", "Parser", "positive_float", "positive", "output_path", "load_scenario"]


class UsageError(Exception):
    """Bad input: reported in one line, exit status 2."""


class Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, no usage dump
        raise UsageError(message)


def positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not np.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive finite number, got {text!r}")
    return v


def positive(kind):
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


def load_scenario(spec: str, *, allow_unproven: bool = False, overrides: dict | None = None) -> Scenario:
    """A shipped name or a .toml path; bad input raises ScenarioError (exit status 2)."""
    return resolve(spec, allow_unproven=allow_unproven, overrides=overrides)
