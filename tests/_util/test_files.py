"""atomic_output and the stream helpers: a destination is replaced whole or left as it was."""

from __future__ import annotations

import os
import signal
import stat
import threading

import pytest

from mjconsensus._util import files
from mjconsensus._util.files import TooLarge, atomic_output, is_stream, names_directory, read_bounded, write_atomic
from mjconsensus._util.signals import StopNow, stop_requests


def _listing(folder):
    return sorted(p.name for p in folder.iterdir())


def test_the_new_content_replaces_the_old_at_once(tmp_path):
    dest = tmp_path / "s.json"
    dest.write_text("old")
    dest.chmod(0o640)
    inode = dest.stat().st_ino
    with atomic_output(dest) as tmp:
        assert tmp.parent == tmp_path and tmp.name.startswith(".s.json.") and tmp.suffix == ".json"
        tmp.write_text("new")
        assert dest.read_text() == "old"  # nothing changes until the block ends
    assert dest.read_text() == "new" and dest.stat().st_ino != inode
    assert stat.S_IMODE(dest.stat().st_mode) == 0o640  # a replaced file keeps its permissions
    assert _listing(tmp_path) == ["s.json"]


@pytest.mark.parametrize("error", [OSError(28, "No space left on device"), KeyboardInterrupt(), SystemExit(3)])
def test_a_failed_block_leaves_the_old_file_and_no_temporary(error, tmp_path):
    dest = tmp_path / "s.json"
    dest.write_text("old")
    with pytest.raises(type(error)), atomic_output(dest) as tmp:
        tmp.write_text("half of it")
        raise error
    assert dest.read_text() == "old" and _listing(tmp_path) == ["s.json"]


def test_folders_made_for_a_failed_write_are_removed(tmp_path):
    (tmp_path / "a").mkdir()
    dest = tmp_path / "a" / "b" / "c" / "s.json"
    with pytest.raises(OSError), atomic_output(dest) as tmp:
        assert tmp.parent.is_dir()
        raise OSError(5, "Input/output error")
    assert _listing(tmp_path) == ["a"] and _listing(tmp_path / "a") == []  # "a" was there before


def test_a_symbolic_link_is_followed_and_kept(tmp_path):
    target = tmp_path / "data" / "s.json"
    target.parent.mkdir()
    target.write_text("old")
    link = tmp_path / "s.json"
    link.symlink_to(target)
    write_atomic(link, b"new")
    assert link.is_symlink() and target.read_text() == "new"


@pytest.mark.parametrize("text", ["out/", "out/.", "..", "."])
def test_a_path_naming_a_folder_is_refused(text, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert names_directory(text)
    with pytest.raises(IsADirectoryError):
        write_atomic(text, b"x")
    assert _listing(tmp_path) == []


@pytest.mark.skipif(not os.path.isfile("/proc/version"), reason="needs Linux /proc")
def test_a_folder_that_takes_no_new_file_is_named_as_the_reason():
    """/proc/version exists, but /proc takes no new file (ENOENT, even for root): the error must
    not read as if the file the user named were missing."""
    with pytest.raises(OSError, match=r"^\[Errno 2\] cannot create a file in /proc \(No such file or directory\)"):
        write_atomic("/proc/version", b"x")


def test_streams_are_told_from_files(tmp_path):
    os.mkfifo(tmp_path / "fifo")
    (tmp_path / "f").write_text("")
    assert is_stream("/dev/null") and is_stream("/dev/stdout") and is_stream("/proc/self/fd/1")
    assert is_stream(tmp_path / "fifo")
    assert not is_stream(tmp_path / "f") and not is_stream(tmp_path / "missing") and not is_stream(tmp_path)


def test_a_stream_gets_the_whole_content_once_it_is_complete(tmp_path, monkeypatch):
    monkeypatch.setenv("TMPDIR", str(tmp_path / "t"))
    (tmp_path / "t").mkdir()
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(open(fifo, "rb").read()))
    reader.start()
    data = os.urandom(1 << 20)  # more than a pipe holds: the writer waits for the reader
    write_atomic(fifo, data)
    reader.join()
    assert got == [data] and list((tmp_path / "t").iterdir()) == []


