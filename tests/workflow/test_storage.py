"""Tests of wetgran.storage (HDF5 results files) and wetgran.versions."""

import fcntl
import hashlib
import importlib.metadata
import json
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest

import wetgran
import wetgran.storage as storage
from wetgran.params import LadderParams, RunParams, stable_id
from wetgran.storage import ResultsFile, ResultsFileError
from wetgran.versions import PLUGIN_VERSION, versions

ENV = {**os.environ, "PYTHONPATH": str(Path(wetgran.__file__).resolve().parents[1])}

RNG = np.random.default_rng(0)
DATA: dict[str, Any] = {
    "rates": {
        0: {"time": np.linspace(0.0, 1.0, 11), "Sxy": RNG.normal(size=11)},
        1: {"time": np.linspace(0.0, 2.0, 21), "Sxy": RNG.normal(size=21)},
    },
    "averages": {
        "Sxy": [0.1, 0.2], "rate": (0.1, 0.01), "stress": np.eye(2),
        "counts": np.arange(4, dtype=np.int32),
        "labels": ["xx", "yy", "xy"], "empty": np.zeros(0), "zero_d": np.array(2.5),
        "n": 3, "converged": True, "method": "block", "offset": 0.25,
    },
    "nested": {"a": {"b": {"c": "deep"}}, "none_here": {}},
}


def params(**values: Any) -> dict[str, Any]:
    return {"run": values}


def add(rf: ResultsFile, data: dict[str, Any] | None = None, **values: Any) -> str:
    """Add a run with parameters ``values``; return its id."""
    p = params(**values)
    rf.add_run(stable_id(p), p, DATA if data is None else data)
    return stable_id(p)


def assert_tree_equal(actual: dict[str, Any], expected: dict[Any, Any]) -> None:
    assert set(actual) == {str(k) for k in expected}
    for key, want in expected.items():
        got = actual[str(key)]
        if isinstance(want, dict):
            assert isinstance(got, dict)
            assert_tree_equal(got, want)
        elif isinstance(want, np.ndarray | list | tuple):
            want = np.asarray(want)
            assert isinstance(got, np.ndarray)
            assert got.shape == want.shape and got.dtype.kind == want.dtype.kind
            np.testing.assert_array_equal(got, want)
        else:
            assert type(got) is type(want) and got == want


def temporaries(directory: Path) -> list[Path]:
    return sorted(directory.glob("*.h5.tmp*"))


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture
def rf(tmp_path: Path) -> ResultsFile:
    return ResultsFile(tmp_path / "results.h5")


# ----------------------------------------------------------------- round trips


def test_run_round_trip(rf: ResultsFile) -> None:
    run = RunParams(ladder=LadderParams(rates=(0.1, 0.01), strain_per_rate=1.0,
                                        sample_every=10, transient_strain=0.1))
    rf.add_run(run.run_id, run.to_dict(), DATA)
    stored = rf.read_run(run.run_id)
    assert set(stored) == {"params", "versions", "finished_utc", "data"}
    assert RunParams.from_dict(stored["params"]) == run
    assert stored["versions"] == versions()
    finished = datetime.fromisoformat(stored["finished_utc"])
    assert finished.tzinfo is not None
    assert abs(datetime.now(UTC) - finished) < timedelta(minutes=1)
    assert_tree_equal(stored["data"], DATA)


def test_layout_on_disk(rf: ResultsFile) -> None:
    run_id = add(rf, i=1)
    with h5py.File(rf.path, "r") as f:
        assert f.attrs["format"] == "wetgran-results"
        assert f.attrs["format_version"] == 1
        group = f[f"runs/{run_id}"]
        assert hashlib.sha256(group.attrs["params"].encode()).hexdigest()[:16] == run_id
        assert json.loads(group.attrs["versions"])["plugin"] == PLUGIN_VERSION
        assert group["rates/0/Sxy"].compression == "gzip"
        assert group["averages"].attrs["method"] == "block"
        assert list(group["rates"]) == ["0", "1"]


