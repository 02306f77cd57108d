"""The fault campaign of issue 22 on the newer surfaces (sweep files, sweep-report, robot sections,
live viewing, the Python API), one class after another: no crash, nothing destroyed, no traceback,
no hang, bad input refused, memory checked before work, clear messages (docs/promises.md).

Each case runs the real command (or a real Python process using the API) and checks the
documented exit status and its one line; a refusal before anything runs calls the command in this
process (``here``: the same ``main`` the console script runs, without an interpreter's start-up),
crashes, signals and hangs get a process of their own. A hang case is bounded by the time the
promise allows, with generous slack, since the machine may be loaded.
"""

from __future__ import annotations

import os
import signal as signal_module
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from process_limits import NO_BYTECODE, wait_until_cpu

import mjconsensus as mc
from mjconsensus.scenarios.fields import ScenarioError
from mjconsensus.scenarios.robot_effects import MAX_STEPS_PER_SAMPLE, steps_per_sample

ROOT = Path(__file__).resolve().parents[2]


def _env(**extra: str) -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""), **extra)


def _cli(tmp_path: Path, *argv: str, timeout: float = 120, **kwargs) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "mjconsensus", *argv]
    return subprocess.run(cmd, cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=timeout, **kwargs)


@pytest.fixture
def here(tmp_path, monkeypatch, capsys):
    """The command in this process, in ``tmp_path``: for a refusal before anything runs, what
    :func:`_cli` gives (exit status, stdout, stderr) without starting an interpreter."""
    from mjconsensus.cli import main

    monkeypatch.chdir(tmp_path)

    def run(*argv: str) -> subprocess.CompletedProcess:
        capsys.readouterr()
        code = main(list(argv))
        out, err = capsys.readouterr()
        return subprocess.CompletedProcess(["mjconsensus", *argv], code, out, err)

    return run


def _py(tmp_path: Path, code: str, timeout: float = 120) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-c", code]
    return subprocess.run(cmd, cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=timeout)


