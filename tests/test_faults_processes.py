"""Faults of processes and servers (issue 18): a worker killed with SIGKILL or a trial that raises
fails that trial alone (the others finish, ``metrics.json`` lists finished, failed with the cause
and not-run trials, exit status 3, no traceback), ``--fail-fast`` stops at the first; a local Ray
instance listens on the loopback only; the web viewer's server ends with the run however it ends
and takes free ports of its own; ``--bind`` is checked up front; work is bounded (a simulation's
run and step, a sweep's size, ``--workers``)."""

from __future__ import annotations

import json
import logging
import os
import shutil
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from fesmj import ParameterError
from fesmj.cli import main
from fesmj.errors import TrialsFailedError, WorkerLostError, WorkLimitError
from fesmj.experiment import registry
from fesmj.experiment.executors import make_executor
from fesmj.experiment.report import Report
from fesmj.experiment.scenario import RunOptions, Scenario, Task
from fesmj.experiment.sweep import parse_setting, run_sweep
from fesmj.interrupts import Interrupted, handled
from fesmj.view import viewer

from .test_trials import spec

EXECUTORS = ("serial", "process", "ray")


def _job(item: int) -> int:
    """Item 2 raises, item 4 (in a worker process) kills the process running it."""
    if item == 2:
        raise ValueError("item two is bad")
    if item == 4 and os.environ.get("I18_IN_DRIVER") != str(os.getpid()):
        os.kill(os.getpid(), signal.SIGKILL)
    return item * 10


def _needs(kind: str) -> None:
    if kind == "ray":
        pytest.importorskip("ray")


@pytest.mark.parametrize("kind", EXECUTORS)
def test_an_executor_goes_on_past_a_failed_item(kind, monkeypatch):
    """Every backend: the item that raised and the one whose worker died go to ``on_error`` (with
    the cause), every other item's result comes back; without ``on_error`` the first failure is
    raised, as before."""
    _needs(kind)
    monkeypatch.setenv("I18_IN_DRIVER", str(os.getpid()))  # the serial executor runs item 4 here
    executor = make_executor(kind, 2)
    errors: dict[int, BaseException] = {}
    results: dict[int, int] = {}
    out = executor.map(
        _job, list(range(7)), on_result=results.__setitem__, on_error=errors.__setitem__
    )
    assert isinstance(errors.pop(2), ValueError)
    if kind != "serial":
        lost = errors.pop(4)
        assert isinstance(lost, WorkerLostError) and lost.pid and lost.pid != os.getpid()
        assert "SIGKILL" in str(lost) or kind == "ray"
    assert not errors
    expected = {i: i * 10 for i in range(7) if i != 2 and (i != 4 or kind == "serial")}
    assert results == expected and [out[i] for i in expected] == list(expected.values())
    with pytest.raises(ValueError, match="item two is bad"):
        executor.map(_job, [0, 1, 2, 3])


def _interrupt_own_worker(item):
    """A job whose worker gets SIGINT, as the whole process group does from a terminal's Ctrl-C
    (sent to the worker alone, so the test's own process is not interrupted)."""
    if item == 1:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(5.0)
    return item


def test_a_worker_ended_by_sigint_interrupts_the_map():
    """Ctrl-C reaches the workers with the driver; a worker that ends by SIGINT stops the map with
    ``KeyboardInterrupt`` (``Interrupted`` inside ``handled()``) rather than failing one trial and
    going on, so Ctrl-C stops a test session even when the driver's own ``KeyboardInterrupt`` was
    dropped by Python (raised in a finalizer)."""
    with pytest.raises(KeyboardInterrupt):
        make_executor("process", 2).map(_interrupt_own_worker, list(range(4)), on_error=print)
    with handled(), pytest.raises(Interrupted) as stopped:
        make_executor("process", 2).map(_interrupt_own_worker, list(range(4)), on_error=print)
    assert stopped.value.code == 130


def _kill_own_worker(item, runner):
    """A Task job that kills the worker process running it (``kill -9`` from inside, so the test
    does not depend on when a signal from outside lands)."""
    os.kill(os.getpid(), signal.SIGKILL)


def _scenario(jobs) -> Scenario:
    return Scenario(
        name="faults",
        summary="test",
        paper="none",
        controllers=("rise",),
        default_controller="rise",
        plan=lambda options: list(jobs),
        report=lambda results, options: Report(),
    )


def _options(tmp_path, executor, **changes) -> RunOptions:
    return RunOptions(
        out=tmp_path, executor=executor, workers=2, progress=False, figures=False, **changes
    )