@pytest.mark.parametrize(("value", "kind"), [
    (1, int), (2.5, float), (True, bool), ("text", str), ("ünïcode ✓", str), (1 + 2j, complex),
    (np.int64(3), int), (np.float32(1.5), float), (np.bool_(False), bool), (np.str_("s"), str),
])
def test_scalar_attributes_round_trip(rf: ResultsFile, value: Any, kind: type) -> None:
    rf.add_group("measurements/m", {"value": value})
    back = rf.read_group("measurements/m")["value"]
    assert type(back) is kind and back == value


def test_measurement_groups(rf: ResultsFile) -> None:
    add(rf, i=1)
    rf.add_group("measurements/phi0.8", {"sigma_y": 1.5, "offsets": [0.1, 0.2, 0.3]})
    rf.add_group("/measurements/phi0.7/", {"sigma_y": 1.0})
    assert set(rf.read_group("measurements")) == {"phi0.8", "phi0.7"}
    assert_tree_equal(rf.read_group("measurements/phi0.8"),
                      {"sigma_y": 1.5, "offsets": [0.1, 0.2, 0.3]})
    with pytest.raises(ResultsFileError, match=r"group 'measurements/phi0.8' is already in"):
        rf.add_group("measurements/phi0.8", {"sigma_y": 2.0})
    rf.add_group("measurements/phi0.8", {"sigma_y": 2.0}, overwrite=True)
    assert rf.read_group("measurements/phi0.8") == {"sigma_y": 2.0}
    assert len(rf.finished_runs()) == 1