def _one_line(stderr: str, *words: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert "Traceback" not in stderr
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


# --- (1) crash: a sample period that overflows the compiled controller's counter ------------------


def _robot_file(tmp_path: Path, rate_hz: str) -> Path:
    text = (ROOT / "examples" / "robots" / "realistic_arm.toml").read_text()
    text = text.replace("rate_hz = 1000.0", f"rate_hz = {rate_hz}", 1)
    path = tmp_path / "arm.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("rate", ["1e-300", "1e-12", "1e-6"])
@pytest.mark.slow
def test_tiny_controller_rate_is_refused_not_a_sigfpe(tmp_path, rate):
    path = _robot_file(tmp_path, rate)
    res = _cli(tmp_path, "run", str(path), "--duration", "1", "--summary", "s.json")
    assert res.returncode == 2, (res.returncode, res.stderr)  # was -8 / 136 (SIGFPE), nothing written
    _one_line(res.stderr, "controller.rate_hz", "expected a sample period")
    assert not (tmp_path / "s.json").exists()
    api = _py(
        tmp_path,
        f"import mjconsensus as mc\ntry:\n mc.run(mc.load({str(path)!r}, duration=1))\nexcept mc.ScenarioError as e:\n print(e)",
    )
    assert api.returncode == 0 and "controller.rate_hz" in api.stdout, (api.returncode, api.stderr)


@settings(max_examples=60, deadline=None)
@given(rate=st.floats(min_value=1e-300, max_value=1e3, allow_subnormal=False), dwell=st.sampled_from([0.1, 1.0, 7.0]))
def test_an_accepted_rate_samples_within_the_dwell_and_fits_the_counter(rate, dwell):
    try:
        sc = mc.load("example1", fields={"controller.rate_hz": rate, "schedule.dwell": dwell})
    except ScenarioError as e:
        assert "controller.rate_hz" in str(e) and "\n" not in str(e)
        return
    period = steps_per_sample(sc.controller, sc.dt)
    assert 1 <= period <= MAX_STEPS_PER_SAMPLE
    assert period <= round(dwell / sc.dt) and round(dwell / sc.dt) % period == 0


# --- (2) data destroyed: no output over an input of the same command ----------------------------


def _results_table(path: Path, rows: int = 4) -> bytes:
    import json

    import pyarrow as pa
    import pyarrow.parquet as pq

    from mjconsensus.studies.sweep_run import METADATA_KEY

    table = pa.table(
        {
            "case": list(range(rows)),
            "case_id": [f"{k:016x}" for k in range(rows)],
            "x": [0.1 * (k + 1) for k in range(rows)],
            "status": ["completed"] * rows,
            "agreed": [k % 2 == 0 for k in range(rows)],
            "time_to_agreement_s": [1.0 + k for k in range(rows)],
        }
    ).replace_schema_metadata({METADATA_KEY: json.dumps({"axes": ["x"], "sweep_file": "s.toml"})})
    pq.write_table(table, path)
    return path.read_bytes()


SWEEP = 'base = "example1"\n[set]\nduration = 0.5\n[grid]\n"schedule.dwell" = [0.1, 0.2]\n'


@pytest.mark.parametrize(
    "argv",
    [
        ["sweep-report", "r.parquet", "--table", "r.parquet"],
        ["sweep-report", "r.parquet", "--out", "r.parquet"],
        ["sweep-report", "r.parquet", "--table", "link.md"],  # a symbolic link to the results
        ["sweep-report", "r.parquet", "--table", "r.parquet.parts/t.md"],
        ["sweep", "s.parquet", "--out", "s.parquet", "--resume"],
        ["run", "sc.toml", "--summary", "sc.toml"],
        ["compare", "sc.toml", "--json", "sc.toml"],
    ],
)
def test_no_output_is_written_over_an_input(tmp_path, here, argv):
    old = _results_table(tmp_path / "r.parquet")
    (tmp_path / "r.parquet.parts").mkdir()
    (tmp_path / "link.md").symlink_to("r.parquet")
    scenario = (ROOT / "mjconsensus" / "scenarios" / "files" / "example1.toml").read_text()
    (tmp_path / "sc.toml").write_text(scenario)
    (tmp_path / "s.parquet").write_text(SWEEP)  # a sweep file of any name is read as TOML
    res = here(*argv)
    assert res.returncode == 2, (res.returncode, res.stderr)
    _one_line(res.stderr, "an input of this command")
    assert (tmp_path / "r.parquet").read_bytes() == old
    assert (tmp_path / "s.parquet").read_text() == SWEEP
    assert (tmp_path / "sc.toml").read_text() == scenario
    assert list((tmp_path / "r.parquet.parts").iterdir()) == []


def test_report_outputs_may_not_share_a_file(tmp_path, here):
    _results_table(tmp_path / "r.parquet")
    res = here("sweep-report", "r.parquet", "--table", "t.svg", "--out", "t.svg")
    assert res.returncode == 2
    _one_line(res.stderr, "would be written to the same file")
    assert not (tmp_path / "t.svg").exists()


# --- (3, 7) sweep-report on what is not a results table: one line naming it -----------------------


def _parquet(path: Path, columns: dict, meta: bytes | None) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    from mjconsensus.studies.sweep_run import METADATA_KEY

    table = pa.table(columns)
    pq.write_table(table if meta is None else table.replace_schema_metadata({METADATA_KEY: meta}), path)


RESULT_COLUMNS = {"case": [0], "case_id": ["a"], "x": [0.1], "status": ["completed"], "agreed": [True]}


@pytest.mark.parametrize(
    "make, needle",
    [
        (lambda p: p.mkdir(), "is a directory"),
        (lambda p: os.mkfifo(p), "is not a regular file"),
        (
            lambda p: _parquet(p, {**RESULT_COLUMNS}, None),
            "not a table written by mjconsensus sweep (no sweep metadata)",
        ),
        (lambda p: _parquet(p, {"a": [1]}, b'{"axes": []}'), "no case and case_id columns"),
        (lambda p: _parquet(p, RESULT_COLUMNS, b"{not json"), "metadata is not valid JSON"),
        (lambda p: _parquet(p, RESULT_COLUMNS, b'{"axes": ["y"]}'), "does not list the sweep's axes"),
        (lambda p: _parquet(p, RESULT_COLUMNS, b"[1, 2]"), "does not list the sweep's axes"),
        (lambda p: p.write_bytes(b"PAR1 not really"), "not a readable Parquet file"),
    ],
)
def test_sweep_report_names_what_is_wrong_with_its_input(tmp_path, here, make, needle):
    make(tmp_path / "r.parquet")
    res = here("sweep-report", "r.parquet")
    assert res.returncode == 2, (res.returncode, res.stderr)
    _one_line(res.stderr, "r.parquet", needle)


def test_sweep_report_on_dev_zero_and_on_only_corrupt_parts(tmp_path, here):
    res = here("sweep-report", "/dev/zero")
    assert res.returncode == 2
    _one_line(res.stderr, "/dev/zero", "is not a regular file")
    (tmp_path / "r.parquet.parts").mkdir()
    (tmp_path / "r.parquet.parts" / "00000000-a.parquet").write_bytes(b"torn")
    res = here("sweep-report", "r.parquet")
    assert res.returncode == 2
    _one_line(res.stderr, "none of the 1 parts in r.parquet.parts is a readable Parquet file")


def test_a_stray_part_of_another_sweep_is_named(tmp_path, here):
    _results_table(tmp_path / "r.parquet")
    (tmp_path / "r.parquet.parts").mkdir()
    stray = tmp_path / "r.parquet.parts" / "00000009-b.parquet"
    _parquet(stray, {"case": [9], "case_id": ["b"], "gains": ["[1]"]}, b'{"axes": ["gains"]}')
    res = here("sweep-report", "r.parquet")
    assert res.returncode == 2
    _one_line(res.stderr, str(Path("r.parquet.parts") / "00000009-b.parquet"), "a part of another sweep")


# --- (3, 4, 5) sweep files: non-finite values, overflowing ranges, repeated axes, huge axes -------

SWEEP_REFUSALS = {
    "inf in the grid": ('[grid]\n"schedule.dwell" = [0.1, inf]\n', 'grid["schedule.dwell"]: expected finite values'),
    "nan in the grid": ('[grid]\n"schedule.dwell" = [nan]\n', 'grid["schedule.dwell"]: expected finite values'),
    "inf inside a value": (
        "[grid]\ngains = [{roots = [-1.0, -1.0, -inf]}]\n",
        'grid["gains"]: expected finite values',
    ),
    "integers beyond int64": (
        '[random]\ncount = 2\nseed = 1\n"initial.seed" = { integers = [0, 100000000000000000000] }\n',
        "expected bounds within",
    ),
    "uniform range overflows": (
        '[random]\ncount = 2\nseed = 1\n"schedule.dwell" = { uniform = [-1.7e308, 1.7e308] }\n',
        "expected a range hi - lo that is a finite number",
    ),
    "nan choice": ('[random]\ncount = 2\nseed = 1\n"schedule.dwell" = { choice = [0.1, nan] }\n', "finite values"),
    "quoted and dotted": (
        '[grid]\n"schedule.dwell" = [0.1]\nschedule.dwell = [0.2]\n',
        'grid["schedule.dwell"]: expected each field once, found it twice',
    ),
    "quoted and sub-table": (
        '[grid]\n"schedule.dwell" = [0.1]\n[grid.schedule]\ndwell = [0.2]\n',
        'grid["schedule.dwell"]: expected each field once, found it twice',
    ),
    "set twice": ('[set]\n"duration" = 1.0\n"schedule.dwell" = 0.1\nschedule.dwell = 0.2\n', "found it twice"),
}


@pytest.mark.parametrize("case", sorted(SWEEP_REFUSALS))
def test_sweep_file_refusals_are_one_line(tmp_path, here, case):
    body, needle = SWEEP_REFUSALS[case]
    (tmp_path / "s.toml").write_text('base = "example1"\n' + body)
    res = here("sweep", "s.toml", "--out", "r.parquet")
    assert res.returncode == 2, (res.returncode, res.stderr)
    _one_line(res.stderr, "s.toml", needle)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def _values(n: int) -> str:
    return ", ".join(f"{0.001 * (k + 1):.3f}" for k in range(n))


def test_a_huge_axis_is_refused_by_its_length_at_once(tmp_path, here):
    """200 000 values: the old duplicate check compared each with all before it (minutes);
    refused now by the count alone. Bound: the command's start-up, generously."""
    (tmp_path / "s.toml").write_text(
        f'base = "example1"\n[grid]\n"initial.seed" = [{", ".join(map(str, range(200_000)))}]\n'
    )
    res = here("sweep", "s.toml", "--out", "r.parquet")
    assert res.returncode == 2
    _one_line(res.stderr, 'grid["initial.seed"]: expected at most 100000 values')


def test_a_million_cases_are_refused_before_any_is_built(tmp_path, here):
    axes = "\n".join(f'"graphs[{k}].seed" = [{", ".join(map(str, range(10)))}]' for k in range(6))
    (tmp_path / "s.toml").write_text(f'base = "example1"\n[grid]\n{axes}\n')
    res = here("sweep", "s.toml", "--out", "r.parquet")
    assert res.returncode == 2
    _one_line(res.stderr, "grid: expected at most 100000 cases, found 1000000")


def test_an_existing_out_is_refused_before_the_cases_are_validated(tmp_path, here):
    """A sweep whose every case fails validation: --out is named first, so the check came first."""
    (tmp_path / "s.toml").write_text('base = "example1"\n[grid]\n"schedule.dwell" = [-1.0, -2.0]\n')
    (tmp_path / "r.parquet").write_bytes(b"old")
    res = here("sweep", "s.toml", "--out", "r.parquet")
    assert res.returncode == 2
    _one_line(res.stderr, "r.parquet exists: pass --resume")
    assert (tmp_path / "r.parquet").read_bytes() == b"old"


_AXES = ["schedule.dwell", "duration", "initial.seed", "gains", "agent.count", "graphs[0].seed"]
_TOML_VALUES = st.one_of(
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.booleans(),
    st.text(max_size=5),
    st.lists(st.floats(allow_nan=True), max_size=3),
)


def _toml(v) -> str:
    import json
    import math

    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml(w) for w in v) + "]"
    return json.dumps(v) if isinstance(v, str) else str(v)


