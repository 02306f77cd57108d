"""Keep rerun's own log lines off stderr: the package reports a failed stream itself, in one line."""

from __future__ import annotations

import os

__all__ = ["quiet_rerun_log"]


def quiet_rerun_log() -> str:
    """Set ``RUST_LOG=off`` unless it is set already; return its value.

    rerun's SDK logs from Rust (a viewer that cannot be reached, a flush that timed out) and
    reads ``RUST_LOG`` once, when ``rerun`` is first imported, so this runs before that. Set
    ``RUST_LOG=warn`` yourself to see rerun's lines.
    """
    os.environ.setdefault("RUST_LOG", "off")
    return os.environ["RUST_LOG"]
