"""What every refusal on the command line looks like: exit status 2 and one line on stderr."""

from __future__ import annotations


def assert_one_line_error(capsys, code, *needles):
    out, err = capsys.readouterr()
    assert code == 2
    assert err.startswith("mjconsensus: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err + out
    for n in needles:
        assert n in err
    return err
