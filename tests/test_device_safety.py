"""The safety rules of fesmj.device (docs/device.md), each against the virtual RehaStim: the device
must receive the stop command (and pysciencemode read its acknowledgement) after an exception,
SIGINT, a missed deadline, a stale or out-of-range sensor, a lost acknowledgement and the end of
the protocol, and never a command above the comfort limit or faster than the ramp. The guard's
arithmetic is tested on a simulated clock."""

from __future__ import annotations

import math
import os
import signal
import sys
import time

import pytest

from fesmj.device.safety import CommandGuard
from fesmj.errors import DeviceError, SafetyStop
from fesmj.parts.controller import Controller
from tests.device_helpers import RIG, stimulator

LINUX = pytest.mark.skipif(
    sys.platform != "linux", reason="the virtual RehaStim serves on a Linux pseudo-terminal"
)
COMFORT = 60.0
BOUND = 1.0  # s from the fault to the device's stop: generous for a loaded 2-core machine


# ---------------------------------------------------------------- the guard, simulated clock


def test_guard_clips_to_comfort_ramps_and_rounds_down():
    guard = CommandGuard(["q"], [COMFORT], 126.0, 2.0, ramp_limit=100.0)
    assert guard.limit([500.0], 0.0) == [0.0]  # no time has passed: the ramp allows nothing yet
    guard.verify([0.0], 0.0)
    assert guard.limit([500.0], 0.1) == [10.0]  # 100 mA/s for 0.1 s
    guard.verify([10.0], 0.1)
    assert guard.limit([500.0], 0.155) == [14.0]  # 15.5 rounded down to the 2 mA step
    guard.verify([14.0], 0.155)
    assert guard.limit([500.0], 10.0) == [COMFORT]
    guard.verify([COMFORT], 10.0)
    assert guard.limit([3.0], 10.01) == [2.0]  # falls are never limited
    assert guard.limit([-5.0], 10.01) == [0.0]
    assert guard.counts["comfort_limited"] == 4 and guard.counts["ramp_limited"] == 3


def test_guard_refuses_what_must_not_be_sent():
    guard = CommandGuard(["q"], [COMFORT], 126.0, 1.0)
    with pytest.raises(SafetyStop, match="nan"):
        guard.limit([math.nan], 0.0)
    with pytest.raises(SafetyStop, match="not sent"):
        guard.verify([COMFORT + 1.0], 0.0)  # the last check before encoding
    with pytest.raises(SafetyStop, match="not sent"):
        guard.verify([-1.0], 0.0)
    assert guard.counts["refused"] == 3


def test_dry_run_decodes_what_would_be_sent():
    from fesmj.device.backend import SciencemodeStimulator

    backend = SciencemodeStimulator(
        stimulator(COMFORT), dry_run=True, step=2.0, clock=iter(range(100)).__next__
    )
    backend.start()
    assert backend.send([45.3]) == [44.0]
    assert backend.send([1000.0]) == [COMFORT]
    backend.stop("end")
    names = [name for _, name, _ in backend.log]
    assert names == [
        "InitChannelListMode",
        "StartChannelListMode",
        "StartChannelListMode",
        "StopChannelListMode",
    ]
    init = backend.log[0][2]
    assert init["main_interval"] == 33.0 and init["channels"] == (1,)
    assert backend.log[2][2]["channels"] == [{"mode": 0, "pulse_width": 300, "amplitude": 60}]


# ---------------------------------------------------------------- against the virtual device


class Steady(Controller):
    """40 mA on the quadriceps; calls ``fault()`` at tick ``at``."""

    name = "steady"
    outputs = ("quadriceps",)
    units = "mA"

    def __init__(self, at: int = -1, fault=None, command=lambda k: 40.0):
        self.at, self.fault, self.command, self.k, self.fault_time = at, fault, command, 0, None

    def law(self, t, readings):
        if self.k == self.at and self.fault is not None:
            self.fault_time = time.monotonic()
            self.fault()
        self.k += 1
        return [self.command(self.k)]


@pytest.fixture
def device():
    from fesmj.device.virtual import VirtualRehastim

    previous = sys.getswitchinterval()
    sys.setswitchinterval(0.0005)
    with VirtualRehastim() as dev:
        yield dev
    sys.setswitchinterval(previous)


def _run(device, controller, sources=None, duration=0.6, **options):
    from fesmj.device.backend import SciencemodeStimulator
    from fesmj.device.runner import CallableSource, RealTimeRunner

    sources = sources or {"knee_angle": CallableSource(lambda: 0.3)}
    options.setdefault("max_lateness", 0.5)  # only the deadline test is about timing
    with SciencemodeStimulator(
        stimulator(COMFORT), device.port, step=1.0, ack_timeout=0.2
    ) as backend:
        runner = RealTimeRunner(RIG, [controller], backend, sources, 0.02, duration, **options)
        try:
            runner.run()
            error = None
        except SafetyStop as exc:
            error = exc
    return runner, error


def _stopped(device, controller, runner, error, reason):
    starts = device.packets("StartChannelListMode")
    stops = device.packets("StopChannelListMode")
    assert starts and runner.stop_reason == reason
    assert (error is None) == (reason == "end") and (error is None or error.reason == reason)
    assert stops and stops[-1][0] > starts[-1][0] and device.state.mode == 0
    assert all(p.data[3] <= COMFORT for _, p in starts)
    assert runner.record is not None and runner.record.meta["realtime"]["stopped"] == reason
    since = controller.fault_time if controller.fault_time is not None else starts[-1][0]
    delay = stops[-1][0] - since
    print(f"{reason}: stop received {1000 * delay:.1f} ms after the fault")
    assert 0.0 <= delay < BOUND


