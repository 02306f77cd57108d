"""A user's controller class named in a scenario file: ``[controller] python = "file.py:Class"``.

The file is imported by its path (relative to the scenario file), once per process and file
version, as a module of its own; the class must define ``act``. Every failure is a
:class:`UserCodeError` whose message is one line: the import raised (its exception and the
line in the user's file), took longer than :func:`import_timeout` seconds, the class is not
there, has no ``act``, or its constructor refused ``params``. A process that runs the
scenario (a Dask worker of a sweep too) imports the file itself, by path.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.util
import os
import signal
import sys
import threading
import traceback
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

__all__ = ["UserCodeError", "resolve_spec", "controller_class", "make_controller", "import_timeout"]


class UserCodeError(ValueError):
    """A user controller that cannot be loaded or built (the message is one line)."""


def import_timeout() -> float:
    """Seconds an import may take: ``$MJCONSENSUS_IMPORT_TIMEOUT``, default 60."""
    try:
        return float(os.environ.get("MJCONSENSUS_IMPORT_TIMEOUT", "60"))
    except ValueError:
        return 60.0


def resolve_spec(spec: str, base: Path) -> str:
    """``"file.py:Class"`` with the file made absolute against ``base``; ``UserCodeError`` if malformed."""
    path, sep, name = spec.rpartition(":")
    if not sep or not path or not name.isidentifier() or not path.endswith(".py"):
        raise UserCodeError(f"expected 'file.py:ClassName', found {spec!r}")
    p = Path(path).expanduser()
    return f"{p if p.is_absolute() else (base / p).resolve()}:{name}"


_CACHE: dict[tuple[str, int, int], Any] = {}


@contextlib.contextmanager
def _time_limit(seconds: float, what: str) -> Iterator[None]:
    """Raise :class:`UserCodeError` if the block takes longer (main thread only; elsewhere no limit)."""
    if seconds <= 0 or threading.current_thread() is not threading.main_thread() or not hasattr(signal, "SIGALRM"):
        yield
        return

    def expired(signum, frame):
        raise UserCodeError(f"{what} took longer than {seconds:g} s (MJCONSENSUS_IMPORT_TIMEOUT)")

    previous = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def _where(e: BaseException, path: Path) -> str:
    """`` (file.py, line 3)``: the last frame of the traceback in the user's file, if there is one."""
    frames = [f for f in traceback.extract_tb(e.__traceback__) if Path(f.filename) == path]
    return f" ({path.name}, line {frames[-1].lineno})" if frames else ""


def controller_class(spec: str) -> type:
    """The class of an absolute ``"/path/file.py:Class"`` (:func:`resolve_spec`), imported once per file version."""
    file, _, name = spec.rpartition(":")
    path = Path(file)
    try:
        st = path.stat()
    except OSError as e:
        raise UserCodeError(f"cannot read {path}: {e.strerror or e}") from None
    key = (str(path), st.st_mtime_ns, st.st_size)
    module = _CACHE.get(key)
    if module is None:
        digest = hashlib.sha256(str(path).encode()).hexdigest()[:12]
        mod_name = f"mjconsensus_user_{path.stem}_{digest}"
        loader_spec = importlib.util.spec_from_file_location(mod_name, path)
        if loader_spec is None or loader_spec.loader is None:
            raise UserCodeError(f"cannot import {path}: not a Python file")
        module = importlib.util.module_from_spec(loader_spec)
        sys.modules[mod_name] = module  # dataclasses and pickling look the module up by name
        try:
            with _time_limit(import_timeout(), f"importing {path.name}"):
                loader_spec.loader.exec_module(module)
        except UserCodeError:
            sys.modules.pop(mod_name, None)
            raise
        except BaseException as e:
            sys.modules.pop(mod_name, None)
            if isinstance(e, KeyboardInterrupt):
                raise
            text = " ".join(str(e).split())
            raise UserCodeError(
                f"importing {path.name} failed: {type(e).__name__}{': ' + text if text else ''}{_where(e, path)}"
            ) from None
        _CACHE[key] = module
    cls = getattr(module, name, None)
    if not isinstance(cls, type):
        found = "nothing" if cls is None else type(cls).__name__
        raise UserCodeError(f"{path.name} has no class {name} (found {found})")
    act = getattr(cls, "act", None)
    if not callable(act) or getattr(act, "__qualname__", "") == "Controller.act":
        raise UserCodeError(f"class {name} in {path.name} has no act(obs, inbox) method")
    return cls


def make_controller(spec: str, params: Mapping[str, Any]) -> Any:
    """An instance of the class of ``spec`` built with ``params`` as keyword arguments."""
    cls = controller_class(spec)
    path = Path(spec.rpartition(":")[0])
    try:
        return cls(**dict(params))
    except Exception as e:
        text = " ".join(str(e).split())
        raise UserCodeError(
            f"{cls.__name__}(**params) raised {type(e).__name__}{': ' + text if text else ''}{_where(e, path)}"
        ) from None