@settings(max_examples=80, deadline=None)
@given(
    grid=st.dictionaries(st.sampled_from(_AXES), st.lists(_TOML_VALUES, max_size=4), max_size=2),
    random=st.dictionaries(
        st.sampled_from(_AXES),
        st.tuples(st.sampled_from(["integers", "uniform", "loguniform", "choice"]), st.lists(_TOML_VALUES, max_size=3)),
        max_size=2,
    ),
    count=st.integers(-1, 3),
    dotted=st.booleans(),
)
def test_any_sweep_file_loads_or_is_one_sweep_error(grid, random, count, dotted):
    from mjconsensus.studies.sweep import SweepError, loads_sweep

    key = lambda k: k if dotted and "[" not in k else f'"{k}"'
    lines = ['base = "example1"', "[set]", "duration = 0.2", "[grid]"]
    lines += [f"{key(k)} = {_toml(v)}" for k, v in grid.items()]
    if random:
        lines += ["[random]", f"count = {count}", "seed = 3"]
        lines += [f"{key(k)} = {{ {kind} = {_toml(v)} }}" for k, (kind, v) in random.items()]
    try:
        sweep = loads_sweep("\n".join(lines) + "\n", file="h.toml")
    except SweepError as e:
        assert "\n" not in str(e) and str(e).startswith("h.toml")
        return
    for case in sweep.cases:
        assert set(case.values) == set(sweep.axes)


