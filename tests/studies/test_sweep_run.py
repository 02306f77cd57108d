"""Sweeps on a real Dask LocalCluster (two worker processes): the table against single runs,
a worker killed mid-sweep, --resume after a killed sweep, an error row, and the same table
from one worker and from two."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
import tomllib

import numpy as np
import pyarrow.parquet as pq
import pytest
from process_limits import default_ctrl_c, file_size_limit
from sweep_texts import BOTH_ENGINES, mujoco_cases, write_sweep

from mjconsensus.outputs.summary import summary
from mjconsensus.simulation.runner import run
from mjconsensus.studies.sweep import case_scenario, load_sweep
from mjconsensus.studies.sweep_run import METRICS, TIMING_COLUMNS, WriteFailed, dask_client, read_results, run_sweep

pytestmark = [
    pytest.mark.slow,  # a LocalCluster and sweeps on it
    pytest.mark.filterwarnings("ignore::DeprecationWarning"),  # Dask's own, on some Python versions
    pytest.mark.xdist_group("sweep_cluster"),  # one test worker: one LocalCluster (sweep_cluster) for them all
]


@pytest.fixture
def cluster(sweep_cluster):
    """The client of the session's LocalCluster of two single-threaded worker processes (tests/conftest.py)."""
    return sweep_cluster


@pytest.fixture
def own_cluster():
    """A LocalCluster of two worker processes for one test that kills workers: a nanny that fails
    to restart its worker (dask's business, seen under load) then degrades no other test's cluster."""
    with dask_client(scheduler=None, workers=2) as client:
        client.wait_for_workers(2, timeout=240)
        yield client


def _table(path) -> list[dict]:
    return read_results(path).to_pylist()


def _parts(folder) -> int:
    """Finished cases in a parts folder (not the temporary files being written there)."""
    return len([p for p in folder.glob("*.parquet") if not p.name.startswith(".")])


def _without_timing(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]


def test_both_engines_row_by_row_against_single_runs(cluster, tmp_path):
    sweep = load_sweep(write_sweep(tmp_path, BOTH_ENGINES))
    out = tmp_path / "r.parquet"
    outcome = run_sweep(sweep, out, scheduler=cluster.scheduler.address, progress=False)
    assert outcome.counts == {"completed": 24} and outcome.ran == 24 and not outcome.interrupted
    rows = _table(out)
    assert [r["case"] for r in rows] == list(range(24))
    assert not (tmp_path / "r.parquet.parts").exists()  # merged into the table and removed
    assert pq.read_schema(out).field("agent.count").type == "int64"
    doc = tomllib.loads(sweep.base_text)
    for case, row in zip(sweep.cases, rows):
        assert row["case_id"] == case.case_id
        for axis, value in case.values.items():
            assert row[axis] == value
        assert row["seed_initial"] == case.values["initial.seed"] and row["seed_graphs"] == [5]
        res = run(case_scenario(doc, sweep.base_label, case.fields, allow_unproven=False), engine=case.engine)
        s = summary(res)
        assert row["engine"] == res.engine == case.values["engine"]
        assert row["status"] == s["status"] and row["steps"] == s["steps"]
        for name in METRICS:
            # The same formulas on the same numbers: equal, not close (the world a worker reuses is
            # the one a fresh build compiles; tests/simulation/test_arms_world.py).
            assert row[name] == s.get(name), (case.index, name)
        assert row["agreed"] == (s["time_to_agreement_s"] is not None)
        assert row["wall_time_s"] >= row["sim_time_s"] > 0
        if case.engine == "mujoco":  # the reference does not step: no stepping time
            assert row["sim_time_s"] >= row["step_time_s"] > 0
        else:
            assert row["step_time_s"] is None
        assert row["worker"].startswith("tcp://")
    assert len({r["worker"] for r in rows}) == 2  # both workers took cases


def test_a_raising_case_is_an_error_row_and_the_sweep_goes_on(cluster, tmp_path):
    # 1e5 s at 1 ms is 1e8 samples of trajectory, far beyond this machine's memory: the worker
    # refuses it (simulation.memory) by raising, and the other case runs.
    text = 'base = "arms.toml"\n[set]\nengine = "mujoco"\n[grid]\nduration = [0.5, 100000.0]\n'
    out = tmp_path / "r.parquet"
    outcome = run_sweep(
        load_sweep(write_sweep(tmp_path, text)), out, scheduler=cluster.scheduler.address, progress=False
    )
    ok, bad = _table(out)
    assert outcome.counts == {"completed": 1, "error": 1}
    assert ok["status"] == "completed" and bad["duration"] == 100000.0
    assert bad["status"] == "error" and bad["message"].startswith("LimitExceeded: this run needs about")
    assert "\n" not in bad["message"] and bad["time_reached"] is None and bad["agreed"] is None