@pytest.mark.parametrize("kind", ["process", "ray"])
def test_a_killed_worker_is_a_failed_trial_not_a_failed_run(kind, tmp_path, monkeypatch, capsys):
    """Five trials on two workers, one job's worker killed with SIGKILL: the four others finish
    and are saved, ``metrics.json`` lists them, the failed one with its cause, and the command
    exits 3 with one error line, no traceback, no part or temporary file left."""
    _needs(kind)
    jobs = [spec(f"t{i}", duration=0.3) for i in range(4)]
    jobs.insert(2, Task(_kill_own_worker, None))
    monkeypatch.setattr("fesmj.cli._scenario", lambda name: _scenario(jobs))
    argv = ["run", "faults", "--out", str(tmp_path), "--executor", kind, "--workers", "2"]
    code = main([*argv, "--rerun", "none", "--no-progress", "--no-figures"])
    err = capsys.readouterr().err
    assert code == 3 and "Traceback" not in err, err
    assert "fesmj: error: faults: 1 trial failed, first job 2: WorkerLostError" in err
    folder = tmp_path / "faults" / "latest"
    metrics = json.loads((folder / "metrics.json").read_text())
    assert metrics["partial"] is True and sorted(metrics["trials"]) == ["t0", "t1", "t2", "t3"]
    assert list(metrics["failed"]) == ["job 2"] and "WorkerLostError" in metrics["failed"]["job 2"]
    assert metrics["not_started"] == [] and "interrupted_by" not in metrics
    assert not [p for p in folder.glob("**/*") if p.name.endswith(".tmp") or ".record." in p.name]


@pytest.mark.parametrize("kind", ["serial", "process"])
def test_a_trial_that_raises_fails_alone(kind, tmp_path):
    """One trial of four raises (a participant that does not exist): the three others are saved
    and listed, the failed one with the error's type and message, then TrialsFailedError."""
    jobs = [spec("a", duration=0.3), spec("bad", participant="nobody"), spec("c", duration=0.3)]
    jobs.append(spec("d", duration=0.3))
    with pytest.raises(TrialsFailedError) as info:
        _scenario(jobs).run(_options(tmp_path, kind))
    assert info.value.exit_status == 3 and list(info.value.failed) == ["bad"]
    metrics = json.loads((tmp_path / "faults" / "latest" / "metrics.json").read_text())
    assert sorted(metrics["trials"]) == ["a", "c", "d"] and metrics["unfinished"] == []
    assert metrics["failed"]["bad"].startswith("UnknownNameError: unknown participant")


def test_fail_fast_stops_at_the_first_failure_and_lists_the_rest_as_not_run(tmp_path):
    jobs = [spec("a", duration=0.3), spec("bad", participant="nobody"), spec("c", duration=0.3)]
    with pytest.raises(TrialsFailedError) as info:
        _scenario(jobs).run(_options(tmp_path, "serial", fail_fast=True))
    assert info.value.not_run == ["c"]
    metrics = json.loads((tmp_path / "faults" / "latest" / "metrics.json").read_text())
    assert list(metrics["trials"]) == ["a"] and list(metrics["failed"]) == ["bad"]
    assert metrics["not_started"] == ["c"]


def test_a_sweep_with_a_failed_job_writes_every_row_and_says_why(tmp_path):
    scenario = registry.table("scenario")["leg-tracking"]
    options = RunOptions(
        participants=("subject1-rl",), duration=0.5, executor="process", workers=2, progress=False
    )
    settings = dict([parse_setting("rise.ks=10,-1,12")])  # -1: refused when the trial builds
    with pytest.raises(TrialsFailedError, match="ks"):
        run_sweep(scenario, options, settings, out=tmp_path)
    rows = (tmp_path / "sweep.csv").read_text().splitlines()
    assert len(rows) == 4 and "error" in rows[0] and "ParameterError" in rows[2]


LISTENERS = textwrap.dedent(
    """
    import json, os, psutil
    from fesmj.experiment.executors import make_executor
    executor = make_executor("ray", 2)
    assert executor.map(abs, [-1, -2, -3]) == [1, 2, 3]
    me = psutil.Process()
    family = {p.pid for p in me.children(recursive=True)} | {me.pid}
    found = [
        [c.laddr.ip, c.laddr.port, psutil.Process(c.pid).name()]
        for c in psutil.net_connections("inet")
        if c.status == psutil.CONN_LISTEN and c.pid in family
    ]
    print(json.dumps({"listeners": found, "pids": sorted(family)}))
    """
)