def test_a_pipe_nobody_reads_is_given_up(tmp_path, monkeypatch):
    monkeypatch.setenv("MJCONSENSUS_STREAM_WAIT", "0.3")
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    with pytest.raises(TimeoutError, match="no process opened the pipe for reading within 0.3 s"):
        write_atomic(fifo, b"x")


def test_a_reader_that_stops_reading_is_given_up(tmp_path, monkeypatch):
    monkeypatch.setenv("MJCONSENSUS_STREAM_WAIT", "0.3")
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    fd = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)  # a reader that never reads
    try:
        with pytest.raises(TimeoutError, match="the reader took no data for 0.3 s"):
            write_atomic(fifo, os.urandom(1 << 20))
    finally:
        os.close(fd)


def test_bounded_reads(tmp_path):
    path = tmp_path / "f"
    path.write_bytes(b"x" * 100)
    assert read_bounded(path, limit=100) == b"x" * 100
    with pytest.raises(TooLarge):
        read_bounded(path, limit=99)
    assert read_bounded("/dev/null", limit=10) == b""
    with pytest.raises(TooLarge):
        read_bounded("/dev/zero", limit=1 << 16)


def test_a_second_signal_during_the_rename_waits_for_it(tmp_path, monkeypatch):
    """The rename runs shielded: a second stop signal arriving in it takes effect once it is done."""
    dest = tmp_path / "s.json"
    dest.write_text("old")
    real = os.replace

    def replace_with_signals(a, b):
        os.kill(os.getpid(), signal.SIGTERM)
        os.kill(os.getpid(), signal.SIGTERM)  # the second: would raise at once outside a shield
        real(a, b)

    monkeypatch.setattr(files.os, "replace", replace_with_signals)
    with stop_requests() as stop, pytest.raises(StopNow):
        write_atomic(dest, b"new")
    assert stop.count == 2 and dest.read_text() == "new" and _listing(tmp_path) == ["s.json"]


def test_writers_in_threads_never_mix_their_files(tmp_path):
    """Several threads replacing one file (a pool of workers): it is always one of their files, whole."""
    dest = tmp_path / "table.bin"
    blobs = [bytes([k]) * 300_000 for k in range(8)]
    threads = [threading.Thread(target=write_atomic, args=(dest, blob)) for blob in blobs]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert dest.read_bytes() in blobs and _listing(tmp_path) == ["table.bin"]


def test_a_killed_writers_temporary_is_cleared_by_the_next_write(tmp_path):
    """SIGKILL part way through a write leaves its temporary file; the next write of that file removes
    it, and leaves alone one whose writer still runs."""
    import subprocess
    import sys
    from pathlib import Path

    dest = tmp_path / "out.json"
    code = (
        "import sys, time\n"
        "from mjconsensus._util.files import atomic_output\n"
        "with atomic_output(sys.argv[1]) as tmp:\n"
        "    tmp.write_text('half')\n"
        "    print(tmp, flush=True)\n"
        "    time.sleep(60)\n"
    )
    killed = subprocess.Popen([sys.executable, "-c", code, str(dest)], stdout=subprocess.PIPE, text=True)
    left = Path(killed.stdout.readline().strip())
    killed.send_signal(signal.SIGKILL)
    killed.wait()
    assert left.exists()  # SIGKILL leaves it
    running = subprocess.Popen([sys.executable, "-c", code, str(dest)], stdout=subprocess.PIPE, text=True)
    try:
        busy = Path(running.stdout.readline().strip())
        assert not left.exists()  # the next writer of the file removed it: its writer is gone
        assert busy.exists()
        write_atomic(dest, b"{}")
        assert dest.read_bytes() == b"{}"
        assert busy.exists()  # its writer is still at work
    finally:
        running.kill()
        running.wait()


# --- piped_output: another writer's file, through a pipe we copy ------------------------------


def _produce(path: str, data: bytes) -> None:
    """A writer that opens the pipe by its name, as rerun's file sink does, writes and closes."""
    with open(path, "wb") as f:
        f.write(data)