# --- (4, 6) limits on the API path: the same step and memory checks as the command line ----------


def test_the_api_refuses_what_the_command_refuses(tmp_path):
    cli = _cli(tmp_path, "run", "example1", "--duration", "1000000", timeout=60)
    assert cli.returncode == 2
    line = _one_line(cli.stderr, "needs about", "GiB of memory")
    code = (
        "import mjconsensus as mc\n"
        "for d in (1e6, 1e300):\n"
        "    try:\n"
        "        mc.run(mc.load('example1'), duration=d)\n"
        "    except ValueError as e:\n"
        "        print(type(e).__name__, e)\n"
    )
    api = _py(tmp_path, code, timeout=60)  # under the CLI's own memory limit: it would allocate otherwise
    assert api.returncode == 0, api.stderr
    first, second = api.stdout.strip().splitlines()
    assert first == "LimitExceeded " + line.removeprefix("mjconsensus: error: ")
    assert second.startswith("LimitExceeded duration: expected at most 1e+09 steps")


# --- (4) hangs: a peer that accepts and never answers is given up on; signals end every wait ------


@pytest.fixture
def silent_listener():
    """A TCP listener on 127.0.0.1 that accepts every connection and never sends a byte."""
    import socket
    import threading

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(16)
    held: list[socket.socket] = []
    stop = threading.Event()

    def accept() -> None:
        server.settimeout(0.2)
        while not stop.is_set():
            try:
                held.append(server.accept()[0])
            except OSError:
                continue

    thread = threading.Thread(target=accept, daemon=True)
    thread.start()
    yield server.getsockname()[1]
    stop.set()
    thread.join(5)
    for c in held:
        c.close()
    server.close()


