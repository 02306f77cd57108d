"""Small file-system helpers shared by the output checks and writers."""

from __future__ import annotations

import os
import stat


def is_special(path) -> bool:
    """An existing path that is neither a regular file nor a folder: a device or a pipe
    (``/dev/null``, ``/dev/stdout`` on a pipe, a FIFO)."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return not (stat.S_ISREG(mode) or stat.S_ISDIR(mode))
