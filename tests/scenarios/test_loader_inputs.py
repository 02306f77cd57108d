"""Scenario input that reaches the operating system or the parser before the field checks do:
pipes and devices, huge or deeply nested files, encodings, and files whose graphs would not fit."""

from __future__ import annotations

import math
import os
import threading
import time
import tracemalloc

import pytest
from scenario_texts import CHAIN

from mjconsensus._util.sysmem import memory_limit
from mjconsensus.scenarios import loader, sections
from mjconsensus.scenarios.fields import MAX_AGENTS, ScenarioError

WAIT = 0.5  # MJCONSENSUS_STREAM_WAIT for these tests: how long a pipe is waited for [s]


@pytest.fixture
def short_wait(monkeypatch):
    monkeypatch.setenv("MJCONSENSUS_STREAM_WAIT", str(WAIT))


def _one_line(e: pytest.ExceptionInfo) -> str:
    text = str(e.value)
    assert "\n" not in text
    return text


def test_a_pipe_nobody_writes_is_refused_within_the_wait(tmp_path, short_wait):
    fifo = tmp_path / "scenario.toml"
    os.mkfifo(fifo)
    start = time.monotonic()
    with pytest.raises(ScenarioError) as e:
        loader.load_file(fifo)
    assert time.monotonic() - start >= WAIT  # waited; the message says for how long (not the default 10 s)
    assert "found a pipe or device that sent no complete text within 0.5 s" in _one_line(e)


def test_a_pipe_with_a_writer_is_read_to_its_end(tmp_path, short_wait):
    fifo = tmp_path / "scenario.toml"
    os.mkfifo(fifo)

    def write_slowly():
        with open(fifo, "w") as f:  # blocks until the loader opens it for reading
            half = len(CHAIN) // 2
            f.write(CHAIN[:half])
            f.flush()
            time.sleep(0.1)
            f.write(CHAIN[half:])

    writer = threading.Thread(target=write_slowly)
    writer.start()
    sc = loader.load_file(fifo)
    writer.join()
    assert sc.name == "chain-test" and sc.n_agents == 3


def test_an_endless_device_is_refused_at_the_size_bound():
    with pytest.raises(ScenarioError) as e:
        loader.load_file("/dev/zero")
    assert f"at most {loader.MAX_FILE_BYTES // 2**20} MiB" in _one_line(e)


def test_a_huge_regular_file_is_refused_by_its_size_without_reading_it(tmp_path):
    path = tmp_path / "big.toml"
    with open(path, "wb") as f:
        f.truncate(loader.MAX_FILE_BYTES + 1)  # sparse: no data on disk
    tracemalloc.start()
    with pytest.raises(ScenarioError, match="at most 32 MiB"):
        loader.load_file(path)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 2**20


@pytest.mark.parametrize(
    "text",
    [
        "x = " + "[" * 5000 + "]" * 5000,
        "x = " + "{a = " * 3000 + "1" + "}" * 3000,
    ],
    ids=["arrays", "inline tables"],
)
def test_nesting_without_end_is_a_one_line_refusal(text):
    with pytest.raises(ScenarioError) as e:
        loader.loads(text, file="deep.toml")
    assert _one_line(e).startswith("deep.toml: TOML nesting too deep for the parser")


def test_a_utf8_byte_order_mark_is_accepted(tmp_path):
    plain, bom = tmp_path / "plain.toml", tmp_path / "bom.toml"
    plain.write_text(CHAIN, encoding="utf-8")
    bom.write_text(CHAIN, encoding="utf-8-sig")
    assert bom.read_bytes().startswith(b"\xef\xbb\xbf")
    assert loader.dumps(loader.load_file(bom)) == loader.dumps(loader.load_file(plain))


@pytest.mark.parametrize(
    "encoding, expected",
    [
        ("utf-16", "the file is UTF-16 (it starts with a UTF-16 byte-order mark); scenario files are UTF-8"),
        ("utf-32", "the file is UTF-32 (it starts with a UTF-32 byte-order mark); scenario files are UTF-8"),
        ("latin-1", "the file is not UTF-8 text (byte 0xe9 at offset 11); scenario files are UTF-8"),
    ],
)
def test_other_encodings_are_named(encoding, expected, tmp_path):
    path = tmp_path / "s.toml"
    path.write_bytes(('name = "caf\u00e9"\n' + CHAIN.split("\n", 1)[1]).encode(encoding))
    with pytest.raises(ScenarioError) as e:
        loader.load_file(path)
    assert _one_line(e) == f"{path}: {expected}"


def _many_graphs(n: int, count: int) -> str:
    graphs = "".join(f"[[graphs]]\nedges = [[{k % n + 1}, {(k + 1) % n + 1}]]\n" for k in range(count))
    return (
        f'duration = 0.02\ndt = 0.01\n[agent]\nkind = "chain"\ncount = {n}\norder = 2\n[gains]\na = [1.0]\n'
        f'{graphs}[schedule]\nkind = "periodic"\ndwell = 0.01\n[initial]\nx = "random"\nseed = 1\nrange = [0, 1]\n'
    )


def test_graphs_that_would_not_fit_are_refused_before_they_are_allocated():
    """10 000 agents and as many graphs as this machine's memory cannot hold: a small file
    that would need tens of GiB of dense matrices. Refused with the figure, nothing allocated."""
    n = MAX_AGENTS
    count = math.ceil(memory_limit() / (8 * n * n)) + 1
    text = _many_graphs(n, count)
    assert len(text) < 64 * count + 400
    tracemalloc.start()
    start = time.process_time()  # CPU time: a busy machine does not stretch it as it does wall time
    with pytest.raises(ScenarioError) as e:
        loader.loads(text, file="big.toml")
    elapsed, peak = time.process_time() - start, tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    message = _one_line(e)
    assert message.startswith(f"big.toml: graphs: expected graphs that fit in memory: {count} graphs on {n} agents")
    assert "GiB while loading, more than the" in message and "use fewer agents or fewer graphs" in message
    assert peak < 64 * 2**20 and elapsed < 10


@pytest.mark.parametrize("count", [1, 4])
def test_the_graph_memory_estimate_bounds_what_loading_allocates(count):
    """Measured with tracemalloc at N = 800: the estimate is above the peak, by at most 1.5 times."""
    n = 800
    tracemalloc.start()
    loader.loads(_many_graphs(n, count), allow_unproven=True)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    need = sections.graphs_memory(n, count)
    assert peak <= need <= 1.5 * peak


def test_a_duration_shorter_than_one_step_is_refused_in_a_file():
    with pytest.raises(ScenarioError) as e:
        loader.loads(CHAIN.replace("duration = 0.2", "duration = 1e-9"), file="short.toml")
    assert _one_line(e) == (
        "short.toml: duration: expected a whole number of steps of dt = 0.01 s, at least one, found 1e-09"
    )


@pytest.mark.parametrize("path", ["out/", "out/.", "..", "out/s.json/"])
def test_an_output_path_naming_a_folder_is_refused_in_a_file(path):
    with pytest.raises(ScenarioError) as e:
        loader.loads(CHAIN + f'\n[outputs]\nsummary = "{path}"\n', file="o.toml")
    assert _one_line(e) == (
        f"o.toml: outputs.summary: expected a file name (a path ending in '/' names a folder), found string {path!r}"
    )