def _popen(tmp_path: Path, *argv: str) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "mjconsensus", *argv]
    return subprocess.Popen(cmd, cwd=tmp_path, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for(path: Path, proc: subprocess.Popen, timeout: float) -> None:
    import time

    deadline = time.monotonic() + timeout
    while not path.exists():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, f"{path} not written within {timeout} s"
        time.sleep(0.05)


# The promise (docs/promises.md): a viewer gets 10 s to take the data and 5 s to close, once; a run
# of 1 s takes a few seconds more. Before, with a recording file as well, the flush was waited for
# again by the file's save and by the close (about 38 s), and a stop signal in that wait left a
# process that never exited. Bound: the promised waits and generous slack for start-up under load.
PROMISED_WAITS_S = 10 + 5
CONNECT_BOUND_S = PROMISED_WAITS_S + 20


def _complete_recording(path: Path) -> None:
    from rrd_reader import row_counts

    rows = row_counts(path)  # rerun reads it back: every quantity of the 1 s run is in it
    assert rows and min(rows.values()) > 0, rows


def _viewer_run(tmp_path: Path, port: int, *extra: str) -> subprocess.Popen:
    """``run example1`` for 1 s streamed to the silent listener on ``port``, a summary written first."""
    tmp_path.mkdir(exist_ok=True)
    url = f"rerun+http://127.0.0.1:{port}/proxy"
    return _popen(tmp_path, "run", "example1", "--duration", "1", "--connect", url, "--summary", "s.json",
                  "--no-progress", *extra)  # fmt: skip


def _end_times(procs: dict, timeout: float) -> dict:
    """When (``time.monotonic()``) each of the processes ``procs`` (name -> Popen) ended (their
    output is small: it waits in the pipes). One still running after ``timeout`` fails the test."""
    import time

    ended: dict = {}
    deadline = time.monotonic() + timeout
    while len(ended) < len(procs):
        for name, proc in procs.items():
            if name not in ended and proc.poll() is not None:
                ended[name] = time.monotonic()
        assert time.monotonic() < deadline, f"still running after {timeout} s: {set(procs) - set(ended)}"
        time.sleep(0.02)
    return ended


@pytest.mark.slow
def test_a_silent_viewer_is_waited_for_once_and_a_stop_signal_ends_the_wait(tmp_path, silent_listener):
    """Six commands side by side, each streaming to a viewer that never answers: the default wait
    (10 + 5 s, once) and ``--viewer-timeout 1``; and SIGTERM or SIGINT, with and without a
    recording file, sent once the summary is written (the waits on the viewer begin then)."""
    import time

    t0 = time.monotonic()
    waits = {
        "default": _viewer_run(tmp_path / "default", silent_listener, "--rrd", "r.rrd"),
        "asked": _viewer_run(tmp_path / "asked", silent_listener, "--rrd", "r.rrd", "--viewer-timeout", "1"),
    }
    stopped, folders = {}, {}
    for sig in (signal_module.SIGTERM, signal_module.SIGINT):
        for rrd in (False, True):
            folders[sig, rrd] = tmp_path / f"{sig.name}-{'recording' if rrd else 'summary'}"
            stopped[sig, rrd] = _viewer_run(folders[sig, rrd], silent_listener, *(["--rrd", "r.rrd"] if rrd else []))
    every = {**waits, **stopped}
    try:
        signalled = {}
        for key, proc in stopped.items():
            _wait_for(folders[key] / "s.json", proc, 4 * CONNECT_BOUND_S)
            proc.send_signal(key[0])
            signalled[key] = time.monotonic()
        ended = _end_times(every, 4 * CONNECT_BOUND_S)
        errs = {key: proc.communicate()[1] for key, proc in every.items()}
    finally:
        for proc in every.values():
            proc.kill()
    for name, proc in waits.items():
        assert proc.returncode in (0, 1), (name, errs[name])
        assert "Traceback" not in errs[name], errs[name]
        assert (tmp_path / name / "s.json").exists()
        _complete_recording(tmp_path / name / "r.rrd")
        warnings = [line for line in errs[name].splitlines() if "viewer" in line]
        assert len(warnings) == 1, errs[name]
    took = ended["default"] - t0
    assert took < CONNECT_BOUND_S, f"{took:.1f} s: the viewer was waited for more than once"
    took = ended["asked"] - t0
    assert took < PROMISED_WAITS_S, f"{took:.1f} s: the default waits, not the 1 s asked for"
    for (sig, rrd), proc in stopped.items():
        err, case = errs[sig, rrd], f"{sig.name}, {'with' if rrd else 'without'} a recording"
        assert proc.returncode == 128 + int(sig), (case, err)  # SIGTERM and SIGINT were ignored
        assert "Traceback" not in err and f"stopped by {sig.name}" in err, (case, err)
        # the promise is 2 s; a wait for the viewer it did (10 s at least) fails this under any load
        took = ended[sig, rrd] - signalled[sig, rrd]
        assert took < 10, f"{case}: {took:.1f} s from the signal to the exit"
        if rrd:
            _complete_recording(folders[sig, rrd] / "r.rrd")


SCHEDULER_BOUND_S = 4 * (1 + 10)  # the scheduler's 1 s given here, and the command's start-up


@pytest.mark.slow
def test_a_scheduler_that_is_not_dask_is_given_up_on(tmp_path, silent_listener):
    (tmp_path / "s.toml").write_text(SWEEP)
    res = _cli(tmp_path, "sweep", "s.toml", "--out", "r.parquet", "--scheduler", f"tcp://127.0.0.1:{silent_listener}",
               "--scheduler-timeout", "1", timeout=SCHEDULER_BOUND_S)  # fmt: skip
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert "no Dask scheduler answered within 1 s" in lines[-1] and "Traceback" not in res.stderr
    assert not (tmp_path / "r.parquet").exists() and not (tmp_path / "r.parquet.parts").exists()


def test_the_waits_on_peers_are_the_documented_ones_and_need_their_peer(tmp_path, capsys):
    """The defaults docs/promises.md gives (10 s for a viewer to take the data, 5 s to close, 10 s for
    a scheduler), and each option that changes one refused, in one line, without its peer."""
    from mjconsensus.cli import main
    from mjconsensus.outputs import recording
    from mjconsensus.studies import sweep_run

    assert (recording.FLUSH_TIMEOUT_S, recording.DISCONNECT_TIMEOUT_S, sweep_run.SCHEDULER_TIMEOUT_S) == (10, 5, 10)
    promises = (ROOT / "docs" / "promises.md").read_text()
    for row in ("(flush), once | 10 s (`run --viewer-timeout S`)", "| 5 s (no longer than `--viewer-timeout`)",
                "handshake included | 10 s (`--scheduler-timeout S`"):  # fmt: skip
        assert row in promises, row
    (tmp_path / "s.toml").write_text(SWEEP)
    for argv, needle in (
        (["run", "example1", "--viewer-timeout", "2"], "--viewer-timeout sets how long a live viewer is waited for"),
        (["sweep", str(tmp_path / "s.toml"), "--scheduler-timeout", "2"], "--scheduler-timeout sets how long"),
        (
            ["run", "example1", "--connect", "rerun+http://127.0.0.1:1/proxy", "--viewer-timeout", "0"],
            "--viewer-timeout",
        ),
    ):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert needle in err.splitlines()[0] and "Traceback" not in err, err  # (and argparse's usage line)


@pytest.mark.slow
def test_a_signal_while_connecting_to_a_silent_scheduler_ends_the_sweep(tmp_path, silent_listener):
    import time

    (tmp_path / "s.toml").write_text(SWEEP)
    proc = _popen(
        tmp_path, "sweep", "s.toml", "--out", "r.parquet", "--scheduler", f"tcp://127.0.0.1:{silent_listener}"
    )
    try:
        deadline = time.monotonic() + 60
        line = proc.stderr.readline()  # "s.toml: 2 cases, on tcp://...": connecting now
        assert "2 cases" in line and time.monotonic() < deadline, line
        time.sleep(1)
        proc.send_signal(signal_module.SIGTERM)
        _, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    assert proc.returncode == 143, err  # the first SIGTERM was ignored
    assert "stopped by SIGTERM" in err and "Traceback" not in err


@pytest.mark.parametrize(
    "address, needle",
    [
        ("foo", "expected SCHEME://HOST:PORT"),
        ("tcp://127.0.0.1:99999", "Port out of range"),
        ("tcp://127.0.0.1:0", "the port in 1..65535"),
        ("tcp://[::1", "Invalid IPv6 URL"),
        ("http://127.0.0.1:8786", "expected SCHEME://HOST:PORT with SCHEME one of tcp"),
    ],
)
def test_scheduler_addresses_are_checked_and_named(tmp_path, here, address, needle):
    (tmp_path / "s.toml").write_text(SWEEP)
    res = here("sweep", "s.toml", "--out", "r.parquet", "--scheduler", address)
    assert res.returncode == 2
    _one_line(res.stderr, f"--scheduler {address!r}", needle)


# --- (3, 4) a long discrete reference run stopped at several moments -----------------------------


@pytest.mark.parametrize("sig, cpu_s", [("INT", 0.8), ("TERM", 2.0), ("INT", 2.0)])
@pytest.mark.slow
def test_a_long_discrete_run_stops_within_the_promise(tmp_path, sig, cpu_s):
    """5e7 steps: the schedule's segments take tens of seconds to list, then the steps. A signal
    then: it kept computing ~100 s after Ctrl-C, and SIGTERM gave a traceback (empty trajectory).
    The moments are the command's CPU time (its start-up takes about 0.4 s of it), which a busy
    machine does not stretch."""
    import json

    proc = _popen(tmp_path, "run", str(ROOT / "examples" / "discrete.toml"), "--duration", "50000000",
                  "--summary", "s.json", "--no-progress")  # fmt: skip
    try:
        wait_until_cpu(proc, cpu_s)
        proc.send_signal(getattr(signal_module, f"SIG{sig}"))
        _, err = proc.communicate(timeout=30)  # the promise: 2 s
    finally:
        proc.kill()
    assert proc.returncode == {"INT": 130, "TERM": 143}[sig], err
    assert "Traceback" not in err
    if "before the run started" in err or "before the command started" in err:  # the signal came that early
        return
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["status"] == "interrupted"
    assert err.strip().splitlines()[-1].startswith(f"mjconsensus: stopped by SIG{sig} at step ")


# --- (7) the API's arguments: a wrong type names the parameter and what it takes ----------------

API_CASES = {
    "load fields list": (lambda: mc.load("example1", fields=["duration"]), "load(): fields must be a mapping"),
    "load spec None": (lambda: mc.load(None), "load(): spec must be"),
    "loads None": (lambda: mc.loads(None), "loads(): text must be str"),
    "loads bytes": (lambda: mc.loads(b"x = 1"), "loads(): text must be str, the TOML text; got bytes"),
    "run progress": (lambda: mc.run(_SC(), progress="yes"), "run(): progress must be a function"),
    "run world": (lambda: mc.run(_SC(), world="x"), "run(): world must be an ArmsWorld"),
    "run on_chunk": (lambda: mc.run(_SC(), on_chunk=5), "run(): on_chunk must be a function"),
    "run duration": (lambda: mc.run(_SC(), duration="1"), "run(): duration must be a number"),
    "run engine": (lambda: mc.run(_SC(), engine=5), "run(): engine must be"),
    "run allow_unproven": (lambda: mc.run(_SC(), allow_unproven="no"), "run(): allow_unproven must be True or False"),
    "summary None": (lambda: mc.summary(None), "summary(): result must be the RunResult"),
    "write_figure None": (lambda: mc.write_figure(None, "x.png"), "write_figure(): result must be"),
    "write_summary path": (lambda: mc.write_summary(_RES(), 5), "write_summary(): path must be a path"),
    "run_sweep None": (lambda: mc.run_sweep(None, "o.parquet"), "run_sweep(): sweep must be a Sweep"),
    "run_sweep workers": (lambda: mc.run_sweep(_SWEEP(), "o.parquet", workers="2"), "run_sweep(): workers must be"),
    "run_sweep out": (lambda: mc.run_sweep(_SWEEP(), None), "run_sweep(): out must be"),
    "load_sweep None": (lambda: mc.load_sweep(None), "load_sweep(): path must be"),
}


def _SC():
    return mc.load("example2", duration=0.1)


def _RES():
    return mc.run(_SC())


def _SWEEP():
    from mjconsensus.studies.sweep import loads_sweep

    return loads_sweep(SWEEP, file="s.toml")


@pytest.mark.parametrize("case", sorted(API_CASES))
def test_api_type_errors_name_the_parameter(case, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    call, needle = API_CASES[case]
    with pytest.raises(TypeError) as info:
        call()
    assert str(info.value).startswith(needle), str(info.value)
    assert list(tmp_path.iterdir()) == []  # refused before anything was written


_ANY = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-5, 5),
    st.floats(allow_nan=True),
    st.text(max_size=4),
    st.binary(max_size=4),
    st.lists(st.integers(), max_size=2),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
)


