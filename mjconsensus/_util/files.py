"""Small file-system helpers shared by the loaders, the output checks and the writers."""

from __future__ import annotations

import os
import stat
from collections.abc import Callable


def is_special(path) -> bool:
    """An existing path that is neither a regular file nor a folder: a device or a pipe
    (``/dev/null``, ``/dev/stdout`` on a pipe, a FIFO)."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return not (stat.S_ISREG(mode) or stat.S_ISDIR(mode))


def read_text(
    path, kind: str, error: Callable[..., Exception], missing: Callable[..., Exception] | None = None, *, label=None
) -> str:
    """The UTF-8 text of the ``kind`` file (``"scenario"``, ``"sweep"``) at ``path``, or
    ``error(reason, file=label)`` in one line (``missing`` for a file that does not exist);
    ``label`` names the file in the message (default: ``path``)."""
    file = str(path) if label is None else label
    try:
        with open(path, encoding="utf-8") as f:
            return f.read()
    except FileNotFoundError:
        raise (missing or error)(f"{kind} file not found", file=file) from None
    except IsADirectoryError:
        raise error(f"expected a {kind} file, found a directory", file=file) from None
    except (OSError, UnicodeDecodeError) as e:
        raise error(f"cannot read the {kind} file: {e}", file=file) from None
