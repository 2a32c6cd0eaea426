"""SIGINT or SIGTERM to the main process of a multi-trial run (or SIGINT to its process group, a
terminal's Ctrl-C) ends it within seconds with 130 / 143, without a traceback, with no process left,
the finished trials saved and readable and the run and its unfinished trials marked partial; for
every executor."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from fesmj import TrialRecord

LEGS = ("subject1-rl", "subject2-rl", "subject3-rl")
CASES = [
    (executor, sig, target)
    for executor in ("serial", "process", "ray")
    for sig, target in (
        (signal.SIGINT, "process"),
        (signal.SIGTERM, "process"),
        (signal.SIGINT, "group"),
    )
]

#: The executors handle the signals whichever loop steps the trials; the Python loop keeps the
#: trials long enough for a signal to land while some still run (a two-minute fatigue-compensation
#: trial takes about 2.5 s in it on this machine, 0.45 s compiled).
SLOW_LOOP = ("--loop", "python")
#: s per trial. Whatever its length, the run's other trials are held (:data:`HOLD`) until the
#: signal lands, so the outcome does not depend on how long a trial takes against how soon the run
#: reacts (with free trials, all six had once finished by the time the signal took effect).
TRIAL_S = 10.0
ROWS = round(TRIAL_S * 1000)

#: ``sitecustomize`` of the run's processes (driver and workers, Ray's too): the first trial to
#: record a block runs free; every other trial, once it has recorded its first block, waits at the
#: next one (the signal check of :func:`fesmj.engine.checkpoint.flush`) until a signal ends it;
#: so when the free trial has finished, and the test signals, the others are under way.
#: (The driver's in-memory warm-up, :func:`fesmj.experiment.trial.prepare`, is left alone.)
HOLD = """
import os, sys, time, weakref
import fesmj.engine.checkpoint as checkpoint

_check, _blocks, _free = checkpoint.check_signals, weakref.WeakKeyDictionary(), weakref.WeakSet()
_decided = []


def _in(name, module):
    frame = sys._getframe(2)
    while frame is not None:
        if frame.f_code.co_name == name and frame.f_globals.get("__name__") == module:
            return True
        frame = frame.f_back
    return False


def check():
    _check()
    if _in("prepare", "fesmj.experiment.trial"):
        return
    sim = sys._getframe(1).f_locals["sim"]
    _blocks[sim] = _blocks.get(sim, 0) + 1
    if not _decided:
        _decided.append(True)
        try:
            os.close(os.open(os.environ["FESMJ_TEST_GATE"], os.O_CREAT | os.O_EXCL))
            _free.add(sim)
        except FileExistsError:
            pass
    if sim in _free or _blocks[sim] < 2:
        return
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:  # a signal raises Interrupted here
        time.sleep(0.02)