def _holder(client, key: str | None = None, *, timeout: float = 120.0) -> tuple[int, str, set[str]]:
    """A worker that holds a case (``key``, or any) now: its pid, its address and the cases it holds."""
    deadline = time.monotonic() + timeout
    while True:
        pids = client.run(os.getpid, on_error="ignore")  # a worker just killed does not answer
        held = {w: set(keys) for w, keys in client.processing().items() if keys and (key is None or key in keys)}
        if held and all(w in pids for w in held):
            address, keys = next(iter(held.items()))
            return pids[address], address, keys
        assert time.monotonic() < deadline, f"no worker held {key or 'a case'} for {timeout} s"
        time.sleep(0.02)


def _key(row: dict) -> str:
    """The Dask key the sweep gave the case of ``row``."""
    return f"case-{row['case']:07d}-{row['case_id']}"


def test_a_worker_killed_mid_sweep_loses_no_case(own_cluster, tmp_path):
    cluster = own_cluster
    sweep = load_sweep(write_sweep(tmp_path, mujoco_cases(8, 20.0)))  # about 0.4 s a case
    out = tmp_path / "r.parquet"
    result = {}
    thread = threading.Thread(
        target=lambda: result.update(o=run_sweep(sweep, out, scheduler=cluster.scheduler.address, progress=False))
    )
    thread.start()
    parts = tmp_path / "r.parquet.parts"
    deadline = time.monotonic() + 240
    while _parts(parts) < 2:
        assert time.monotonic() < deadline, "two cases did not finish in 240 s"
        time.sleep(0.02)
    victim, address, held = _holder(cluster)
    os.kill(victim, signal.SIGKILL)
    thread.join(timeout=240)
    assert not thread.is_alive()
    rows = _table(out)
    assert [r["case"] for r in rows] == list(range(8))  # every case, once
    assert len({r["case_id"] for r in rows}) == 8
    assert {r["status"] for r in rows} == {"completed"}
    assert result["o"].counts == {"completed": 8}
    # A case the victim held when it was killed was run again, to the end, on another worker (the
    # case it was running, or if that one had just finished, the next one it had been given).
    rerun = [r for r in rows if _key(r) in held and r["worker"] != address]
    assert rerun, (held, address, [(r["case"], r["worker"]) for r in rows])


def test_a_case_that_keeps_killing_its_worker_becomes_an_error_row(own_cluster, tmp_path):
    cluster = own_cluster
    from mjconsensus.studies.sweep_run import ALLOWED_FAILURES

    # Case 0 runs for many seconds; every worker that holds it is killed, until the scheduler gives
    # it up. Case 1 is quick and completes.
    text = 'base = "arms.toml"\n[set]\nengine = "mujoco"\n[grid]\nduration = [2000.0, 0.5]\n'
    sweep = load_sweep(write_sweep(tmp_path, text))
    out = tmp_path / "r.parquet"
    result = {}
    thread = threading.Thread(
        target=lambda: result.update(o=run_sweep(sweep, out, scheduler=cluster.scheduler.address, progress=False))
    )
    thread.start()
    key = f"case-0000000-{sweep.cases[0].case_id}"
    victims = []
    for _ in range(ALLOWED_FAILURES + 1):
        pid, address, _ = _holder(cluster, key)
        os.kill(pid, signal.SIGKILL)
        victims.append(pid)
        while address in cluster.scheduler_info()["workers"]:  # until the scheduler has seen it go
            time.sleep(0.02)
    thread.join(timeout=240)
    assert not thread.is_alive()
    bad, ok = _table(out)
    assert ok["status"] == "completed"
    assert bad["status"] == "error" and bad["message"] == (
        f"KilledWorker: the worker process running this case died {ALLOWED_FAILURES + 1} times (killed, or out of memory)"
    )
    assert result["o"].counts == {"completed": 1, "error": 1} and len(set(victims)) == ALLOWED_FAILURES + 1


def test_resume_after_a_killed_sweep_runs_only_what_is_missing(cluster, tmp_path):
    path = write_sweep(tmp_path, mujoco_cases(10, 10.0))
    out = tmp_path / "r.parquet"
    argv = [sys.executable, "-m", "mjconsensus", "sweep", str(path), "--out", str(out), "--no-progress"]
    argv += ["--scheduler", cluster.scheduler.address]
    proc = subprocess.Popen(argv, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    parts = tmp_path / "r.parquet.parts"
    deadline = time.monotonic() + 240
    while _parts(parts) < 3 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGKILL)  # the command and anything it started
    proc.wait()
    before = {r["case_id"]: r for r in _table(out)}  # what the killed sweep kept
    assert 3 <= len(before) < 10, len(before)
    sweep = load_sweep(path)
    outcome = run_sweep(sweep, out, scheduler=cluster.scheduler.address, resume=True, progress=False)
    assert outcome.done_before == len(before) and outcome.ran == 10 - len(before)
    rows = _table(out)
    assert [r["case_id"] for r in rows] == [c.case_id for c in sweep.cases]
    for r in rows:
        if r["case_id"] in before:  # not run again: the very row the killed sweep wrote
            assert r == before[r["case_id"]]
    assert not parts.exists()


