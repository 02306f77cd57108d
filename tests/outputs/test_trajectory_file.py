"""Trajectories out: `run --trajectory` / `mc.write_trajectory` as Parquet, .npz and CSV, read back.

Each file is read with the reader a user would take (pyarrow, numpy, the csv module) and compared
with the run's trajectory: equal, not close, since float64 goes to Parquet and .npz as it is and
to CSV in the shortest form that reads back to the same float64.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from cli_checks import assert_one_line_error

import mjconsensus as mc
from mjconsensus.cli import main
from mjconsensus.outputs.registry import OUTPUT_NAMES, OUTPUTS
from mjconsensus.scenarios.fields import OUTPUT_KEYS

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
ROBOT_UNITS = {
    "time": "s",
    "q_link": "rad",
    "dq_link": "rad/s",
    "q_rotor": "rad",
    "dq_rotor": "rad/s",
    "torque": "N m",
    "x1": "rad",
    "x4": "rad/s^3",
}


def _read(path: Path) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """The columns of a trajectory file and their units, as a user reads them."""
    if path.suffix == ".parquet":
        table = pq.read_table(path)
        units = {f.name: (f.metadata or {}).get(b"unit", b"").decode() for f in table.schema}
        assert json.loads(table.schema.metadata[b"units"]) == units
        return {name: table.column(name).to_numpy() for name in table.column_names}, units
    if path.suffix == ".npz":
        with np.load(path) as f:
            names = [str(n) for n in f["columns"]]
            return {n: f[n] for n in names}, dict(zip(names, (str(u) for u in f["units"])))
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], np.array(rows[1:])
    cols, units = {}, {}
    for j, label in enumerate(header):
        name, _, unit = label.partition(" [")
        units[name] = unit.rstrip("]")
        kind = int if name in ("arm", "agent", "sigma", "step") else float
        cols[name] = np.array([kind(v) for v in body[:, j]])
    if "step" in units:
        units["step"] = "step"  # the header says "step" once, name and unit alike
    return cols, units


def _expected(res) -> dict[str, np.ndarray]:
    """The table the trajectory should give, row t * N + i = sample t of agent i + 1."""
    tr = res.trajectory
    T, N = tr.inputs.shape
    per_sample = lambda v: np.repeat(np.asarray(v), N)
    out = {"step" if tr.discrete else "time": per_sample(tr.times), "sigma": per_sample(tr.graph_index + 1)}
    out["arm" if tr.joints is not None else "agent"] = np.tile(np.arange(1, N + 1), T)
    if tr.joints is not None:
        for j, name in enumerate(("q_link", "dq_link", "q_rotor", "dq_rotor")):
            out[name] = tr.joints[:, :, j].ravel()
        out["torque"] = tr.torques.ravel()
    out["u"] = tr.inputs.ravel()
    for j in range(tr.states.shape[2]):
        out[f"x{j + 1}"] = tr.states[:, :, j].ravel()
        if tr.estimates is not None:
            out[f"{'z' if tr.discrete else 's'}{j + 1}"] = tr.estimates[:, :, j].ravel()
    return out


def _assert_round_trip(res, path: Path) -> dict[str, str]:
    cols, units = _read(path)
    expected = _expected(res)
    assert set(expected) <= set(cols), set(expected) - set(cols)
    for name, want in expected.items():
        np.testing.assert_array_equal(cols[name], want, err_msg=f"{path.suffix}: {name}")
    return units


@pytest.fixture(scope="module")
def arms_run():
    return mc.run("example1", duration=0.05)  # MuJoCo, 50 steps of 5 arms


@pytest.mark.parametrize("suffix", [".parquet", ".npz", ".csv"])
def test_a_mujoco_run_round_trips_with_units(arms_run, tmp_path, suffix):
    path = mc.write_trajectory(arms_run, tmp_path / "sub" / f"t{suffix}")
    units = _assert_round_trip(arms_run, path)
    assert {k: units[k] for k in ROBOT_UNITS} == ROBOT_UNITS
    assert len(_read(path)[0]["time"]) == 51 * 5


def test_the_observer_estimate_is_written_where_observers_run(tmp_path):
    res = mc.run(EXAMPLES / "robots" / "output_feedback.toml", duration=0.02)
    assert res.trajectory.estimates is not None
    units = _assert_round_trip(res, mc.write_trajectory(res, tmp_path / "t.parquet"))
    assert units["s1"] == "rad" and units["s4"] == "rad/s^3"


@pytest.mark.parametrize(
    ("name", "kind", "extra"),
    [("chain_state_feedback", "chain", set()), ("lti_agents", "lti", {"s1"}), ("discrete", "discrete", {"z1"})],
)
def test_chains_lti_and_discrete_agents_have_their_states(tmp_path, name, kind, extra):
    res = mc.run(EXAMPLES / f"{name}.toml", duration=3)
    assert res.scenario.kind == kind
    for suffix in (".csv", ".npz"):
        cols, _ = _read(mc.write_trajectory(res, tmp_path / f"t{suffix}"))
        assert extra <= set(cols) and "q_link" not in cols and "arm" not in cols
        _assert_round_trip(res, tmp_path / f"t{suffix}")


def test_a_bad_extension_is_refused_before_anything_is_written(tmp_path, capsys):
    code = main(["run", "example3", "--trajectory", str(tmp_path / "t.txt"), "--summary", str(tmp_path / "s.json")])
    assert_one_line_error(capsys, code, "--trajectory", "expected a file name ending in .parquet, .npz, .csv")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ValueError, match="ending in .parquet, .npz, .csv, got 't.json'"):
        mc.write_trajectory(mc.run("example3", duration=2), tmp_path / "t.json")


def test_run_writes_the_trajectory_from_the_option_and_from_the_file(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "example3", "--duration", "5", "--trajectory", "opt.csv"]) == 0
    assert "trajectory written to opt.csv" in capsys.readouterr().out
    res = mc.run("example3", duration=5)
    _assert_round_trip(res, tmp_path / "opt.csv")
    text = mc.dumps(mc.load("example3", duration=5)) + '\n[outputs]\ntrajectory = "out/t.parquet"\n'
    (tmp_path / "d.toml").write_text(text)
    assert main(["run", "d.toml"]) == 0
    _assert_round_trip(res, tmp_path / "out" / "t.parquet")
    assert main(["run", "d.toml", "--no-trajectory", "--summary", "s.json"]) == 0
    assert (tmp_path / "s.json").exists()
    (tmp_path / "out" / "t.parquet").unlink()
    assert main(["run", "d.toml", "--no-trajectory"]) == 0 and not (tmp_path / "out" / "t.parquet").exists()


def test_the_scenario_files_outputs_are_the_registry():
    """One list of outputs: the file's [outputs] keys, the options and the order of writing."""
    assert OUTPUT_KEYS == OUTPUT_NAMES
    assert OUTPUT_NAMES[0] == "summary"  # first: it must survive anything that follows
    parser_help = _run_help()
    for o in OUTPUTS:
        assert f"{o.flag} PATH" in parser_help and f"--no-{o.name}" in parser_help