checkpoint.check_signals = check
"""


def descendants(pid: int) -> set[int]:
    """Every process whose ancestry includes ``pid`` (from /proc)."""
    parents: dict[int, int] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
            parents[int(stat.parent.name)] = int(fields[1])
        except (OSError, IndexError, ValueError):
            continue
    out, frontier = set(), {pid}
    while frontier:
        frontier = {child for child, parent in parents.items() if parent in frontier} - out
        out |= frontier
    return out


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def finished_records(folder: Path) -> list[Path]:
    out = []
    for path in folder.glob("*/record.json"):
        try:
            if not json.loads(path.read_text())["meta"].get("partial"):
                out.append(path.parent)
        except (OSError, ValueError, KeyError):
            continue
    return out


@pytest.mark.parametrize(
    "executor,sig,target", CASES, ids=[f"{e}-{signal.Signals(s).name}-{t}" for e, s, t in CASES]
)
def test_a_signal_ends_the_run_cleanly_and_keeps_what_finished(tmp_path, executor, sig, target):
    """Six trials of TRIAL_S on two workers, the signal once the first has finished: the others
    are still under way (held by :data:`HOLD` until the signal lands)."""
    cmd = [
        sys.executable,
        "-m",
        "fesmj.cli",
        "run",
        "leg-fatigue-2min",
        "--duration",
        f"{TRIAL_S:g}",
        "--rerun",
        "none",
        "--no-progress",
        "--out",
        str(tmp_path),
        "--name",
        "r",
        "--executor",
        executor,
        "--workers",
        "2",
        *SLOW_LOOP,
    ]
    cmd += [a for leg in LEGS for a in ("--participant", leg)]
    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(HOLD)
    path = os.pathsep.join(p for p in (str(hook), os.environ.get("PYTHONPATH")) if p)
    env = os.environ | {"PYTHONPATH": path, "FESMJ_TEST_GATE": str(tmp_path / "free")}
    out_dir = tmp_path / "out"
    cmd[cmd.index("--out") + 1] = str(out_dir)
    proc = subprocess.Popen(
        cmd,
        start_new_session=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    folder = out_dir / "leg-fatigue-2min" / "r"
    deadline = time.monotonic() + 90
    while not finished_records(folder) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert proc.poll() is None, f"the run ended before the signal: {proc.communicate()}"
    family = descendants(proc.pid)
    (os.killpg if target == "group" else os.kill)(proc.pid, sig)
    t0 = time.monotonic()
    out, err = proc.communicate(timeout=60)
    elapsed = time.monotonic() - t0
    assert proc.returncode == 128 + sig, err
    assert "Traceback" not in err and "Traceback" not in out, err
    assert elapsed < 10.0, f"took {elapsed:.1f} s to stop"
    time.sleep(0.5)
    assert not [p for p in family if alive(p)], "processes left behind"
    assert f"interrupted by {signal.Signals(sig).name}" in err
    metrics = json.loads((folder / "metrics.json").read_text())
    assert metrics["partial"] is True and metrics["interrupted_by"] == signal.Signals(sig).name
    assert len(metrics["trials"]) == 1 and not metrics["failed"]  # the free trial finished
    if executor != "serial":  # the other worker's trial was held from the start: stopped part-way
        assert metrics["unfinished"]
    for trial in metrics["trials"]:
        record = TrialRecord.load(folder / trial)  # finished: complete and readable
        assert not record.meta["partial"] and len(record.time) == ROWS
    for trial in metrics["unfinished"]:
        record = TrialRecord.load(folder / trial)  # stopped part-way: marked partial
        assert record.meta["partial"] and 0 < len(record.time) < ROWS
    assert not list(folder.glob("**/*.tmp"))


@pytest.mark.parametrize("executor", ["process", "ray"])
def test_an_interrupted_sweep_writes_the_rows_that_finished(tmp_path, executor):
    """SIGTERM to a sweep's main process: exit 143, the finished rows written, no process left
    (12 jobs on 2 workers: the pool's and Ray's chunked tasks, four per worker)."""
    values = ",".join(f"{1.0 + 0.2 * i:.1f}" for i in range(12))
    cmd = [
        sys.executable,
        "-m",
        "fesmj.cli",
        "sweep",
        "leg-fatigue-2min",
        "--duration",
        "120",
        "--controller",
        "pd",
        "--participant",
        "subject1-rl",
        "--set",
        f"pd.kp={values}",
        "--executor",
        executor,
        "--workers",
        "2",
        "--out",
        str(tmp_path),
        *SLOW_LOOP,
    ]
    proc = subprocess.Popen(
        cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )
    lines: list[str] = []

    def read() -> None:
        for line in proc.stderr:
            lines.append(line)

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    deadline = time.monotonic() + 120
    while (
        proc.poll() is None
        and time.monotonic() < deadline
        and not any("jobs done" in line for line in lines)
    ):
        time.sleep(0.05)  # stop the sweep once its first job has finished
    family = descendants(proc.pid)
    os.kill(proc.pid, signal.SIGTERM)
    proc.wait(timeout=60)
    reader.join(timeout=10)
    err = "".join(lines)
    assert proc.returncode == 143 and "Traceback" not in err, err
    assert "interrupted by SIGTERM" in err and "jobs finished" in err
    rows = (tmp_path / "sweep.csv").read_text().splitlines()
    assert 2 <= len(rows) < 13 and rows[0].startswith(
        "scenario,participant,pd.kp"
    )  # header + finished rows
    time.sleep(1.0)  # Ray reaps its idle workers a moment after the driver ends
    assert not [p for p in family if alive(p)], "processes left behind"


def test_ctrl_c_in_a_single_trial_keeps_its_partial_record(tmp_path):
    """Ctrl-C (SIGINT to the terminal's process group) in a one-trial run: exit 130, one line saying
    what was interrupted and where the partial record is, the record marked partial up to the
    moment it stopped, no traceback, no temporary file."""
    cmd = [
        sys.executable,
        "-m",
        "fesmj.cli",
        "run",
        "leg-fatigue-2min",
        "--controller",
        "pd",
        "--participant",
        "subject1-rl",
        "--rerun",
        "none",
        "--no-progress",
        "--no-figures",
        "--out",
        str(tmp_path),
        "--name",
        "r",
        *SLOW_LOOP,
    ]
    proc = subprocess.Popen(
        cmd, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    parts = tmp_path / "leg-fatigue-2min" / "r" / "pd-subject1-rl"
    deadline = time.monotonic() + 60
    while (
        proc.poll() is None
        and time.monotonic() < deadline
        and not list(parts.glob(".record.*.parquet"))
    ):
        time.sleep(0.05)  # the trial has streamed its first row group: it is under way
    os.killpg(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "Traceback" not in err + out, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert (
        len(lines) == 1 and "interrupted by SIGINT" in lines[0] and str(parts.parent) in lines[0]
    ), err
    record = TrialRecord.load(parts)
    assert record.meta["partial"] and record.meta["error"] == "interrupted by SIGINT"
    assert 0 < record.meta["time_s"] < 120 and len(record.time) == round(
        record.meta["time_s"] * 1000
    )
    assert json.loads((parts.parent / "metrics.json").read_text())["unfinished"] == [
        "pd-subject1-rl"
    ]
    assert not [
        p for p in tmp_path.glob("**/*") if p.name.endswith(".tmp") or p.name.startswith(".record")
    ]


def test_a_signal_python_dropped_is_raised_at_the_next_check(capfd):
    """A signal landing inside a weakref callback (as inside the import system's module-lock
    callbacks, seen once in CI: the run went on and exited 0): Python drops the raised exception, so
    the interruption stays undelivered and :func:`fesmj.interrupts.check` (every recorded block,
    between jobs) raises it; Python's "Exception ignored" print of it is silenced."""
    import weakref

    from fesmj.interrupts import Interrupted, check, handled, interrupt_of

    class Thing:
        pass

    with handled():
        check()  # nothing received: nothing raised
        thing = Thing()
        ref = weakref.ref(thing, lambda _: (os.kill(os.getpid(), signal.SIGTERM), time.sleep(0.5)))
        del thing  # the handler raises inside the callback
        with pytest.raises(Interrupted) as stop:
            check()
        assert stop.value.code == 143 and ref() is None
        check()  # raised once, not again
    with handled():  # (a second signal would end the process)
        with pytest.raises(Interrupted) as stop:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.5)
        assert interrupt_of(stop.value) is stop.value
        check()  # delivered normally: check does not repeat it
    assert "Exception ignored" not in capfd.readouterr().err


def test_an_interruption_python_wrapped_in_another_error_is_still_an_interruption():
    """A signal landing while a class is created (a descriptor's ``__set_name__``, as when it lands
    while matplotlib is first imported for a trial's figure) reaches the trial as the
    ``RuntimeError`` Python wraps it in; the run must still see the interruption (it once recorded
    the trial as failed with "Error calling __set_name__ ...")."""
    from fesmj.interrupts import Interrupted, interrupt_of

    class Signalled:
        def __set_name__(self, owner, name):
            raise Interrupted(signal.SIGINT)

    with pytest.raises(RuntimeError) as wrapped:
        type("Owner", (), {"format": Signalled()})
    stop = interrupt_of(wrapped.value)
    assert isinstance(stop, Interrupted) and stop.code == 130
    assert interrupt_of(RuntimeError("a plain failure")) is None
