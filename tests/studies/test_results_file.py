"""The results table on disk: rows kept as they come (a part file each), merged atomically into
one file, a killed writer's rows recovered, and the refusals that keep two sweeps apart."""

from __future__ import annotations

import re

import pyarrow.parquet as pq
import pytest
from process_limits import file_size_limit
from sweep_texts import write_sweep

from mjconsensus.studies.sweep import load_sweep
from mjconsensus.studies.sweep_run import (
    METADATA_KEY,
    ResultsFile,
    WriteFailed,
    case_task,
    read_results,
    result_schema,
    run_case,
    run_sweep,
    table_row,
)

REFERENCE = 'base = "arms.toml"\n[set]\nengine = "reference"\n[grid]\n"agent.count" = [3, 4, 5]\n'


@pytest.fixture
def sweep(tmp_path):
    return load_sweep(write_sweep(tmp_path, REFERENCE))


def _rows(sweep):
    """Real results of the cases, run here in the test process (no cluster)."""
    schema = result_schema(sweep)
    return schema, [table_row(schema, c, run_case(case_task(sweep, c))) for c in sweep.cases]


def _written(out, schema, rows) -> None:
    """A finished table of ``rows``."""
    rf = ResultsFile(out, schema, resume=False)
    for row in rows:
        rf.add(row)
    rf.compact()
    rf.close(remove_parts=True)


@pytest.mark.slow
def test_a_killed_writer_keeps_every_added_row_and_resume_merges_them(sweep, tmp_path):
    out = tmp_path / "r.parquet"
    schema, rows = _rows(sweep)
    first = ResultsFile(out, schema, resume=False)
    for row in rows[:2]:
        first.add(row)
    first._lock.close()  # killed before any merge: no table yet, the rows are in the parts
    assert not out.exists()
    assert [r["case"] for r in read_results(out).to_pylist()] == [0, 1]
    again = ResultsFile(out, schema, resume=True)
    assert set(again.rows) == {rows[0]["case_id"], rows[1]["case_id"]}
    again.add(rows[2])
    again.compact()
    again.close(remove_parts=True)
    table = pq.read_table(out)
    assert table.to_pylist() == rows
    assert not (tmp_path / "r.parquet.parts").exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no temporary file left
    assert table.schema.metadata[METADATA_KEY]  # the sweep's axes and file, for sweep-report


def test_merging_keeps_one_row_per_case(sweep, tmp_path):
    out = tmp_path / "r.parquet"
    schema, rows = _rows(sweep)
    rf = ResultsFile(out, schema, resume=False)
    for row in rows:
        rf.add(row)
    rf.compact()  # merged, then a crash before the parts folder is removed: parts again, same rows
    for row in rows[:2]:
        rf.add(row)
    rf._lock.close()
    assert read_results(out).to_pylist() == rows


def test_a_second_writer_is_refused_while_the_first_holds_the_table(sweep, tmp_path):
    out = tmp_path / "r.parquet"
    schema = result_schema(sweep)
    first = ResultsFile(out, schema, resume=False)
    with pytest.raises(ValueError, match=r"another sweep is writing .*r\.parquet"):
        ResultsFile(out, schema, resume=True)
    first.close(remove_parts=True)


def test_an_existing_table_needs_resume(sweep, tmp_path):
    out = tmp_path / "r.parquet"
    out.write_bytes(b"")
    with pytest.raises(ValueError, match=r"r\.parquet exists: pass --resume to run only the cases not in it"):
        run_sweep(sweep, out, progress=False)


def test_resume_refuses_the_table_of_another_sweep(sweep, tmp_path):
    out = tmp_path / "r.parquet"
    schema, rows = _rows(sweep)
    _written(out, schema, rows)
    other = load_sweep(write_sweep(tmp_path, REFERENCE.replace("[3, 4, 5]", "[3, 6]"), name="other.toml"))
    with pytest.raises(ValueError, match=r"--resume: .*r\.parquet has 2 cases that are not in this sweep"):
        run_sweep(other, out, resume=True, progress=False)
    columns = load_sweep(
        write_sweep(
            tmp_path,
            REFERENCE.replace('"agent.count"', '"agent.mass"').replace("[3, 4, 5]", "[1.0, 1.2]"),
            name="c.toml",
        )
    )
    with pytest.raises(ValueError, match="has other columns than this sweep makes"):
        run_sweep(columns, out, resume=True, progress=False)
    assert pq.read_table(out).to_pylist() == rows  # refused: nothing changed
    assert not (tmp_path / "r.parquet.parts").exists()  # and no parts folder (or lock) left behind