def _loopback(ip: str) -> bool:
    import ipaddress

    address = ipaddress.ip_address(ip)
    mapped = getattr(address, "ipv4_mapped", None)
    return (mapped or address).is_loopback


def test_a_local_ray_instance_listens_on_the_loopback_only():
    """Every socket the local Ray instance's processes (GCS, raylet, workers, agents) listen on is
    on 127.0.0.1: none on 0.0.0.0, ``::`` or the machine's address (Ray has no authentication);
    checked with psutil for the driver's process tree and with ``ss -ltn`` for the same ports."""
    pytest.importorskip("ray")
    pytest.importorskip("psutil")
    done = subprocess.run(
        [sys.executable, "-c", LISTENERS], capture_output=True, text=True, timeout=180
    )
    assert done.returncode == 0, done.stderr
    listeners = json.loads(done.stdout.strip().splitlines()[-1])["listeners"]
    names = {name for _, _, name in listeners}
    assert {"gcs_server", "raylet"} <= names, listeners
    assert all(_loopback(ip) for ip, _, _ in listeners), listeners


def test_ss_sees_nothing_of_ray_on_every_interface():
    """The same through ``ss -ltnp`` while a Ray executor is up in a child process."""
    pytest.importorskip("ray")
    pytest.importorskip("psutil")
    if shutil.which("ss") is None:
        pytest.skip("no ss")
    script = LISTENERS + "import subprocess\nprint(subprocess.run(['ss', '-ltnpH'], "
    script += "capture_output=True, text=True).stdout)\n"
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=180
    )
    assert done.returncode == 0, done.stderr
    first, table = done.stdout.split("\n", 1)
    pids = json.loads(first)["pids"]
    ours = [line.split() for line in table.splitlines() if any(f"pid={p}," in line for p in pids)]
    assert ours, table
    for fields in ours:  # State Recv-Q Send-Q Local:Port Peer:Port Process
        assert not fields[3].startswith(("*:", "0.0.0.0:", "[::]:")), fields


def test_bind_is_checked_up_front(capsys):
    assert viewer.parse_bind("127.0.0.1") == ("127.0.0.1", None)
    assert viewer.parse_bind("127.0.0.1:9876") == ("127.0.0.1", 9876)
    assert viewer.parse_bind("0.0.0.0") == ("0.0.0.0", None)
    for bad in ("not-an-address", "127.0.0.1:0", "127.0.0.1:99999", "1.2.3.4.5", "203.0.113.77"):
        with pytest.raises(ParameterError, match="--bind"):
            viewer.parse_bind(bad)
    start = time.monotonic()
    code = main(["run", "leg-tracking", "--rerun", "web", "--bind", "not-an-address"])
    err = capsys.readouterr().err
    assert code == 2 and "--bind" in err and "serving" not in err and "Traceback" not in err
    assert time.monotonic() - start < 60  # (an error up front, not a wait for ever)


#: A stand-in for ``rerun --serve-web``: listens on the --port and --web-viewer-port it is given,
#: writes its pid and the ports to the file named by $I18_SERVER, then serves for ever.
FAKE_SERVER = textwrap.dedent(
    """
    import os, socket, sys, time
    args = sys.argv[1:]
    host = args[args.index("--bind") + 1]
    ports = [int(args[args.index(f) + 1]) for f in ("--port", "--web-viewer-port") if f in args]
    socks = []
    for port in ports:
        s = socket.socket()
        s.bind((host, port))
        s.listen()
        socks.append(s)
    with open(os.environ["I18_SERVER"], "w") as f:
        f.write(" ".join(map(str, [os.getpid(), *ports])))
    while True:
        time.sleep(1)
    """
)

RUN_WITH_SERVER = textwrap.dedent(
    """
    import os, signal, sys, time
    from fesmj.interrupts import handled
    from fesmj.view import viewer
    viewer.rerun_executable = lambda: sys.argv[2]

    class Rec:
        def connect_grpc(self, url, default_blueprint=None):
            pass

    with handled():
        viewer.web_viewer("127.0.0.1").connect(Rec(), None)
        how = sys.argv[1]
        if how == "crash":
            raise RuntimeError("a crash")
        if how in ("SIGINT", "SIGTERM"):
            os.kill(os.getpid(), getattr(signal, how))
        time.sleep(60)
    """
)


def _gone(pid: int, within: float = 10.0) -> bool:
    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            return True
        if state == "Z":
            return True
        time.sleep(0.05)
    return False