@pytest.mark.parametrize(("path", "match"), [
    ("runs/abc", r"inside '/runs': use add_run"),
    ("", r"key '' under '/' is not a valid name"),
    ("measurements//x", r"key '' under '/' is not a valid name"),
])
def test_add_group_rejects_paths(rf: ResultsFile, path: str, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        rf.add_group(path, {"x": 1})


def test_finished_runs_and_has_run(rf: ResultsFile) -> None:
    assert not rf.exists()
    ids = {add(rf, i=i) for i in range(3)}
    assert rf.finished_runs() == ids
    assert all(rf.has_run(run_id) for run_id in ids)
    assert not rf.has_run("0123456789abcdef")
    assert ResultsFile(rf.path).finished_runs() == ids


def test_empty_file_has_no_runs(rf: ResultsFile) -> None:
    rf.add_group("measurements/m", {"x": 1})
    assert rf.finished_runs() == set()


def test_duplicate_run(rf: ResultsFile) -> None:
    add(rf, i=1)
    with pytest.raises(ResultsFileError, match=r"is already in results file .*overwrite=True"):
        add(rf, i=1)
    p = params(i=1)
    rf.add_run(stable_id(p), p, {"x": [1.0]}, overwrite=True)
    assert_tree_equal(rf.read_run(stable_id(p))["data"], {"x": [1.0]})


def test_run_id_must_match_params(rf: ResultsFile) -> None:
    with pytest.raises(ValueError, match=r"run_id 'abc' is not the id of its params"):
        rf.add_run("abc", params(i=1), {})
    assert not rf.exists()


def test_explicit_versions_are_stored(rf: ResultsFile) -> None:
    p = params(i=1)
    rf.add_run(stable_id(p), p, {}, versions={"lammps": "x"})
    assert rf.read_run(stable_id(p))["versions"] == {"lammps": "x"}


@pytest.mark.parametrize(("data", "error", "match"), [
    ({"a": np.arange(3.0), "b": None}, TypeError, r"cannot store NoneType at '/runs/\w+/b'"),
    ({"a/b": 1}, ValueError, r"key 'a/b' under '/runs/\w+' is not a valid name"),
    ({"a": {"": 1}}, ValueError, r"key '' under '/runs/\w+/a' is not a valid name"),
    ({"a": [[1, 2], [3]]}, ValueError, r"cannot store '/runs/\w+/a' as an array"),
    ({"a": np.array([object()])}, TypeError, r"arrays of dtype object are not supported"),
    ({0: 1, "0": 2}, ValueError, r"duplicate key '/runs/\w+/0'"),
    ({"params": 1}, ValueError, r"uses the reserved name\(s\) 'params'"),
])
def test_bad_data_leaves_file_unchanged(rf: ResultsFile, data: dict, error: type,
                                        match: str) -> None:
    add(rf, i=0)
    before = digest(rf.path)
    with pytest.raises(error, match=match):
        add(rf, data, i=1)
    assert digest(rf.path) == before
    assert temporaries(rf.path.parent) == []


# ---------------------------------------------------------------------- errors


@pytest.mark.parametrize("call", [
    lambda rf: rf.finished_runs(), lambda rf: rf.has_run("x"), lambda rf: rf.read_run("x"),
    lambda rf: rf.read_group("measurements"),
])
def test_missing_file(rf: ResultsFile, call: Any) -> None:
    with pytest.raises(ResultsFileError, match=r"^results file '.*results\.h5' does not exist: "):
        call(rf)


def test_missing_entries(rf: ResultsFile) -> None:
    add(rf, i=1)
    with pytest.raises(ResultsFileError, match=r"run 'feedfeedfeedfeed' is not in results file "
                       r".* \(1 finished runs\)"):
        rf.read_run("feedfeedfeedfeed")
    with pytest.raises(ResultsFileError, match=r"group 'measurements/x' is not in results file"):
        rf.read_group("measurements/x")


def _junk(path: Path) -> None:
    path.write_text("not hdf5 at all\n")


def _empty(path: Path) -> None:
    path.write_bytes(b"")


def _truncated(path: Path) -> None:
    rf = ResultsFile(path)
    add(rf, i=1)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _foreign(path: Path) -> None:
    with h5py.File(path, "w") as f:
        f["x"] = 1


def _other_format(path: Path) -> None:
    with h5py.File(path, "w") as f:
        f.attrs["format"] = "something-else"


def _newer(path: Path) -> None:
    with h5py.File(path, "w") as f:
        f.attrs["format"] = "wetgran-results"
        f.attrs["format_version"] = 2


def _directory(path: Path) -> None:
    path.mkdir()


@pytest.mark.parametrize(("make", "match"), [
    (_junk, r"is corrupt or not an HDF5 file \(.*\): restore it or choose another --out$"),
    (_empty, r"is corrupt or not an HDF5 file"),
    (_truncated, r"is corrupt or not an HDF5 file"),
    (_foreign, r"^results file '.*results\.h5' is not a wetgran results file \(no 'format' "
               r"attribute\): choose another --out$"),
    (_other_format, r"has format 'something-else', not 'wetgran-results': choose another --out"),
    (_newer, r"has format_version 2, but this wetgran reads up to 1: upgrade wetgran"),
    (_directory, r"is a directory: choose another --out"),
])
def test_bad_files(tmp_path: Path, make: Any, match: str) -> None:
    path = tmp_path / "results.h5"
    make(path)
    with pytest.raises(ResultsFileError, match=match) as info:
        ResultsFile(path)
    assert "\n" not in str(info.value)
    assert isinstance(info.value, ValueError)


def test_writing_never_touches_a_foreign_file(tmp_path: Path) -> None:
    path = tmp_path / "results.h5"
    rf = ResultsFile(path)  # fine: the file does not exist yet
    _foreign(path)
    before = digest(path)
    with pytest.raises(ResultsFileError, match=r"not a wetgran results file"):
        add(rf, i=1)
    assert digest(path) == before
    assert temporaries(tmp_path) == []


def test_missing_directory(tmp_path: Path) -> None:
    rf = ResultsFile(tmp_path / "nowhere" / "results.h5")
    with pytest.raises(ResultsFileError, match=r"directory '.*nowhere' does not exist"):
        add(rf, i=1)


def test_new_file_permissions_follow_umask(rf: ResultsFile) -> None:
    old = os.umask(0o027)
    try:
        add(rf, i=1)
    finally:
        os.umask(old)
    assert rf.path.stat().st_mode & 0o777 == 0o640


# ------------------------------------------------------------------- atomicity


def test_failed_replace_keeps_old_file(rf: ResultsFile, monkeypatch: pytest.MonkeyPatch) -> None:
    ids = {add(rf, i=i) for i in range(2)}
    before = digest(rf.path)

    def fail(src: Any, dst: Any) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OSError, match="disk full"):
        add(rf, i=2)
    monkeypatch.undo()
    assert digest(rf.path) == before
    assert rf.finished_runs() == ids
    assert temporaries(rf.path.parent) == []