def _run_help() -> str:
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.suppress(SystemExit):
        main(["run", "--help"])
    return out.getvalue()


def test_a_write_that_fails_leaves_the_file_as_it_was(arms_run, tmp_path, monkeypatch):
    from mjconsensus.outputs import trajectory_file

    path = tmp_path / "t.csv"
    path.write_text("an earlier trajectory\n")
    real = trajectory_file._blocks

    def fail_after_one(cols):
        blocks = real(cols)
        yield next(blocks)
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(trajectory_file, "ROWS_PER_BLOCK", 10)  # several blocks, the second fails
    monkeypatch.setattr(trajectory_file, "_blocks", fail_after_one)
    with pytest.raises(OSError, match="No space left"):
        mc.write_trajectory(arms_run, path)
    assert path.read_text() == "an earlier trajectory\n" and [p.name for p in tmp_path.iterdir()] == ["t.csv"]


def test_an_npz_trajectory_counts_in_the_memory_check(monkeypatch):
    from mjconsensus.outputs.registry import OutputPlan
    from mjconsensus.simulation import memory
    from mjconsensus.simulation.request import make_request

    sc = mc.load("example3", duration=2_000_000)  # 2e6 steps of 4 agents: 8e6 rows of 14 columns
    plan = OutputPlan(files={"trajectory": Path("t.npz")})
    need = plan.memory(make_request(sc))["trajectory table"]
    assert need == 2_000_001 * 4 * (12 + 2 * 4) * 8  # rows x the columns counted at most x 8 bytes
    assert OutputPlan(files={"trajectory": Path("t.parquet")}).memory(make_request(sc))["trajectory table"] < need / 50
    monkeypatch.setattr(memory, "physical_memory", lambda: need)  # the run fits, the table too, not both
    monkeypatch.setattr(memory.sysmem, "process_limit", lambda: None)
    make_request(sc, outputs=OutputPlan(files={"trajectory": Path("t.csv")}))
    with pytest.raises(ValueError, match=r"of the trajectory's table .*write the trajectory as .parquet or .csv"):
        make_request(sc, outputs=plan)
