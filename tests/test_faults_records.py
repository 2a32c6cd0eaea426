"""Faults on the files of a run (issue 18): two runs into one ``--out``, symbolic links planted in
the output folder, a signal at any instant of the record's bookkeeping, a full disk, records that
cannot be read, and what a failed or killed trial leaves behind. Each fault gives one typed error
naming the file (or a consistent partial record), nothing is written outside the output folder and
no part or temporary file stays."""

from __future__ import annotations

import errno
import json
import logging
import os
import signal
import subprocess
import sys
import time
from contextlib import nullcontext
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import fesmj.engine.record as record_module
from fesmj import TrialRecord
from fesmj.cli import main
from fesmj.engine.output_files import (
    LOCK_NAME,
    atomic,
    create_new,
    folder_lock,
    real_folder,
    write_atomic,
)
from fesmj.engine.record import Recorder
from fesmj.errors import (
    ComponentError,
    OutputLockedError,
    OutputWriteError,
    RecordColumnError,
    RecordError,
)
from fesmj.experiment.executors import loop_environment
from fesmj.experiment.runner import Runner
from fesmj.experiment.trial import TrialSpec, run_trial
from fesmj.fit.problems import load_record
from fesmj.interrupts import Interrupted, handled

RUN = ["run", "leg-tracking", "--executor", "serial", "--no-figures", "--no-progress"]


def spec(duration: float = 1.0) -> TrialSpec:
    """A short RISE trial on the leg (compiled, or the Python loop within ``loop_environment``)."""
    return TrialSpec(
        name="t",
        rig="leg_extension",
        participant="subject1-rl",
        duration=duration,
        stimulator={
            "modulation": "amplitude",
            "frequency": 30.0,
            "channels": ["quadriceps"],
            "device_range": [0.0, 100.0],
            "resolution": 0.1,
        },
        controllers=[
            {
                "name": "rise",
                "type": "rise",
                "ks": 16.0,
                "alpha1": 2.0,
                "alpha2": 2.0,
                "beta": 10.0,
                "reference": {"type": "sinusoid", "low": 0.2, "high": 0.8, "period": 2.0},
            }
        ],
        seed=4,
    )


def saving_to(folder: Path):
    """What :class:`Runner` gives ``run_trial`` as ``persist``: save the record to ``folder``."""
    runner = Runner(folder.parent, "s", "none", None, 1, False, "run-1", None, False)
    return lambda record: runner.save(record, folder)


def hidden_files(folder: Path) -> list[str]:
    """Parts, temporaries: every hidden file under ``folder`` but the lock file."""
    return sorted(
        str(p.relative_to(folder))
        for p in folder.rglob(".*")
        if p.name != LOCK_NAME and not p.is_dir()
    )


# ---------------------------------------------------------------- one writer per folder