def test_lock_is_held_while_writing(rf: ResultsFile, monkeypatch: pytest.MonkeyPatch) -> None:
    seen: list[bool] = []
    original = storage.write_tree

    def probing_write(group: h5py.Group, data: Any) -> None:
        fd = os.open(rf.lock_path, os.O_RDWR)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            seen.append(False)
        except BlockingIOError:
            seen.append(True)
        finally:
            os.close(fd)
        original(group, data)

    monkeypatch.setattr(storage, "write_tree", probing_write)
    add(rf, {"x": 1}, i=1)
    rf.add_group("measurements/m", {"x": 1})
    assert seen == [True, True]


@pytest.mark.parametrize("write", ["run", "group"])
def test_lock_file_is_removed_after_a_write(rf: ResultsFile, write: str) -> None:
    if write == "run":
        add(rf, {"x": 1}, i=1)
    else:
        rf.add_group("measurements/m", {"x": 1})
    assert rf.exists()
    assert not rf.lock_path.exists()
    assert sorted(p.name for p in rf.path.parent.iterdir()) == [rf.path.name]


def test_lock_file_is_removed_after_a_failed_write(rf: ResultsFile) -> None:
    with pytest.raises(TypeError, match="cannot store NoneType"):
        add(rf, {"x": None}, i=1)
    assert not rf.lock_path.exists()


def test_writers_never_overlap_while_lock_files_come_and_go(
        rf: ResultsFile, monkeypatch: pytest.MonkeyPatch) -> None:
    """Writers waiting on a lock file that its holder removes lock the next one.

    ``flock`` locks belong to open file descriptions, so threads with their own
    descriptors exclude each other like processes do.
    """
    import threading

    active, overlaps = [0], [0]
    guard = threading.Lock()
    original = storage.write_tree

    def slow_write(group: h5py.Group, data: Any) -> None:
        with guard:
            active[0] += 1
            overlaps[0] += active[0] > 1
        time.sleep(0.005)
        original(group, data)
        with guard:
            active[0] -= 1

    monkeypatch.setattr(storage, "write_tree", slow_write)

    def writer(w: int) -> None:
        for i in range(8):
            add(rf, {"x": i}, w=w, i=i)

    threads = [threading.Thread(target=writer, args=(w,)) for w in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    assert overlaps[0] == 0
    assert len(rf.finished_runs()) == 32
    assert not rf.lock_path.exists()


KILL_CHILD = textwrap.dedent("""
    import os, shutil, signal, sys
    import numpy as np
    import wetgran.storage as storage
    from wetgran.params import stable_id

    stage, path = sys.argv[1], sys.argv[2]

    def die(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGKILL)

    if stage == "lock":
        storage.ResultsFile._remove_stale_temporaries = die
    elif stage == "copy":
        def partial_copy(src, dst, **kwargs):
            with open(src, "rb") as fin, open(dst, "wb") as fout:
                fout.write(fin.read()[: os.path.getsize(src) // 2])
            die()
        shutil.copyfile = partial_copy
    elif stage == "write":
        original_write = storage.write_tree
        def partial_write(group, data):
            original_write(group, {"first": data["first"]})
            group.file.flush()
            die()
        storage.write_tree = partial_write
    elif stage == "fsync":
        os.fsync = die
    elif stage == "after_replace":
        original_replace = os.replace
        def replace_then_die(src, dst):
            original_replace(src, dst)
            die()
        os.replace = replace_then_die
    params = {"run": {"i": "new"}}
    data = {"first": np.arange(1000.0), "second": np.ones(1000)}
    storage.ResultsFile(path).add_run(stable_id(params), params, data)
""")


@pytest.mark.parametrize(("stage", "committed", "stale"), [
    ("lock", False, 0), ("copy", False, 1), ("write", False, 1), ("fsync", False, 1),
    ("after_replace", True, 0),
])
def test_kill_at_every_stage_of_a_write(tmp_path: Path, stage: str, committed: bool,
                                        stale: int) -> None:
    rf = ResultsFile(tmp_path / "results.h5")
    old = {add(rf, i=i) for i in range(2)}
    new = stable_id(params(i="new"))
    child = subprocess.run([sys.executable, "-c", KILL_CHILD, stage, str(rf.path)], env=ENV,
                           capture_output=True, text=True, timeout=60)
    assert child.returncode == -signal.SIGKILL, child.stderr
    assert len(temporaries(tmp_path)) == stale
    assert rf.finished_runs() == (old | {new} if committed else old)
    for run_id in old:
        assert_tree_equal(rf.read_run(run_id)["data"], DATA)
    later = add(rf, {"x": 1}, i="later")  # the lock is free and stale temporaries are removed
    assert temporaries(tmp_path) == []
    assert rf.finished_runs() == (old | {new} if committed else old) | {later}


LOOP_CHILD = textwrap.dedent("""
    import sys
    import numpy as np
    from wetgran.params import stable_id
    from wetgran.storage import ResultsFile

    rf = ResultsFile(sys.argv[1])
    rng = np.random.default_rng(1)
    for i in range(10_000):
        params = {"run": {"i": i}}
        rf.add_run(stable_id(params), params, {"x": rng.random(20_000), "i": i})
        print(stable_id(params), flush=True)
""")


def test_kill_during_a_loop_of_writes(tmp_path: Path) -> None:
    path = tmp_path / "results.h5"
    child = subprocess.Popen([sys.executable, "-c", LOOP_CHILD, str(path)], env=ENV,
                             stdout=subprocess.PIPE, text=True)
    try:
        done = [child.stdout.readline().strip() for _ in range(4)]
        assert all(done), "writer stopped early"
        time.sleep(random.uniform(0.0, 0.02))  # land anywhere inside the next write
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=30)
        child.stdout.close()
    assert child.returncode == -signal.SIGKILL
    rf = ResultsFile(path)
    finished = rf.finished_runs()
    assert set(done) <= finished
    for run_id in finished:
        run = rf.read_run(run_id)
        assert run["data"]["x"].shape == (20_000,)
        assert stable_id(params(i=run["data"]["i"])) == run_id