def test_one_worker_and_two_give_the_same_table(cluster, tmp_path):
    # Masses and counts vary, so each worker rewrites its worlds in an order that depends on
    # how the cases fall to it.
    text = BOTH_ENGINES.replace('engine = ["reference", "mujoco"]', 'engine = ["mujoco"]')
    sweep = load_sweep(write_sweep(tmp_path, text))
    two = run_sweep(sweep, tmp_path / "two.parquet", scheduler=cluster.scheduler.address, progress=False)
    one = run_sweep(sweep, tmp_path / "one.parquet", workers=1, progress=False)
    assert two.workers == 2 and one.workers == 1
    a, b = _table(tmp_path / "one.parquet"), _table(tmp_path / "two.parquet")
    assert _without_timing(a) == _without_timing(b)
    assert len({r["worker"] for r in a}) == 1 and len({r["worker"] for r in b}) == 2
    np.testing.assert_array_equal([r["spread_q_link"] for r in a], [r["spread_q_link"] for r in b])


REPORTED = """\
base = "arms.toml"
[set]
engine = "reference"
"agent.count" = 4
[grid]
duration = [1.0, 60.0]
"schedule.dwell" = [0.05, 0.1]
[random]
count = 2
seed = 1
"initial.seed" = { integers = [0, 100] }
"""


def test_the_command_and_its_report(cluster, tmp_path, capsys):
    from cli_checks import assert_one_line_error

    from mjconsensus.cli import main

    path, out = write_sweep(tmp_path, REPORTED), tmp_path / "r.parquet"
    argv = ["sweep", str(path), "--out", str(out), "--scheduler", cluster.scheduler.address, "--no-progress"]
    assert main(argv) == 0
    stdout = capsys.readouterr().out
    assert f"{out}: 8 of 8 cases (8 completed); 8 run now in" in stdout
    assert main(argv) == 2 and "exists: pass --resume" in capsys.readouterr().err
    rows = _table(out)
    # 1 s is too short to agree, 60 s is not (about 35 s for four arms here)
    assert [r["agreed"] for r in rows if r["duration"] == 1.0] == [False] * 4
    assert [r["agreed"] for r in rows if r["duration"] == 60.0] == [True] * 4
    fig, table = tmp_path / "heat.png", tmp_path / "table.md"
    report = [
        "sweep-report",
        str(out),
        "--x",
        "duration",
        "--y",
        "schedule.dwell",
        "--out",
        str(fig),
        "--table",
        str(table),
    ]
    assert main(report) == 0
    text = capsys.readouterr().out
    assert "| 1 | 4 | 0 | 0.00 | " in text and "| 60 | 4 | 4 | 1.00 | " in text
    median = np.median([r["time_to_agreement_s"] for r in rows if r["schedule.dwell"] == 0.1 and r["agreed"]])
    assert f"| 0.1 | 4 | 2 | 0.50 | {median:.4g} |" in text
    assert table.read_text() in text and fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # An output that cannot be written is one line; the other is written all the same (the
    # command itself, as a user runs it: its own stdout and stderr).
    for full, other in (("--table", "--out"), ("--out", "--table")):
        again = tmp_path / ("again.png" if other == "--out" else "again.md")
        argv = [sys.executable, "-m", "mjconsensus", "sweep-report", str(out), full, "/dev/full", other, str(again)]
        proc = subprocess.run(argv, capture_output=True, text=True, timeout=60)
        what = "table" if full == "--table" else "figure"
        assert proc.returncode == 1 and proc.stderr == (
            f"mjconsensus: error: could not write the {what} to /dev/full: No space left on device\n"
        )
        assert again.stat().st_size > 0
    lines = tmp_path / "lines.svg"
    assert (
        main(["sweep-report", str(out), "--kind", "lines", "--metric", "spread_q_link", "--log", "--out", str(lines)])
        == 0
    )
    assert lines.read_text().lstrip().startswith("<?xml")
    capsys.readouterr()
    for bad, needle in (
        (["--x", "agent.mass"], "--x 'agent.mass': expected one of duration, schedule.dwell, initial.seed"),
        (["--metric", "message"], "--metric 'message': expected one of"),
        (["--kind", "heatmap"], "--kind heatmap: expected --y"),
        (["--out", str(tmp_path / "f.gif")], "expected a file name ending in .png, .pdf or .svg"),
    ):
        assert_one_line_error(capsys, main(["sweep-report", str(out), *bad]), needle)
    assert_one_line_error(capsys, main(["sweep-report", str(tmp_path / "none.parquet")]), "no such results file")