@settings(max_examples=150, deadline=None)
@given(
    name=st.sampled_from(["engine", "duration", "dt", "allow_unproven", "progress", "controller", "integrator",
                          "on_chunk", "world"]),
    value=_ANY,
)  # fmt: skip
@pytest.mark.slow
def test_run_arguments_of_any_type_run_or_raise_one_named_error(name, value):
    sc = mc.load("example2", duration=0.05)
    try:
        mc.run(sc, **{name: value})
    except TypeError as e:
        assert str(e).startswith(f"run(): {name} must be") or "applies to the mujoco engine" in str(e), str(e)
    except ValueError as e:
        assert "\n" not in str(e) and "Traceback" not in str(e)


# --- (2) recordings: the largest accepted verifies with `rerun rrd verify`, a larger one is refused first


def _arms_file(tmp_path: Path, n: int) -> Path:
    text = (ROOT / "examples" / "sweeps" / "scenarios" / "arms_random.toml").read_text()
    path = tmp_path / f"arms{n}.toml"
    path.write_text(text.replace("count = 5", f"count = {n}", 1))
    return path


def _largest_recorded_arms() -> int:
    """The most arms whose recording the limit accepts (recorded_entities grows linearly with N)."""
    from mjconsensus.simulation.limits import MAX_RECORDED_ENTITIES, recorded_entities

    base = str(ROOT / "examples" / "sweeps" / "scenarios" / "arms_random.toml")
    e1, e2 = (recorded_entities(mc.load(base, fields={"agent.count": n})) for n in (3, 4))
    per_arm = e2 - e1
    return 3 + (MAX_RECORDED_ENTITIES - e1) // per_arm