def hold_lock_in_child(folder: Path) -> subprocess.Popen:
    """A process that holds ``folder``'s lock until its stdin closes (it prints "held" first)."""
    code = (
        "import sys; from pathlib import Path; from fesmj.engine.output_files import folder_lock\n"
        f"with folder_lock(Path({str(folder)!r})):\n"
        "    print('held', flush=True); sys.stdin.read()\n"
    )
    child = subprocess.Popen(
        [sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    assert child.stdout is not None and child.stdout.readline().strip() == "held"
    return child


def test_a_second_run_into_a_held_folder_stops_at_once_naming_the_folder_and_pid(tmp_path, capsys):
    """Issue 18, case 1: a run into a scenario folder another run writes stops before it writes
    anything (exit 2, one line naming the folder and the holder's PID); once the holder has
    ended, even by SIGKILL, the folder is free again."""
    folder = tmp_path / "leg-tracking" / "r"
    child = hold_lock_in_child(folder)
    try:
        argv = [*RUN, "--duration", "1", "--rerun", "none", "--out", str(tmp_path), "--name", "r"]
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert f"PID {child.pid}" in err and str(folder) in err and "Traceback" not in err
        assert sorted(p.name for p in folder.iterdir()) == [LOCK_NAME]  # nothing else written
        with pytest.raises(OutputLockedError) as locked, folder_lock(folder):
            pass
        assert locked.value.pid == child.pid and locked.value.folder == str(folder)
    finally:
        child.kill()  # SIGKILL: the system releases its lock
        child.wait()
    with folder_lock(folder):
        pass  # taken over


def test_a_sweep_into_a_held_folder_stops_at_once(tmp_path, capsys):
    """The same for ``fesmj sweep``: its ``--out`` is held for the sweep, so a second sweep (or a
    run) cannot replace its table while it runs."""
    child = hold_lock_in_child(tmp_path)
    try:
        sweep = ["sweep", "leg-tracking", "--participant", "subject1-rl", "--duration", "1"]
        assert main([*sweep, "--set", "rise.ks=10,12", "--out", str(tmp_path)]) == 2
        err = capsys.readouterr().err
        assert f"PID {child.pid}" in err and "Traceback" not in err
        assert not (tmp_path / "sweep.csv").exists()
    finally:
        child.kill()
        child.wait()


def test_a_dead_runs_lock_is_taken_over_with_a_warning_and_its_leftovers_removed(tmp_path, caplog):
    folder = real_folder(tmp_path / "scenario")
    (folder / LOCK_NAME).write_text("4000000\n")  # a PID no process has: a run that died
    (folder / ".metrics.json.4000000-0a1b2c3d.tmp").write_bytes(b"x" * 100)
    with caplog.at_level(logging.WARNING, logger="fesmj"), folder_lock(folder) as lock:
        assert lock.read_text() == f"{os.getpid()}\n"
    assert "taking over the lock of PID 4000000" in caplog.text
    assert hidden_files(folder) == [] and lock.read_text() == ""  # released: no PID left


def test_runs_one_after_the_other_into_one_folder_each_take_the_lock(tmp_path):
    for _ in range(2):
        with folder_lock(tmp_path / "s"):
            pass
    with folder_lock(tmp_path / "s"), folder_lock(tmp_path / "other"):
        pass  # two folders, two locks


def test_the_lock_file_planted_as_a_link_is_replaced_and_its_target_untouched(tmp_path):
    victim = tmp_path / "outside"
    victim.write_text("victim")
    folder = real_folder(tmp_path / "o")
    (folder / LOCK_NAME).symlink_to(victim)
    with folder_lock(folder) as lock:
        assert not lock.is_symlink()
    assert victim.read_text() == "victim"


def test_two_recorders_streaming_to_one_prefix_write_files_of_their_own(tmp_path):
    """Two runs used to write into one ``.record.0.parquet``: now each part has its own name
    (PID and a random suffix), and each record reads back whole."""
    names = ("time", "x")
    a, b = (
        Recorder(names, stream=tmp_path / ".record"),
        Recorder(names, stream=tmp_path / ".record"),
    )
    for k in range(3):  # interleaved row groups, as two processes would write them
        for rec, offset in ((a, 0.0), (b, 100.0)):
            rec.add_rows(np.column_stack([np.arange(9000) + 9000 * k + offset, np.zeros(9000)]))
            rec.take_block()
    cols_a, cols_b = a.columns(), b.columns()
    assert set(a.parts).isdisjoint(b.parts)
    np.testing.assert_array_equal(cols_a["time"], np.arange(27000.0))
    np.testing.assert_array_equal(cols_b["time"], np.arange(27000.0) + 100.0)


# ---------------------------------------------------------------- symbolic links


def test_links_planted_in_the_output_folder_are_never_written_through(tmp_path, capsys):
    """Issue 18, case 3: a link planted under the old part name and under the ``.rrd`` name: the
    run writes neither target; the record and the ``.rrd`` are files of their own."""
    out, outside = tmp_path / "o", tmp_path / "outside"
    outside.mkdir()
    trial = out / "leg-tracking" / "r" / "rise-subject3-rl"
    trial.mkdir(parents=True)
    for name, link in (
        ("victim1", trial / ".record.0.parquet"),
        ("victim2", out / "leg-tracking" / "r" / "leg-tracking.rrd"),
        ("victim3", trial / "record.parquet"),
        ("victim4", trial / "record.csv"),
    ):
        (outside / name).write_text(name)
        link.symlink_to(outside / name)
    run = [*RUN, "--duration", "1", "--rerun", "save", "--csv", "--out", str(out), "--name", "r"]
    assert main(run) == 0
    for name in ("victim1", "victim2", "victim3", "victim4"):
        assert (outside / name).read_text() == name
    for path in (trial / "record.parquet", trial / "record.csv", trial.parent / "leg-tracking.rrd"):
        assert path.is_file() and not path.is_symlink(), path
    assert TrialRecord.load(trial).n_rows() == 1000
    assert hidden_files(out) == []  # the planted link under the part's old name removed too


def test_a_trial_folder_that_is_a_link_is_refused(tmp_path, capsys):
    out, outside = tmp_path / "o", tmp_path / "outside"
    outside.mkdir()
    (out / "leg-tracking" / "r").mkdir(parents=True)
    (out / "leg-tracking" / "r" / "rise-subject3-rl").symlink_to(outside, target_is_directory=True)
    assert main([*RUN, "--duration", "1", "--rerun", "none", "--out", str(out), "--name", "r"]) == 2
    assert "symbolic link" in capsys.readouterr().err and list(outside.iterdir()) == []


def test_a_new_file_is_never_an_existing_one_nor_a_link(tmp_path):
    victim = tmp_path / "victim"
    victim.write_text("victim")
    (tmp_path / "link").symlink_to(victim)
    for path in (tmp_path / "link", victim):
        with pytest.raises(OutputWriteError, match="File exists"):
            create_new(path)
    write_atomic(tmp_path / "link", "new")  # the rename replaces the link, not its target
    assert victim.read_text() == "victim" and (tmp_path / "link").read_text() == "new"
    assert not (tmp_path / "link").is_symlink()
    with atomic(tmp_path / "a") as one, atomic(tmp_path / "a") as two:  # names of their own
        one.write(b"1")
        two.write(b"2")
    assert (tmp_path / "a").read_bytes() in (b"1", b"2") and hidden_files(tmp_path) == []


# ---------------------------------------------------------------- a signal at any instant

STAGES = ("rows converted", "block taken", "block kept", "before write", "written", "cleared")


def interrupt_at(k: int, folder: Path, monkeypatch, as_fesmj: bool) -> TrialRecord:
    """Run :func:`spec` with SIGINT sent at the ``k``-th step of the recorder's bookkeeping (a
    row group of 300 rows: writes every other block); return the partial record it saved."""
    calls: list[str] = []

    def hook(stage: str) -> None:
        calls.append(stage)
        if len(calls) == k + 1:
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(3):  # a backward jump: Python runs a signal handler that is due
                pass

    monkeypatch.setattr(Recorder, "hook", hook)
    with (
        pytest.raises(Interrupted if as_fesmj else KeyboardInterrupt),
        handled() if as_fesmj else nullcontext(),
    ):
        run_trial(spec(), persist=saving_to(folder), record_to=folder / ".rec")
    monkeypatch.setattr(Recorder, "hook", None)
    assert len(calls) > k, "the signal was sent"
    return TrialRecord.load(folder)


@pytest.mark.parametrize("loop", ["compiled", "python"])
def test_a_record_cut_by_a_signal_at_any_instant_holds_each_row_once(tmp_path, monkeypatch, loop):
    """Issue 18, case 4: SIGINT at each step of moving rows and writing a row group (through the
    recorder's hook) leaves a partial record whose rows are the uninterrupted run's first rows:
    time strictly increasing, nothing twice, nothing skipped."""
    monkeypatch.setattr(record_module, "ROW_GROUP", 300)
    with loop_environment(loop):
        full = run_trial(spec()).record.time
        seen = set()
        for k in range(14):
            part = interrupt_at(k, tmp_path / f"k{k}", monkeypatch, as_fesmj=k % 2 == 1)
            t = part.time
            assert part.meta["partial"] and 0 < len(t) <= len(full), k
            assert np.all(np.diff(t) > 0), f"time goes back after a signal at step {k}"
            np.testing.assert_array_equal(t, full[: len(t)], err_msg=f"signal at step {k}")
            seen.add(len(t))
            assert hidden_files(tmp_path / f"k{k}") == []
    assert len(seen) > 3  # the signal landed at different points of the record


def test_the_signal_test_finds_duplicates_when_signals_are_not_held(tmp_path, monkeypatch):
    """The check above can fail: with the bookkeeping open to signals, a SIGINT right after a row
    group was written leaves it in memory too, and the partial record holds it twice."""
    monkeypatch.setattr(record_module, "ROW_GROUP", 300)
    monkeypatch.setattr(record_module, "signals_held", nullcontext)
    with loop_environment("compiled"):
        stages: list[str] = []
        monkeypatch.setattr(Recorder, "hook", stages.append)
        run_trial(spec(), record_to=tmp_path / "probe" / ".rec")
        k = stages.index("written")
        t = interrupt_at(k, tmp_path / "k", monkeypatch, as_fesmj=False).time
    assert len(np.unique(t)) < len(t)


# ---------------------------------------------------------------- a full disk, I/O errors


def fail_writes(monkeypatch, after: int, error: int = errno.ENOSPC) -> None:
    """``ParquetWriter.write_table`` raises ``OSError(error)`` from its ``after+1``-th call."""
    calls = []
    original = pq.ParquetWriter.write_table

    def write_table(self, table, *args, **kwargs):
        calls.append(1)
        if len(calls) > after:
            raise OSError(error, os.strerror(error))
        return original(self, table, *args, **kwargs)

    monkeypatch.setattr(pq.ParquetWriter, "write_table", write_table)


@pytest.mark.parametrize("error", [errno.ENOSPC, errno.EIO])
def test_a_full_disk_is_one_typed_error_with_the_free_space_and_no_part_left(
    tmp_path, monkeypatch, error
):
    """Issue 18, case 6: the streamed part cannot be written: one OutputWriteError (not a
    ComponentError) naming the part and the free space; the part is removed, the partial record
    is saved and marked, with the error."""
    monkeypatch.setattr(record_module, "ROW_GROUP", 300)
    fail_writes(monkeypatch, after=1, error=error)
    folder = tmp_path / "t"
    with pytest.raises(OutputWriteError) as failed:
        run_trial(spec(), persist=saving_to(folder), record_to=folder / ".rec")
    assert not isinstance(failed.value, ComponentError) and failed.value.__cause__ is None
    assert ".rec.0." in failed.value.path and "MB free" in str(failed.value)
    assert os.strerror(error) in str(failed.value) and failed.value.free is not None
    assert hidden_files(folder) == []
    part = TrialRecord.load(folder)
    assert part.meta["partial"] and "OutputWriteError" in part.meta["error"]


def test_a_full_disk_in_a_cli_run_prints_one_error_and_exits_2(tmp_path, monkeypatch, capsys):
    fail_writes(monkeypatch, after=0)
    assert main([*RUN, "--duration", "10", "--rerun", "none", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("error") == 1 and "Traceback" not in err and "MB free" in err, err
    assert hidden_files(tmp_path) == []


def test_when_even_the_partial_record_cannot_be_saved_nothing_is_left(tmp_path, monkeypatch):
    """The disk stays full: the partial record cannot be written either; its files are removed
    and the trial's own error is the one raised."""
    monkeypatch.setattr(record_module, "ROW_GROUP", 300)
    fail_writes(monkeypatch, after=1)
    original = os.replace

    def no_rename(src, dst):
        if str(dst).endswith("record.json"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return original(src, dst)

    monkeypatch.setattr(os, "replace", no_rename)
    folder = tmp_path / "t"
    with pytest.raises(OutputWriteError, match=r"\.rec\.0\."):
        run_trial(spec(), persist=saving_to(folder), record_to=folder / ".rec")
    assert list(folder.iterdir()) == []


def test_a_save_that_fails_on_its_csv_removes_its_parquet_too(tmp_path, monkeypatch):
    record = TrialRecord({"time": np.arange(100) * 1e-3, "x": np.zeros(100)})

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(np, "savetxt", full)
    with pytest.raises(OutputWriteError, match=r"record\.csv: No space left on device; .* MB free"):
        record.save(tmp_path / "t")
    assert list((tmp_path / "t").iterdir()) == []


# ---------------------------------------------------------------- records that cannot be read


def saved(tmp_path: Path) -> Path:
    folder = tmp_path / "r"
    TrialRecord({"time": np.arange(3000) * 1e-3, "x": np.ones(3000)}).save(folder, csv=False)
    return folder


CORRUPTIONS = {
    "empty json": lambda f: (f / "record.json").write_text(""),
    "truncated json": lambda f: (f / "record.json").write_text(
        (f / "record.json").read_text()[:40]
    ),
    "json without its keys": lambda f: (f / "record.json").write_text('{"meta": {}}'),
    "json a list": lambda f: (f / "record.json").write_text("[1, 2]"),
    "json not UTF-8": lambda f: (f / "record.json").write_bytes(b'{"meta": "caf\xe9"}'),
    "events not pairs": lambda f: (f / "record.json").write_text(
        '{"meta": {}, "metrics": {}, "events": [1]}'
    ),
    "no json": lambda f: (f / "record.json").unlink(),
    "no parquet": lambda f: (f / "record.parquet").unlink(),
    "truncated parquet": lambda f: (f / "record.parquet").write_bytes(
        (f / "record.parquet").read_bytes()[:500]
    ),
    "empty parquet": lambda f: (f / "record.parquet").write_bytes(b""),
}


@pytest.mark.parametrize("case", sorted(CORRUPTIONS))
def test_a_record_that_cannot_be_read_is_one_record_error_naming_the_file(tmp_path, case):
    folder = saved(tmp_path)
    CORRUPTIONS[case](folder)
    with pytest.raises(RecordError) as bad:
        _ = TrialRecord.load(folder).time
    assert str(folder) in str(bad.value) and bad.value.problem


def test_a_missing_folder_and_an_unknown_column(tmp_path):
    with pytest.raises(RecordError, match="no such folder"):
        TrialRecord.load(tmp_path / "nowhere")
    (tmp_path / "file").write_text("")
    with pytest.raises(RecordError, match="not a folder"):
        TrialRecord.load(tmp_path / "file")
    record = TrialRecord.load(saved(tmp_path))
    with pytest.raises(RecordColumnError, match="no column 'nope'; its columns: time, x"):
        record["nope"]
    assert "nope" not in record.columns and record.columns.get("nope") is None  # a Mapping still


def test_a_row_group_corrupted_behind_a_whole_footer_is_a_record_error(tmp_path):
    folder = saved(tmp_path)
    data = bytearray((folder / "record.parquet").read_bytes())
    data[8:400] = b"\xff" * 392  # the first column chunk
    (folder / "record.parquet").write_bytes(bytes(data))
    with pytest.raises(RecordError, match="record.parquet"):
        _ = TrialRecord.load(folder).time


def test_the_folder_a_sigkill_left_is_a_record_error_and_the_next_run_cleans_it(tmp_path):
    """SIGKILL of a run while it streams: the folder holds a part without its footer and no
    record.json; loading it says so; the next run into the same folder takes over the lock (the
    system released it) and removes the part."""
    trial = tmp_path / "leg-tracking" / "r" / "rise-subject3-rl"
    cmd = [sys.executable, "-m", "fesmj.cli", *RUN, "--duration", "600", "--rerun", "none"]
    cmd += ["--name", "r"]
    proc = subprocess.Popen([*cmd, "--out", str(tmp_path)], stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while proc.poll() is None and time.monotonic() < deadline and not list(trial.glob(".rec*")):
        time.sleep(0.02)
    proc.kill()
    proc.wait()
    assert list(trial.glob(".record.0.*.parquet")) and not (trial / "record.json").exists()
    with pytest.raises(RecordError, match="never completed.*a run killed before it saved"):
        TrialRecord.load(trial)
    assert (
        main([*RUN, "--duration", "1", "--rerun", "none", "--out", str(tmp_path), "--name", "r"])
        == 0
    )
    assert hidden_files(tmp_path) == [] and TrialRecord.load(trial).n_rows() == 1000


# ---------------------------------------------------------------- calibrate --record


def test_calibrate_record_files_that_cannot_be_read_are_record_errors(tmp_path):
    header = "time,stim/quadriceps/command,sensor/knee_angle\n"
    rows = "0,1,0.5\n0.001,2,0.6\n"
    (tmp_path / "latin1.csv").write_bytes((header + rows + "note,caf\xe9,1\n").encode("latin-1"))
    with pytest.raises(RecordError, match=r"latin1\.csv: not UTF-8 text \(byte 0xe9"):
        load_record(tmp_path / "latin1.csv", ["quadriceps"], ["sensor/knee_angle"])
    pq.write_table(pa.table({"time": [0.0, 0.001]}), tmp_path / "lab.parquet")
    (tmp_path / "bad.parquet").write_bytes((tmp_path / "lab.parquet").read_bytes()[:-30])
    with pytest.raises(RecordError, match=r"bad\.parquet: not a readable Parquet file"):
        load_record(tmp_path / "bad.parquet", ["quadriceps"], [])
    (tmp_path / "bom.csv").write_bytes(b"\xef\xbb\xbf" + (header + rows).encode())
    target = load_record(tmp_path / "bom.csv", ["quadriceps"], ["sensor/knee_angle"])
    np.testing.assert_array_equal(target.time, [0.0, 0.001])  # a UTF-8 BOM (Excel) is fine


# ---------------------------------------------------------------- what a failed trial leaves


def test_a_trial_that_fails_leaves_its_partial_record_and_no_part_or_temporary(
    tmp_path, monkeypatch
):
    """Issue 18, case 5 (files): a part of the trial raises half-way: the partial record is
    saved and marked, no ``.record.*`` part and no ``.tmp`` file stays."""
    monkeypatch.setattr(record_module, "ROW_GROUP", 300)
    calls = []

    def boom(stage: str) -> None:
        calls.append(stage)
        if stage == "cleared" and len(calls) > 10:
            raise RuntimeError("a part failed")

    monkeypatch.setattr(Recorder, "hook", boom)
    folder = tmp_path / "t"
    with pytest.raises(ComponentError, match="a part failed"):
        run_trial(spec(), persist=saving_to(folder), record_to=folder / ".rec")
    monkeypatch.setattr(Recorder, "hook", None)
    assert hidden_files(tmp_path) == []
    record = TrialRecord.load(folder)
    assert record.meta["partial"] and np.all(np.diff(record.time) > 0)
    assert json.loads((folder / "record.json").read_text())["meta"]["run"] == "run-1"


def test_what_a_crashed_trial_left_is_removed_at_the_end_of_the_run(tmp_path, monkeypatch, caplog):
    """Issue 18, case 5 (files): a trial's process died half-way (its part, a CSV temporary and a
    ``record.parquet`` without its ``record.json`` left, as a ``kill -9`` of its worker leaves
    them): the run ends with none of them, saying what it removed."""
    import fesmj.experiment.runner as runner_module

    def crash(spec, persist=None, record_to=None, **kwargs):
        folder = Path(record_to).parent
        for name in (".record.0.1-2.parquet", ".record.csv.1-2.tmp", "record.parquet"):
            (folder / name).write_bytes(b"x" * 1000)
        raise RuntimeError("the worker died")

    monkeypatch.setattr(runner_module, "run_trial", crash)
    with caplog.at_level(logging.WARNING, logger="fesmj"), pytest.raises(RuntimeError):
        main([*RUN, "--duration", "1", "--rerun", "none", "--out", str(tmp_path), "--name", "r"])
    trial = tmp_path / "leg-tracking" / "r" / "rise-subject3-rl"
    assert list(trial.iterdir()) == [] and hidden_files(tmp_path) == []
    assert "removed what trials that did not end left" in caplog.text
    assert "rise-subject3-rl/.record.0.1-2.parquet" in caplog.text
