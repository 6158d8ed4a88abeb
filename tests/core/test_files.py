"""The one file writer (core/files.py): atomic, readable by all, one JSON policy."""

from __future__ import annotations

import json
import math
import os
import stat
from pathlib import Path

import numpy as np
import pytest

from orchestrator.core.files import (atomic_write, atomic_write_text, canonical_json, json_line, json_safe, owner_tag,
                                     read_json_line, write_json)


def test_atomic_write_replaces_whole_and_leaves_no_temporary(tmp_path):
    p = tmp_path / "sub" / "a.txt"
    atomic_write_text(p, "old")
    atomic_write_text(p, "new")
    assert p.read_text() == "new"
    assert [q.name for q in p.parent.iterdir()] == ["a.txt"]
    assert stat.S_IMODE(os.stat(p).st_mode) == 0o644  # readable by group and others, like any tool's output


def test_a_failing_writer_leaves_the_old_file_and_nothing_else(tmp_path):
    p = tmp_path / "a.txt"
    atomic_write_text(p, "complete")

    def half(tmp):
        Path(tmp).write_text("half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        atomic_write(p, half)
    assert p.read_text() == "complete"
    assert [q.name for q in tmp_path.iterdir()] == ["a.txt"]


def test_json_policy_nan_is_null_numpy_is_plain(tmp_path):
    obj = {"a": math.nan, "b": np.float64(1.5), "c": np.array([1.0, np.inf]), "d": (1, 2), "e": np.bool_(True),
           "f": Path("/x"), "g": np.int64(3)}
    assert json_safe(obj) == {"a": None, "b": 1.5, "c": [1.0, None], "d": [1, 2], "e": True, "f": "/x", "g": 3}
    p = write_json(tmp_path / "x.json", obj)
    text = p.read_text()
    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text)["a"] is None


def test_json_line_gives_json_dumps_values_to_the_bit():
    """A record log line (orjson) parses, with json and with orjson, to exactly the values
    json.dumps writes: 20,000 random doubles of every magnitude, the spellings that differ
    (1e-05 is written 0.00001), signed zero, nested records; one line, sorted keys."""
    import random
    import struct

    import orjson

    rnd = random.Random(7)
    doubles = [struct.unpack("d", struct.pack("Q", rnd.getrandbits(64)))[0] for _ in range(20000)]
    doubles = [x for x in doubles if math.isfinite(x)] + [1e-05, 5e-05, 1e16, 1e22, 0.1, -0.0, 2.0000000000000018]
    rec = {"z": {"b": doubles, "a": "x"}, "a": [1, True, None, "é"]}
    line = json_line(rec)
    assert line.endswith(b"\n") and line.count(b"\n") == 1
    bits = [struct.pack("d", x) for x in doubles]
    for parsed in (json.loads(line), orjson.loads(line)):
        assert parsed["a"] == rec["a"] and [struct.pack("d", x) for x in parsed["z"]["b"]] == bits
    assert list(json.loads(line)) == ["a", "z"]  # sorted keys


def test_json_line_of_a_dataclass_has_sorted_keys_as_every_dict():
    import dataclasses

    @dataclasses.dataclass
    class D:
        z: float = 1.0
        a: tuple = (1, 2)

    assert json_line({"d": D()}) == b'{"d":{"a":[1,2],"z":1.0}}\n'


def test_json_line_follows_the_policy_for_what_is_not_plain():
    """numpy values, tuples, paths, non-string keys, NaN and infinities as json_safe makes them;
    an integer beyond 64 bits (orjson refuses it) through json."""
    obj = {"a": math.nan, "b": np.float64(1.5), "c": np.array([1.0, np.inf]), "d": (1, 2), "e": np.bool_(True),
           "f": Path("/x"), "g": np.int64(3), 7: "key", "h": 2 ** 70}
    want = {"a": None, "b": 1.5, "c": [1.0, None], "d": [1, 2], "e": True, "f": "/x", "g": 3, "7": "key",
            "h": 2 ** 70}
    assert json.loads(json_line(obj)) == want and read_json_line(json_line(obj)) == want
    assert type(read_json_line(json_line(obj))["h"]) is int  # orjson would read it as a float


def test_read_json_line_reads_what_json_dumps_wrote_and_refuses_a_cut_line():
    old = {"p": "caf\udce9", "x": 1e-05, "n": None}
    assert read_json_line(json.dumps(old, sort_keys=True).encode()) == old
    assert read_json_line(json_line(old)) == old and json_line(old).startswith(b" ")
    for bad in (b"", b'{"a": 1', json_line({"a": 1})[:5]):
        with pytest.raises(ValueError):
            read_json_line(bad)


def test_canonical_json_is_order_free_and_refuses_nan():
    assert canonical_json({"b": 1, "a": [1.0, 2]}) == canonical_json({"a": [1.0, 2], "b": 1}) == '{"a":[1.0,2],"b":1}'
    with pytest.raises(ValueError):
        canonical_json({"a": math.nan})


