"""How much memory this process may use: the smallest of the machine's, its cgroup's and its rlimit's."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["physical_memory", "process_limit", "memory_limit", "format_bytes"]


def physical_memory() -> int | None:
    """This machine's physical memory in bytes (None where the OS does not say)."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, OSError, ValueError):
        return None


def _cgroup_limit() -> int | None:
    """The memory limit of this process's cgroup (v2 ``memory.max`` or v1 ``memory.limit_in_bytes``)."""
    try:
        lines = Path("/proc/self/cgroup").read_text().splitlines()
    except OSError:
        return None
    for line in lines:
        _, controllers, where = line.split(":", 2)
        if controllers == "":
            candidates = [Path("/sys/fs/cgroup") / where.lstrip("/") / "memory.max"]
        elif "memory" in controllers.split(","):
            candidates = [Path("/sys/fs/cgroup/memory") / where.lstrip("/") / "memory.limit_in_bytes"]
        else:
            continue
        for c in candidates:
            try:
                text = c.read_text().strip()
            except OSError:
                continue
            if text.isdigit() and int(text) < 1 << 60:  # v1 says "no limit" with a huge number
                return int(text)
    return None


def _address_space_left() -> int | None:
    """``RLIMIT_AS`` minus the address space in use (``ulimit -v``), or None without such a limit."""
    try:
        import resource

        soft = resource.getrlimit(resource.RLIMIT_AS)[0]
    except (ImportError, OSError, ValueError):
        return None
    if soft == resource.RLIM_INFINITY:
        return None
    used = 0
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmSize:"):
                used = int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return max(0, soft - used)


def process_limit() -> int | None:
    """The tighter of the cgroup's memory limit and the address space ``RLIMIT_AS`` leaves (None: neither)."""
    known = [x for x in (_cgroup_limit(), _address_space_left()) if x is not None]
    return min(known) if known else None


def memory_limit() -> int | None:
    """The most memory an allocation may hope for, in bytes: the smaller of the physical memory
    and :func:`process_limit` (None if neither is known)."""
    known = [x for x in (physical_memory(), process_limit()) if x is not None]
    return min(known) if known else None


def format_bytes(n: float) -> str:
    """``1536`` -> ``"1.5 KiB"``: bytes in binary units, one decimal."""
    for unit in ("bytes", "KiB", "MiB", "GiB", "TiB"):
        if n < 1024 or unit == "TiB":
            return f"{n:.0f} {unit}" if unit == "bytes" else f"{n:.1f} {unit}"
        n /= 1024
    raise AssertionError  # pragma: no cover