@pytest.mark.skipif(not files.PIPED_OUTPUT, reason="a pipe has a path (/proc/self/fd) on Linux only")
def test_a_piped_output_becomes_the_file_when_the_block_ends(tmp_path):
    dest = tmp_path / "r.rrd"
    dest.write_bytes(b"old")
    data = os.urandom(5 << 20)  # more than the pipe holds: the copy runs while the writer writes
    with files.piped_output(dest) as path:
        writer = threading.Thread(target=_produce, args=(path, data))
        writer.start()
        writer.join()
        assert dest.read_bytes() == b"old"  # nothing changes until the block ends
    assert dest.read_bytes() == data and _listing(tmp_path) == ["r.rrd"]


@pytest.mark.skipif(not files.PIPED_OUTPUT, reason="a pipe has a path (/proc/self/fd) on Linux only")
def test_a_failed_piped_write_is_raised_at_the_end_and_the_writer_never_waits(tmp_path, monkeypatch):
    """A full disk: the copy fails, the writer still writes all it has (the pipe is read to its
    end), the error comes when the block ends, and the old file stays."""
    dest = tmp_path / "r.rrd"
    dest.write_bytes(b"old")
    calls = []

    def full_disk(fd, data):
        calls.append(len(data))
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(files, "_write_all", full_disk)
    with pytest.raises(OSError, match="No space left"), files.piped_output(dest) as path:
        _produce(path, os.urandom(5 << 20))  # would block for ever if the pipe were no longer read
    assert len(calls) == 1  # no write after the first failure
    assert dest.read_bytes() == b"old" and _listing(tmp_path) == ["r.rrd"]


@pytest.mark.skipif(not files.PIPED_OUTPUT, reason="a pipe has a path (/proc/self/fd) on Linux only")
def test_a_failed_block_drops_the_piped_output_and_an_empty_one_can_be_refused(tmp_path):
    dest = tmp_path / "r.rrd"
    dest.write_bytes(b"old")
    with pytest.raises(KeyboardInterrupt), files.piped_output(dest) as path:
        f = open(path, "wb")
        f.write(b"half of it")
        raise KeyboardInterrupt
    writer = threading.Thread(target=lambda: (f.write(os.urandom(5 << 20)), f.close()))  # still read, dropped
    writer.start()
    writer.join(timeout=60)
    assert not writer.is_alive() and dest.read_bytes() == b"old" and _listing(tmp_path) == ["r.rrd"]
    with pytest.raises(OSError, match="nothing came"), files.piped_output(dest, if_empty="nothing came") as path:
        _produce(path, b"")
    assert dest.read_bytes() == b"old" and _listing(tmp_path) == ["r.rrd"]


@pytest.mark.skipif(not files.PIPED_OUTPUT, reason="a pipe has a path (/proc/self/fd) on Linux only")
@pytest.mark.parametrize("written_first", [0, 4096])
def test_a_file_system_refusing_direct_writes_gets_the_rest_through_the_page_cache(
    written_first, tmp_path, monkeypatch
):
    """Whole chunks go with O_DIRECT; a file system that refuses them (EINVAL, after writing
    ``written_first`` bytes) gets the rest of that chunk and every later one buffered, nothing twice."""
    dest = tmp_path / "r.rrd"
    data = os.urandom(3 << 20 | 12345)  # three whole chunks and a tail
    real = files._write_all
    refused = []

    def refuse_direct(fd, chunk):
        import fcntl

        if fcntl.fcntl(fd, fcntl.F_GETFL) & os.O_DIRECT:
            refused.append(len(chunk))
            real(fd, bytes(chunk)[:written_first])
            raise OSError(22, "Invalid argument")
        real(fd, chunk)

    import fcntl

    probe = tmp_path / "probe"
    probe.touch()
    fd = files._open_direct(probe)
    direct = bool(fcntl.fcntl(fd, fcntl.F_GETFL) & os.O_DIRECT)  # False where the file system has no O_DIRECT
    os.close(fd)
    probe.unlink()
    monkeypatch.setattr(files, "_write_all", refuse_direct)
    with files.piped_output(dest) as path:
        _produce(path, data)
    assert dest.read_bytes() == data and _listing(tmp_path) == ["r.rrd"]
    assert refused == ([1 << 20] if direct else [])  # refused once; O_DIRECT was off from then on