def test_output_folder_is_complete_or_absent(tmp_path):
    from orchestrator.core.files import output_folder, remove_stale_partials

    out = tmp_path / "run"
    with output_folder(out) as d:
        (d / "a.txt").write_text("first")
        assert not out.exists()  # nothing visible until the folder is complete
    assert (out / "a.txt").read_text() == "first"
    with pytest.raises(KeyboardInterrupt):
        with output_folder(out) as d:
            (d / "b.txt").write_text("half")
            raise KeyboardInterrupt
    assert sorted(p.name for p in out.iterdir()) == ["a.txt"]  # the earlier run, untouched
    with output_folder(out) as d:
        (d / "c.txt").write_text("second")
    assert sorted(p.name for p in out.iterdir()) == ["c.txt"]  # no file of the earlier run beside the new
    assert [p.name for p in tmp_path.iterdir()] == ["run"]
    stale = tmp_path / ".run.partial-999999999-x"
    stale.mkdir()
    assert remove_stale_partials(tmp_path) == 1 and not stale.exists()


@pytest.mark.parametrize("where", ["open", "close", "writer", "fsync", "chmod", "replace"])
@pytest.mark.parametrize("had_old", [True, False])
def test_ctrl_c_at_any_point_leaves_no_temporary_and_no_half_target(tmp_path, monkeypatch, where, had_old):
    """A KeyboardInterrupt between the temporary's creation and the rename: the temporary is
    removed and the target is the old file (or absent), never half of the new one."""
    import orchestrator.core.files as files

    p = tmp_path / "a.txt"
    if had_old:
        atomic_write_text(p, "old, complete")

    real_close, real_open = os.close, os.open

    def interrupt(*a, **k):
        if where == "open":  # the temporary is created, the call has not returned yet (CI saw it)
            real_close(real_open(*a, **k))
        if where == "close":  # just after the temporary was created: close it for real, then Ctrl-C
            real_close(*a)
        raise KeyboardInterrupt

    if where != "writer":
        monkeypatch.setattr(files.os, where, interrupt)

    def writer(tmp):
        Path(tmp).write_text("new, half")
        if where == "writer":
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        atomic_write(p, writer, durable=True)
    monkeypatch.undo()
    assert [q.name for q in tmp_path.iterdir()] == (["a.txt"] if had_old else [])
    if had_old:
        assert p.read_text() == "old, complete"


@pytest.mark.parametrize("where", ["open", "write", "fsync", "fchmod", "close", "replace"])
@pytest.mark.parametrize("had_old", [True, False])
def test_ctrl_c_in_atomic_write_bytes_leaves_no_temporary_and_no_half_target(tmp_path, monkeypatch, where, had_old):
    """The same for the bytes path, which writes through the temporary's own descriptor."""
    import orchestrator.core.files as files

    p = tmp_path / "sub" / "a.bin"
    if had_old:
        atomic_write_text(p, "old, complete")
    real = getattr(os, where)

    def interrupt(*a, **k):
        if where == "open":  # created, not returned yet
            os.close(real(*a, **k))
        elif where == "write":  # half of the data written, then Ctrl-C
            real(a[0], bytes(a[1][: len(a[1]) // 2]))
        elif where == "close":
            real(*a)
        raise KeyboardInterrupt

    monkeypatch.setattr(files.os, where, interrupt)
    with pytest.raises(KeyboardInterrupt):
        files.atomic_write_bytes(p, b"new " * 1000, durable=True)
    monkeypatch.undo()
    assert [q.name for q in (tmp_path / "sub").iterdir()] == (["a.bin"] if had_old else [])
    if had_old:
        assert p.read_text() == "old, complete"
    files.atomic_write_bytes(p, b"new " * 1000, durable=False)
    assert p.read_bytes() == b"new " * 1000 and (p.stat().st_mode & 0o777) == files.FILE_MODE


def test_durable_fsyncs_the_temporary_and_not_durable_does_not(tmp_path, monkeypatch):
    import orchestrator.core.files as files

    synced = []
    real = files.os.fsync
    monkeypatch.setattr(files.os, "fsync", lambda fd: (synced.append(fd), real(fd)))
    atomic_write_text(tmp_path / "d.txt", "durable")
    assert len(synced) == 1
    atomic_write_text(tmp_path / "n.txt", "not durable", durable=False)
    assert len(synced) == 1
    assert (tmp_path / "n.txt").read_text() == "not durable"


def test_a_process_in_another_pid_namespace_does_not_judge_our_folders(tmp_path):
    """A container sharing /tmp (a bind mount) sees none of this namespace's pids: it must not take
    our live extraction folder for a dead process's, while it still removes its own dead ones."""
    import shutil
    import subprocess
    import sys

    if shutil.which("unshare") is None:
        pytest.skip("no unshare(1) to make a pid namespace")
    mine = tmp_path / f"storesep_fmu_store_{owner_tag()}_x"
    mine.mkdir()
    code = ("import sys; from orchestrator.core.files import owner_tag, remove_dead_owners; "
            "from pathlib import Path; "
            "Path(sys.argv[1], 'storesep_fmu_store_999999-' + owner_tag().split('-')[1] + '_y').mkdir(); "
            "print(owner_tag(), remove_dead_owners(sys.argv[1], 'storesep_fmu_', 1))")
    proc = subprocess.run(["unshare", "--pid", "--fork", "--mount-proc", sys.executable, "-c", code, str(tmp_path)],
                          capture_output=True, text=True, cwd=Path(__file__).resolve().parents[2], timeout=60)
    if proc.returncode != 0 and "unshare" in proc.stderr:
        pytest.skip(f"no pid namespace here: {proc.stderr.strip()[-200:]}")
    assert proc.returncode == 0, proc.stderr
    tag, removed = proc.stdout.split()
    assert tag.split("-")[1] != owner_tag().split("-")[1]  # another namespace, another scope
    assert removed == "1" and mine.is_dir() and [p.name for p in tmp_path.iterdir()] == [mine.name]