@pytest.mark.slow
def test_the_largest_recording_accepted_verifies_and_one_arm_more_is_refused(tmp_path):
    """rerun 0.47 rejected the manifest of a 2000-arm recording (too many tables) after the run."""
    n = _largest_recorded_arms()
    # the two commands side by side
    big = _popen(tmp_path, "run", str(_arms_file(tmp_path, n + 1)), "--duration", "0.01", "--rrd", "big.rrd",
                 "--no-progress")  # fmt: skip
    ok = _popen(tmp_path, "run", str(_arms_file(tmp_path, n)), "--duration", "0.01", "--rrd", "ok.rrd",
                "--no-progress")  # fmt: skip
    try:
        big_err = big.communicate(timeout=120)[1]
        ok_err = ok.communicate(timeout=600)[1]
    finally:
        big.kill()
        ok.kill()
    assert big.returncode == 2, big_err
    _one_line(big_err, f"--rrd (big.rrd): a recording of {n + 1} agents", "record fewer agents")
    assert not (tmp_path / "big.rrd").exists()
    assert ok.returncode == 0, ok_err
    rerun = Path(sys.executable).with_name("rerun")
    verify = subprocess.run([str(rerun), "rrd", "verify", "ok.rrd"], cwd=tmp_path, capture_output=True, text=True,
                            timeout=600)  # fmt: skip
    said = verify.stdout + verify.stderr
    assert verify.returncode == 0, said
    assert "1 file verified without error" in said, said  # an empty file is "0 files verified", exit 0 too


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--connect", "rerun+http://[::1/proxy"], "--connect 'rerun+http://[::1/proxy': Invalid IPv6 URL"),
        (["--connect", "rerun+http://[zz::1]:9876/proxy"], "does not appear to be an IPv4 or IPv6 address"),
        (["--serve-web", "--grpc-bind", "192.0.2.1"], "--grpc-bind '192.0.2.1': cannot listen there"),
    ],
)
def test_live_addresses_are_named_with_their_option(tmp_path, argv, needle):
    res = _cli(tmp_path, "run", "example1", "--duration", "0.1", "--no-outputs", *argv, timeout=60)
    assert res.returncode == 2, res.stderr
    _one_line(res.stderr, needle)