WRITER_CHILD = textwrap.dedent("""
    import sys
    from wetgran.params import stable_id
    from wetgran.storage import ResultsFile

    rf = ResultsFile(sys.argv[1])
    for i in range(12):
        params = {"run": {"writer": sys.argv[2], "i": i}}
        rf.add_run(stable_id(params), params, {"i": i})
""")


def test_concurrent_writers_lose_nothing(tmp_path: Path) -> None:
    path = tmp_path / "results.h5"
    children = [subprocess.Popen([sys.executable, "-c", WRITER_CHILD, str(path), name], env=ENV)
                for name in ("a", "b", "c")]
    assert [child.wait(timeout=60) for child in children] == [0, 0, 0]
    expected = {stable_id(params(writer=name, i=i)) for name in "abc" for i in range(12)}
    assert ResultsFile(path).finished_runs() == expected


# -------------------------------------------------------------------- versions


def test_versions() -> None:
    info = versions()
    assert set(info) == {"lammps", "plugin", "wetgran", "python", "numpy", "h5py", "hdf5"}
    assert info["plugin"] == PLUGIN_VERSION == "0.1.0"
    assert info["numpy"] == np.__version__ and info["h5py"] == h5py.__version__
    try:
        assert info["lammps"] == importlib.metadata.version("lammps")
    except importlib.metadata.PackageNotFoundError:
        assert info["lammps"] == "not installed"
    assert all(isinstance(v, str) and v for v in info.values())


def test_versions_does_not_start_lammps() -> None:
    code = ("import sys\nfrom wetgran.versions import versions\nversions()\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'lammps'))")
    out = subprocess.run([sys.executable, "-c", code], env=ENV, capture_output=True, text=True,
                         check=True, timeout=60)
    assert out.stdout.strip() == "[]"
