"""What every command-line test checks of a refusal: one line on stderr, exit status 2, no traceback."""

from __future__ import annotations


def assert_one_line_error(capsys, code, *needles):
    out, err = capsys.readouterr()
    assert code == 2
    assert err.startswith("mjconsensus: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err + out
    for n in needles:
        assert n in err
    return err