@pytest.mark.parametrize("how", ["SIGINT", "SIGTERM", "crash", "SIGKILL"])
def test_the_web_viewer_server_ends_with_the_run(how, tmp_path):
    """The ``--serve-web`` child ends when the run ends: on SIGINT and SIGTERM (the interruption
    ends the run, atexit kills the server's group), a crash, and SIGKILL of the run (the
    parent-death signal). It listened on free ports, not on 9876/9090."""
    fake = tmp_path / "rerun"
    fake.write_text(f"#!{sys.executable}\n{FAKE_SERVER}")
    fake.chmod(0o755)
    info = tmp_path / "server"
    run = subprocess.Popen(
        [sys.executable, "-c", RUN_WITH_SERVER, how, str(fake)],
        env=os.environ | {"I18_SERVER": str(info)},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    deadline = time.monotonic() + 30
    while not info.is_file() or not info.read_text().strip():
        assert time.monotonic() < deadline, run.communicate(timeout=30)
        time.sleep(0.05)
    pid, grpc, web = map(int, info.read_text().split())
    assert {grpc, web}.isdisjoint({9876, 9090}) and grpc != web
    if how == "SIGKILL":
        run.kill()
    run.communicate(timeout=30)
    assert _gone(pid), f"the server {pid} outlived the run ({how})"


def test_a_viewer_never_reuses_a_listener_it_did_not_start(tmp_path, monkeypatch):
    """Something already listens on a port: a viewer that was not told that port starts its own
    server on another, free one; told it (``--bind 127.0.0.1:PORT``), it uses that listener."""
    fake = tmp_path / "rerun"
    fake.write_text(f"#!{sys.executable}\n{FAKE_SERVER}")
    fake.chmod(0o755)
    monkeypatch.setattr(viewer, "rerun_executable", lambda: str(fake))
    monkeypatch.setenv("I18_SERVER", str(tmp_path / "server"))
    with socket.socket() as stranger:
        stranger.bind(("127.0.0.1", 0))
        stranger.listen()
        port = stranger.getsockname()[1]
        native = viewer.NativeViewer("127.0.0.1").start()
        web = viewer.WebViewer("127.0.0.1")
        web._start()
        try:
            assert native.proc is not None and native.port != port
            assert web.serving() and port not in (web.grpc_port, web.web_port)
            assert viewer.NativeViewer(f"127.0.0.1:{port}").start().proc is None  # named: reused
            assert viewer.WebViewer(f"127.0.0.1:{port}").grpc_port == port
        finally:
            web.stop()
            native.proc.kill()
            native.proc.wait()


def test_work_is_bounded(caplog):
    """``Simulation.run`` and ``step`` share TrialSpec's six-hour limit; a sweep's size is checked
    before its specs are built (``--max-jobs`` raises the limit); ``--workers`` is capped at a
    multiple of the cores and at the jobs, with a warning."""
    from fesmj.experiment.trial import build_simulation

    sim = build_simulation(spec(duration=0.1))
    for bad in (1e12, 6 * 3600.0 + 1):
        with pytest.raises(ParameterError, match="'duration'"):
            sim.run(bad)
    with pytest.raises(ParameterError, match="'n'"):
        sim.step(10**12)
    scenario = registry.table("scenario")["leg-tracking"]
    options = RunOptions(participants=("subject1-rl",), duration=1.0)
    values = ",".join(str(10 + i / 1000) for i in range(3000))
    settings = dict([parse_setting(f"rise.ks={values}"), parse_setting(f"rise.beta={values}")])
    start = time.monotonic()
    with pytest.raises(WorkLimitError, match="9,000,000 jobs .* --max-jobs"):
        run_sweep(scenario, options, settings)
    assert time.monotonic() - start < 30  # refused before 9 M specs are built
    with caplog.at_level(logging.WARNING, logger="fesmj"):
        assert make_executor("process", 100_000).workers == 4 * (os.cpu_count() or 1)
        assert make_executor("process", 100_000, jobs=3).workers == 3
    assert "--workers 100000" in caplog.text


def test_sweep_limits_on_the_command_line(tmp_path, capsys):
    values = ",".join(str(10 + i) for i in range(50))
    argv = ["sweep", "leg-tracking", "--participant", "subject1-rl", "--set", f"rise.ks={values}"]
    argv += ["--set", f"rise.beta={values}", "--out", str(tmp_path), "--max-jobs", "2000"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "2,500 jobs" in err and "--max-jobs" in err and "Traceback" not in err
