"""What every command-line test checks of a refusal: exit status 2, one error line, no traceback."""

from __future__ import annotations

import re


def assert_one_line_error(capsys, code, *needles):
    """One error line; a command line argparse could not parse adds one usage line after it."""
    out, err = capsys.readouterr()
    assert code == 2
    lines = err.splitlines()
    assert err.startswith("mjconsensus: error: ") and len(lines) in (1, 2) and err.endswith("\n"), err
    if len(lines) == 2:
        assert re.fullmatch(r"usage: mjconsensus( [\w-]+)? .*; see 'mjconsensus( [\w-]+)? --help'", lines[1]), err
    assert "Traceback" not in err + out
    for n in needles:
        assert n in err
    return err
