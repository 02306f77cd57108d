"""Argument checks for the public API: a wrong type is a ``TypeError`` naming the function, the
parameter, what it accepts and what it got (never an ``AttributeError`` from deep inside)."""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

__all__ = ["expect", "expect_path", "expect_callable", "expect_mapping"]


def _got(value: Any) -> str:
    text = repr(value)
    return f"{type(value).__name__} {text if len(text) <= 40 else text[:37] + '...'}"


def expect(func: str, name: str, value: Any, types: Any, accepts: str) -> None:
    """``TypeError`` unless ``isinstance(value, types)`` (a bool is not taken for a number)."""
    allowed = types if isinstance(types, tuple) else (types,)
    if not isinstance(value, allowed) or (isinstance(value, bool) and bool not in allowed):
        raise TypeError(f"{func}(): {name} must be {accepts}; got {_got(value)}")


def expect_path(func: str, name: str, value: Any, accepts: str = "a path (str or os.PathLike)") -> None:
    """``TypeError`` unless ``value`` is a ``str`` or an ``os.PathLike``."""
    expect(func, name, value, (str, os.PathLike), accepts)


def expect_callable(func: str, name: str, value: Any, accepts: str, *, optional: bool = True) -> None:
    """``TypeError`` unless ``value`` is callable (or None, if ``optional``)."""
    if not (callable(value) or (optional and value is None)):
        raise TypeError(f"{func}(): {name} must be {accepts}; got {_got(value)}")


def expect_mapping(func: str, name: str, value: Any, accepts: str, *, optional: bool = True) -> None:
    """``TypeError`` unless ``value`` is a mapping (or None, if ``optional``)."""
    if not (isinstance(value, Mapping) or (optional and value is None)):
        raise TypeError(f"{func}(): {name} must be {accepts}; got {_got(value)}")