def test_a_part_file_that_cannot_be_written_is_one_line_and_its_row_is_not_kept(sweep, tmp_path):
    out = tmp_path / "r.parquet"
    schema, rows = _rows(sweep)
    rf = ResultsFile(out, schema, resume=False)
    rf.add(rows[0])
    with file_size_limit(0), pytest.raises(WriteFailed) as e:
        rf.add(rows[1])
    assert re.fullmatch(r"could not write .*/r\.parquet\.parts/00000001-\w+\.parquet: File too large", str(e.value))
    assert list(rf.rows) == [rows[0]["case_id"]]  # the row whose file is not on disk is not counted as done
    assert sorted(p.name for p in rf.parts.iterdir()) == [".lock", f"00000000-{rows[0]['case_id']}.parquet"]
    rf.close(remove_parts=False)
    assert read_results(out).to_pylist() == rows[:1]  # from the parts folder


def test_a_table_that_cannot_be_written_leaves_it_and_the_parts_as_they_were(sweep, tmp_path):
    out = tmp_path / "r.parquet"
    schema, rows = _rows(sweep)
    _written(out, schema, rows[:1])
    rf = ResultsFile(out, schema, resume=True)
    rf.add(rows[1])
    with file_size_limit(out.stat().st_size), pytest.raises(WriteFailed, match=r"could not write .*r\.parquet: File"):
        rf.compact()  # two rows do not fit where one did
    rf.close(remove_parts=False)
    assert pq.read_table(out).to_pylist() == rows[:1]
    assert read_results(out).to_pylist() == rows[:2]  # the table and the part not merged into it


@pytest.mark.slow
def test_a_finished_sweep_resumed_runs_nothing(sweep, tmp_path):
    out = tmp_path / "r.parquet"
    schema, rows = _rows(sweep)
    _written(out, schema, rows)
    outcome = run_sweep(sweep, out, resume=True, progress=False)  # no cluster is started for no case
    assert outcome.ran == 0 and outcome.done_before == 3 and outcome.workers == 0
    assert pq.read_table(out).to_pylist() == rows


def test_what_a_killed_writer_left_half_written_is_cleared_when_the_sweep_completes(sweep, tmp_path):
    out = tmp_path / "r.parquet"
    schema, rows = _rows(sweep)
    first = ResultsFile(out, schema, resume=False)
    first.add(rows[0])
    first._lock.close()  # killed while writing a part and the table: their temporary files stay
    half_part = tmp_path / "r.parquet.parts" / ".00000001-x.parquet.k3j2.tmp.parquet"
    half_table = tmp_path / ".r.parquet.9f8e.tmp.parquet"
    half_part.write_bytes(b"PAR1")
    half_table.write_bytes(b"PAR1")
    assert read_results(out).to_pylist() == rows[:1]  # a half-written file is not a part
    again = ResultsFile(out, schema, resume=True)
    for row in rows[1:]:
        again.add(row)
    again.compact()
    again.close(remove_parts=True)
    assert pq.read_table(out).to_pylist() == rows
    assert sorted(p.name for p in tmp_path.iterdir()) == ["arms.toml", "r.parquet", "sweep.toml"]


def test_a_sweep_that_locks_just_as_another_finishes_holds_the_lock_at_the_path(sweep, tmp_path, monkeypatch):
    """B opens the lock file, A finishes (removing that file and the folder), then B locks: B must
    hold the lock of the file now at the path (else a third sweep could lock a new one beside it)."""
    import fcntl
    import os

    from mjconsensus.studies import sweep_run

    schema, out = result_schema(sweep), tmp_path / "r.parquet"
    a = ResultsFile(out, schema, resume=False)
    real_flock, calls = fcntl.flock, []

    def flock_after_a_finishes(f, op):
        calls.append(op)
        if len(calls) == 1:
            a.close(remove_parts=True)
        return real_flock(f, op)

    monkeypatch.setattr(sweep_run.fcntl, "flock", flock_after_a_finishes)
    b = ResultsFile(out, schema, resume=False)
    monkeypatch.setattr(sweep_run.fcntl, "flock", real_flock)
    held, now = os.fstat(b._lock.fileno()), os.stat(b.parts / ".lock")
    assert len(calls) == 2 and (held.st_dev, held.st_ino) == (now.st_dev, now.st_ino)
    with pytest.raises(ValueError, match="another sweep is writing"):
        ResultsFile(out, schema, resume=True)  # a third one is refused
    b.close(remove_parts=True)
    assert not b.parts.exists()