@pytest.mark.parametrize("signum, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_stopped_sweep_keeps_every_finished_case(cluster, tmp_path, signum, status):
    path = write_sweep(tmp_path, mujoco_cases(10, 10.0))
    out = tmp_path / "r.parquet"
    argv = [sys.executable, "-m", "mjconsensus", "sweep", str(path), "--out", str(out), "--no-progress"]
    argv += ["--scheduler", cluster.scheduler.address]
    proc = subprocess.Popen(argv, preexec_fn=default_ctrl_c, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    parts = tmp_path / "r.parquet.parts"
    deadline = time.monotonic() + 240
    while _parts(parts) < 2 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.01)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == status, err
    assert f"stopped by {signal.Signals(signum).name}; every finished case is in {out}: run again with --resume" in err
    assert "Traceback" not in err
    rows = pq.read_table(out).to_pylist()  # merged into the table, which is whole
    assert 2 <= len(rows) < 10 and not parts.exists()
    assert {r["status"] for r in rows} == {"completed"}


def test_a_part_file_that_cannot_be_written_stops_the_sweep_in_one_line(cluster, tmp_path):
    sweep = load_sweep(write_sweep(tmp_path, mujoco_cases(2, 1.0)))
    out = tmp_path / "r.parquet"
    with file_size_limit(0), pytest.raises(WriteFailed) as e:  # the workers are not limited: the cases run
        run_sweep(sweep, out, scheduler=cluster.scheduler.address, progress=False)
    message = str(e.value)
    assert message.startswith("could not write ") and message.endswith(": File too large; no case had finished")
    assert "r.parquet.parts/0000000" in message and "Dask" not in message
    assert sorted(p.name for p in tmp_path.iterdir()) == ["arms.toml", "sweep.toml"]  # nothing left


def test_a_table_that_cannot_be_written_keeps_the_finished_cases_in_the_parts(cluster, tmp_path, capsys):
    from mjconsensus.cli import main

    path, out = write_sweep(tmp_path, mujoco_cases(6, 1.0)), tmp_path / "r.parquet"
    parts = tmp_path / "r.parquet.parts"

    def block_the_table() -> None:  # a folder where the table goes: putting the table there fails
        deadline = time.monotonic() + 240
        while not _parts(parts) and time.monotonic() < deadline:
            time.sleep(0.005)
        out.mkdir()

    blocker = threading.Thread(target=block_the_table)
    blocker.start()
    argv = ["sweep", str(path), "--out", str(out), "--scheduler", cluster.scheduler.address, "--no-progress"]
    code = main(argv)
    blocker.join()
    err = capsys.readouterr().err.splitlines()
    assert code == 1 and err[-1] == (
        f"mjconsensus: error: could not write {out}: Is a directory; the 6 finished cases are in {parts}: "
        "run again with --resume"
    ), err
    assert _parts(parts) == 6 and not (parts / ".lock").exists()
    out.rmdir()
    assert main([*argv, "--resume"]) == 0
    assert "6 of 6 cases (6 completed); 0 run now" in capsys.readouterr().out
    assert [r["case"] for r in _table(out)] == list(range(6)) and not parts.exists()


def test_a_local_cluster_that_does_not_start_is_one_line(tmp_path, capsys):
    import dask

    from mjconsensus.cli import main

    path, out = write_sweep(tmp_path, mujoco_cases(2, 1.0)), tmp_path / "r.parquet"
    # Every worker process imports this module first: it does not exist, so no worker starts.
    with dask.config.set({"distributed.worker.preload": ["mjconsensus_no_such_module"]}):
        code = main(["sweep", str(path), "--out", str(out), "--workers", "1", "--no-progress"])
    err = capsys.readouterr().err.splitlines()
    assert code == 1 and err[-1] == (
        "mjconsensus: error: the local Dask cluster did not start (Nanny failed to start.); no case had finished"
    ), err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["arms.toml", "sweep.toml"]


def test_without_out_the_table_is_named_after_the_sweep_in_the_current_folder(cluster, tmp_path, capsys, monkeypatch):
    from mjconsensus.cli import main

    (tmp_path / "in").mkdir()
    path = write_sweep(tmp_path / "in", mujoco_cases(2, 0.2), name="dwells.toml")
    monkeypatch.chdir(tmp_path)
    assert main(["sweep", str(path), "--scheduler", cluster.scheduler.address, "--no-progress"]) == 0
    out, err = capsys.readouterr()
    assert f"results into {tmp_path / 'dwells.parquet'} (no --out given)" in err
    assert out.startswith("dwells.parquet: 2 of 2 cases")
    assert [r["case"] for r in _table(tmp_path / "dwells.parquet")] == [0, 1]