def test_sweep_report_on_a_full_disk_keeps_what_it_could_write(tmp_path):
    """A file size limit (ulimit -f): the figure fails with EFBIG in one line, exit 1; the old file stays."""
    import resource

    _results_table(tmp_path / "r.parquet")
    (tmp_path / "f.png").write_bytes(b"old figure")

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))

    cmd = [sys.executable, "-m", "mjconsensus", "sweep-report", "r.parquet", "--out", "f.png", "--table", "t.md"]
    env = _env(**NO_BYTECODE)
    res = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120, preexec_fn=limit)
    assert res.returncode == 1, res.stderr
    _one_line(res.stderr, "could not write the figure to f.png", "File too large")
    assert (tmp_path / "f.png").read_bytes() == b"old figure"
    assert (tmp_path / "t.md").read_text().startswith("| x |")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.png", "r.parquet", "t.md"]  # no temporary left


@pytest.mark.parametrize(
    "only, after",
    [
        ("scaling", "N = 5 repetition"),  # while the 1000-arm world is built and run
        ("sweep", "1 worker(s):"),  # while the sweep on 2 Dask workers runs (its own stop handling kept the cases)
    ],
)
@pytest.mark.slow
def test_a_stopped_bench_stops_in_any_section_with_one_whole_line(tmp_path, only, after):
    import time

    proc = _popen(tmp_path, "bench", "--duration", "2", "--repeat", "1", "--arms", "5,1000", "--sweep-cases", "4",
                  "--sweep-duration", "2", "--only", only, "--json", "b.json")  # fmt: skip
    try:
        seen = []
        deadline = time.monotonic() + 120
        while not seen or after not in seen[-1]:  # the bench's progress lines, on stderr
            line = proc.stderr.readline()
            assert line and time.monotonic() < deadline, (seen, proc.communicate())
            seen.append(line)
        proc.send_signal(signal_module.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    # it was exit 0 after the whole bench: the sweep took the signal as its own stop request
    assert proc.returncode == 130, "".join(seen) + err
    assert "Traceback" not in err
    assert (
        err.rstrip("\n").splitlines()[-1] == "mjconsensus: stopped by SIGINT during the benchmark; nothing was written"
    )
    assert not (tmp_path / "b.json").exists()