@LINUX
def test_stop_at_the_end_of_the_protocol(device):
    controller = Steady()
    runner, error = _run(device, controller)
    _stopped(device, controller, runner, error, "end")


@LINUX
def test_stop_on_an_exception(device):
    def fail():
        raise RuntimeError("the controller broke")

    controller = Steady(at=5, fault=fail)
    runner, error = _run(device, controller)
    _stopped(device, controller, runner, error, "exception")
    assert "the controller broke" in str(error)


@LINUX
def test_stop_on_sigint(device):
    controller = Steady(at=5, fault=lambda: os.kill(os.getpid(), signal.SIGINT))
    runner, error = _run(device, controller)
    _stopped(device, controller, runner, error, "signal")


@LINUX
def test_stop_on_a_missed_deadline(device):
    controller = Steady(at=5, fault=lambda: time.sleep(1.5))  # a controller that hangs
    runner, error = _run(device, controller, max_lateness=0.2)
    _stopped(device, controller, runner, error, "deadline")
    stop_time = device.packets("StopChannelListMode")[-1][0]
    assert stop_time - controller.fault_time < 1.0  # stopped while it hung, by the monitor


@LINUX
def test_stop_on_a_stale_sensor(device):
    from fesmj.device.runner import CallableSource

    class Frozen(CallableSource):
        def __init__(self):
            self.n, self.stamp = 0, time.monotonic()

        def read(self):
            self.n += 1
            if self.n <= 5:
                self.stamp = time.monotonic()
            elif controller.fault_time is None:
                controller.fault_time = self.stamp
            return 0.3, self.stamp

    controller = Steady()
    runner, error = _run(device, controller, {"knee_angle": Frozen()}, max_sensor_age=0.05)
    _stopped(device, controller, runner, error, "sensor")
    assert "old" in str(error)


@LINUX
def test_stop_on_an_out_of_range_sensor(device):
    from fesmj.device.runner import CallableSource

    values = iter([0.3] * 5 + [4.0] * 100)
    controller = Steady()

    def angle():
        value = next(values)
        if value > 2 and controller.fault_time is None:
            controller.fault_time = time.monotonic()
        return value

    runner, error = _run(
        device,
        controller,
        {"knee_angle": CallableSource(angle)},
        sensor_ranges={"knee_angle": (-0.5, 2.0)},
    )
    _stopped(device, controller, runner, error, "sensor")
    assert "outside" in str(error)


@LINUX
def test_stop_on_a_lost_acknowledgement(device):
    controller = Steady(at=5, fault=lambda: device.drop_ack("StartChannelListMode"))
    runner, error = _run(device, controller)
    _stopped(device, controller, runner, error, "acknowledgement")


@LINUX
def test_no_command_above_comfort_or_faster_than_the_ramp(device):
    import random

    from fesmj.device.backend import SciencemodeStimulator

    rng = random.Random(5)
    ramp = 400.0  # mA/s
    with SciencemodeStimulator(
        stimulator(COMFORT), device.port, step=1.0, ramp_limit=ramp
    ) as backend:
        backend.start()
        for _ in range(60):
            backend.send([rng.choice([-20.0, 0.0, 30.0, 59.9, 60.0, 61.0, 130.0, 1e6])])
            time.sleep(0.005)
    received = [p.data[3] for _, p in device.packets("StartChannelListMode")]
    sent = backend.sent
    assert received == [int(v[0]) for _, v in sent]
    assert max(received) <= COMFORT and min(received) == 0
    assert backend.guard.counts["comfort_limited"] > 0 and backend.guard.counts["ramp_limited"] > 0
    for (t0, (a,)), (t1, (b,)) in zip(sent, sent[1:], strict=False):  # on the backend's clock
        assert b - a <= ramp * (t1 - t0) + 1e-9


@LINUX
def test_an_unconfirmed_stop_says_so(device):
    from fesmj.device.backend import SciencemodeStimulator

    backend = SciencemodeStimulator(stimulator(COMFORT), device.port, step=1.0, ack_timeout=0.2)
    backend.start()
    backend.send([20.0])
    device.close()  # the device is gone: nothing acknowledges the stop
    with pytest.raises(DeviceError, match="not confirmed"):
        backend.stop("end")
    backend.device.disconnect()
    backend.device.close_port()


@LINUX
def test_the_runner_streams_every_column_to_rerun(device, tmp_path):
    from fesmj.device.backend import SciencemodeStimulator
    from fesmj.device.runner import CallableSource, RealTimeRunner
    from fesmj.device.view import RealtimeView

    path = tmp_path / "lab.rrd"
    with SciencemodeStimulator(stimulator(COMFORT), device.port, step=1.0) as backend:
        runner = RealTimeRunner(
            RIG,
            [Steady()],
            backend,
            {"knee_angle": CallableSource(lambda: 0.3)},
            0.02,
            0.4,
            max_lateness=0.5,
        )
        runner.view = RealtimeView("save", path, runner.column_names())
        record = runner.run()
    assert list(record.columns) == runner.column_names()
    assert path.stat().st_size > 1000
