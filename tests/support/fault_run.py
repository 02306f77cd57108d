"""Run the ``mjconsensus`` command in this process, with faults armed at named moments.

    python fault_run.py [MOMENT=ACTION ...] -- run example3 --summary s.json ...

``MOMENT`` is ``module:attribute[#n]`` (``attribute`` may be ``Class.method``): the ``n``-th call
(default the first) of that function does ``ACTION`` first and then runs as usual. ``ACTION``
is a signal name (``INT``, ``TERM``, ``HUP``): the process sends itself that real signal with
``os.kill``, and the handler runs right there, as it would for a signal from outside that
arrived at that moment. Or ``ENOSPC``/``EIO``: the call raises that ``OSError`` instead of running.

The exit status is the command's. Used by tests/cli/test_faults.py.
"""

from __future__ import annotations

import errno
import importlib
import os
import signal
import sys


def _arm(moment: str, action: str) -> None:
    target, _, nth = moment.partition("#")
    module_name, _, attr = target.partition(":")
    owner = importlib.import_module(module_name)
    *path, name = attr.split(".")
    for part in path:
        owner = getattr(owner, part)
    real = getattr(owner, name)
    wanted = int(nth or 1)
    calls = [0]

    def armed(*args, **kwargs):
        calls[0] += 1
        if calls[0] == wanted:
            if action in ("ENOSPC", "EIO"):
                code = getattr(errno, action)
                raise OSError(code, os.strerror(code))
            os.kill(os.getpid(), getattr(signal, f"SIG{action}"))
        return real(*args, **kwargs)

    setattr(owner, name, armed)


def main(argv: list[str]) -> int:
    split = argv.index("--")
    import mjconsensus  # noqa: F401  (chooses the GL backend before anything imports mujoco)

    for spec in argv[:split]:
        moment, _, action = spec.partition("=")
        _arm(moment, action)
    from mjconsensus.cli import main as cli_main

    return cli_main(argv[split + 1 :])


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
