"""Input the command refuses before anything runs: one line on stderr, exit status 2."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from cli_checks import assert_one_line_error

from mjconsensus.cli import main
from mjconsensus.outputs.paths import check_files
from mjconsensus.scenarios import loader as config
from mjconsensus.scenarios.fields import MAX_AGENTS
from mjconsensus.studies import bench


@pytest.fixture
def no_bench(monkeypatch):
    """Fail the test if the benchmark would run."""

    def refuse(**kwargs):
        raise AssertionError("the benchmark ran")

    monkeypatch.setattr(bench, "run_bench", refuse)


def test_bench_json_directory_is_refused_before_running(tmp_path, capsys, no_bench):
    code = main(["bench", "--json", str(tmp_path), "--quiet"])
    assert_one_line_error(capsys, code, "--json", str(tmp_path), "is a directory")


def test_bench_json_under_a_regular_file_is_refused_before_running(tmp_path, capsys, no_bench):
    (tmp_path / "f").write_text("")
    code = main(["bench", "--json", str(tmp_path / "f" / "bench.json"), "--quiet"])
    assert_one_line_error(capsys, code, "cannot create the folder")


@pytest.mark.parametrize("arms", [f"{MAX_AGENTS + 1}", f"5,{2 * MAX_AGENTS}"])
def test_bench_arms_are_capped_like_run_agents(arms, capsys, no_bench):
    code = main(["bench", "--arms", arms, "--quiet"])
    assert_one_line_error(capsys, code, "--arms", f"{MAX_AGENTS}")


def test_run_bench_refuses_too_many_arms():
    with pytest.raises(ValueError, match=f"{MAX_AGENTS}"):
        bench.run_bench(arms=(MAX_AGENTS + 1,))


EXAMPLE3 = Path(__file__).parents[2] / "mjconsensus" / "scenarios" / "files" / "example3.toml"


def test_two_outputs_to_one_file_are_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code = main(["run", "example3", "--summary", "same.png", "--plot", "same.png"])
    assert_one_line_error(capsys, code, "summary", "plot", "same.png")
    assert not (tmp_path / "same.png").exists()


def test_outputs_are_compared_as_resolved_paths(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "sub").mkdir()
    (tmp_path / "link").symlink_to(tmp_path / "sub")
    code = main(
        [
            "run",
            "example3",
            "--summary",
            "sub/../out.rrd",
            "--rrd",
            str(tmp_path / "out.rrd"),
            "--plot",
            "link/p.png",
            "--no-progress",
        ]
    )
    assert_one_line_error(capsys, code, "summary", "rrd")
    code = main(["run", "example3", "--plot", "link/p.png", "--summary", "sub/p.png"])
    assert_one_line_error(capsys, code, "summary", "plot")
    assert not list(tmp_path.rglob("*.png")) and not list(tmp_path.rglob("*.rrd"))
    (tmp_path / "a.json").write_text("keep")
    (tmp_path / "b.json").hardlink_to(tmp_path / "a.json")
    code = main(["run", "example3", "--summary", "a.json", "--rrd", "b.json"])
    assert_one_line_error(capsys, code, "summary", "rrd")
    assert (tmp_path / "a.json").read_text() == "keep"


def test_an_output_over_the_scenario_file_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    victim = tmp_path / "victim.toml"
    victim.write_text(EXAMPLE3.read_text())
    before = victim.read_bytes()
    code = main(["run", "victim.toml", "--summary", str(victim)])
    assert_one_line_error(capsys, code, "summary", "scenario file")
    code = main(["run", str(victim), "--rrd", "./victim.toml"])
    assert_one_line_error(capsys, code, "rrd", "scenario file")
    assert victim.read_bytes() == before


def test_a_shipped_scenario_file_is_not_overwritten(tmp_path, capsys, monkeypatch):
    # The name example3 resolves to a copy, so that a failing test cannot overwrite the real file.
    copy = tmp_path / "example3.toml"
    copy.write_text(EXAMPLE3.read_text())
    monkeypatch.setattr(config, "shipped", lambda: {"example3": copy})
    code = main(["run", "example3", "--summary", str(copy)])
    assert_one_line_error(capsys, code, "summary", "scenario file")
    assert copy.read_text() == EXAMPLE3.read_text()


def test_outputs_table_paths_are_compared_too(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    sc = tmp_path / "sc.toml"
    sc.write_text(EXAMPLE3.read_text() + '\n[outputs]\nsummary = "out/s.json"\nrrd = "sc.toml"\n')
    code = main(["run", "sc.toml", "--rrd", "out/s.json"])
    assert_one_line_error(capsys, code, "summary", "rrd", "s.json")
    code = main(["run", "sc.toml"])  # [outputs] rrd is the scenario file itself
    assert_one_line_error(capsys, code, "rrd", "scenario file")
    assert not (tmp_path / "out" / "s.json").exists()


def _unwritable(path: str) -> bool:
    """True if even root cannot open ``path`` for writing (so the test below means something here)."""
    try:
        if os.path.exists(path):
            os.close(os.open(path, os.O_WRONLY | os.O_APPEND))
        else:
            os.close(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL))
            os.unlink(path)
    except OSError:
        return True
    return False


NEW_IN_PROC = "/proc/mjconsensus-test.json"  # /proc takes no new files, not even from root
READ_ONLY_SYS = "/sys/devices/system/cpu/online"  # sysfs honours its 0444 mode for root too


@pytest.fixture
def no_run(monkeypatch):
    from mjconsensus.simulation import runner

    def refuse(*args, **kwargs):
        raise AssertionError("the simulation ran")

    monkeypatch.setattr(runner, "run_request", refuse)  # what mc.run and the command call


@pytest.mark.skipif(not _unwritable(NEW_IN_PROC), reason="needs Linux /proc")
@pytest.mark.parametrize("flag", ["--summary", "--rrd", "--plot"])
def test_an_unwritable_new_output_is_refused_before_the_run(flag, capsys, no_run):
    path = NEW_IN_PROC if flag != "--plot" else NEW_IN_PROC.replace(".json", ".png")
    code = main(["run", "example1", "--duration", "1", flag, path])
    assert_one_line_error(capsys, code, f"cannot write the {flag[2:]} to {path}")


@pytest.mark.skipif(not _unwritable(READ_ONLY_SYS), reason=f"needs a read-only {READ_ONLY_SYS}")
def test_an_unwritable_existing_output_is_refused_before_the_run(capsys, no_run):
    code = main(["run", "example3", "--summary", READ_ONLY_SYS])
    assert_one_line_error(capsys, code, f"cannot write the summary to {READ_ONLY_SYS}")


@pytest.mark.skipif(not os.path.isfile("/proc/version"), reason="needs Linux /proc")
def test_an_existing_file_whose_folder_takes_no_new_file_is_refused_before_the_run(capsys, no_run):
    """An output replaces its file by a rename from beside it: /proc/version opens for appending,
    but /proc takes no new file, so the run is refused first, naming the folder as the reason."""
    code = main(["run", "example3", "--summary", "/proc/version"])
    assert_one_line_error(
        capsys, code, "cannot write the summary to /proc/version: cannot create a file in /proc (No such file"
    )


@pytest.mark.skipif(not _unwritable(NEW_IN_PROC), reason="needs Linux /proc")
def test_bench_json_unwritable_is_refused_before_running(capsys, no_bench):
    code = main(["bench", "--json", NEW_IN_PROC, "--quiet"])
    assert_one_line_error(capsys, code, f"cannot write the --json to {NEW_IN_PROC}")


def test_the_writability_probe_leaves_files_as_they_were(tmp_path):
    existing = tmp_path / "old.json"
    existing.write_text("previous summary")
    os.utime(existing, (1_000_000, 1_000_000))
    new = tmp_path / "sub" / "new.rrd"
    check_files([("summary", existing), ("rrd", new)])
    assert existing.read_text() == "previous summary" and existing.stat().st_mtime == 1_000_000
    assert not new.exists() and not new.parent.exists()  # checks make no folders: the writer makes them
    dangling = tmp_path / "link.json"
    dangling.symlink_to(tmp_path / "target.json")
    check_files([("summary", dangling)])
    assert not (tmp_path / "target.json").exists() and dangling.is_symlink()


def test_a_symbolic_link_loop_is_one_line(tmp_path, capsys, no_run):
    (tmp_path / "a.json").symlink_to(tmp_path / "b.json")
    (tmp_path / "b.json").symlink_to(tmp_path / "a.json")
    code = main(["run", "example3", "--summary", str(tmp_path / "a.json"), "--rrd", str(tmp_path / "r.rrd")])
    assert_one_line_error(
        capsys, code, "cannot write the summary", str(tmp_path / "a.json")
    )  # then the C library's words


@pytest.mark.parametrize("name", ["p.pdf", "p.svg", "P.PNG"])
@pytest.mark.slow
def test_plot_is_written_in_the_format_its_extension_names(name, tmp_path, capsys):
    path = tmp_path / name
    assert main(["run", "example3", "--plot", str(path)]) == 0
    head = path.read_bytes()[:200]
    expected = {".pdf": b"%PDF", ".svg": b"<svg", ".png": b"\x89PNG\r\n\x1a\n"}[path.suffix.lower()]
    assert head.startswith(expected) if expected != b"<svg" else expected in head


@pytest.mark.parametrize("name", ["p.jpg", "p", "p.pdf.bak"])
def test_plot_with_another_extension_is_refused(name, tmp_path, capsys, no_run):
    code = main(["run", "example3", "--plot", str(tmp_path / name)])
    assert_one_line_error(capsys, code, "plot", ".png, .pdf or .svg")
    assert not (tmp_path / name).exists()


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--video-fps", "1001"], "1/dt = 1000 Hz"),
        (["--video-fps", "200", "--dt", "0.01"], "1/dt = 100 Hz"),
        (["--video-fps", "0"], "positive"),
        (["--video-fps", "-5"], "positive"),
        (["--video-fps", "nan"], "positive"),
        (["--video-fps", "inf"], "positive"),
    ],
)
def test_video_fps_must_be_positive_and_at_most_the_sample_rate(argv, needle, tmp_path, capsys, no_run):
    code = main(["run", "example1", "--duration", "1", "--video", str(tmp_path / "v.mp4"), *argv])
    assert_one_line_error(capsys, code, "--video-fps", needle)
    assert not (tmp_path / "v.mp4").exists()


@pytest.mark.slow
def test_video_fps_equal_to_the_sample_rate_is_allowed(tmp_path, capsys):
    imageio = pytest.importorskip("imageio.v3")
    video = tmp_path / "v.mp4"
    assert (
        main(
            [
                "run",
                "example1",
                "--duration",
                "0.004",
                "--dt",
                "0.002",
                "--video",
                str(video),
                "--video-fps",
                "500",
                "--no-progress",
            ]
        )
        == 0
    )
    assert imageio.imread(video).shape[0] == 3  # one frame per sample: t = 0, 2, 4 ms


def test_a_video_fps_above_the_sample_rate_is_named_before_the_memory_it_would_need(tmp_path, capsys, no_run):
    code = main(["run", "example1", "--video", str(tmp_path / "v.mp4"), "--video-fps", "1001"])
    assert_one_line_error(capsys, code, "--video-fps 1001 is above the sample rate")


@pytest.mark.slow
def test_devices_and_pipes_are_outputs_as_they_are(tmp_path, capsys):
    """/dev/null twice is no collision; a FIFO is not probed (no reader yet is not an error)."""
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    got = []

    def read():
        with open(fifo, "rb") as f:
            got.append(f.read())

    import threading

    reader = threading.Thread(target=read)
    reader.start()
    code = main(["run", "example3", "--summary", str(fifo), "--rrd", "/dev/null", "--plot", "/dev/null"])
    reader.join(timeout=60)
    assert code == 0, capsys.readouterr().err
    assert b'"status": "completed"' in got[0]


def test_a_refused_run_leaves_no_new_folders(tmp_path, capsys, no_run):
    bad = tmp_path / "file"
    bad.write_text("")
    code = main(
        ["run", "example3", "--summary", str(tmp_path / "new1" / "deep" / "s.json"), "--rrd", str(bad / "r.rrd")]
    )  # a folder that cannot exist: under a regular file
    assert_one_line_error(capsys, code, "rrd")
    assert not (tmp_path / "new1").exists()


@pytest.mark.parametrize("name", ["gains_dwell", "random_schedules"])  # [grid], [random]
@pytest.mark.parametrize("command", ["run", "show", "topology"])
def test_a_sweep_file_given_for_a_scenario_says_to_use_sweep(command, name, capsys):
    path = Path(__file__).resolve().parents[2] / "examples" / "sweeps" / f"{name}.toml"
    code = main([command, str(path)])
    assert_one_line_error(capsys, code, f"{path}: this is a sweep file", "'mjconsensus sweep FILE'")
