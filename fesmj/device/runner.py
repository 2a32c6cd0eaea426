"""A real-time runner: a control stack against a rig, paced by the wall clock.

:class:`RealTimeRunner` runs fesmj controllers (bound to the rig's model for their sensor
indices, as in a simulation) every ``period`` s of ``time.monotonic``: it sleeps until
``spin`` s before the deadline (``time.sleep``, which on Linux overshoots by 0.05-1 ms under
load) and then busy-waits to the deadline, reads every sensor through its :class:`Source`, runs
the controllers, and sends their stimulation outputs to a
:class:`~fesmj.device.backend.SciencemodeStimulator`. A tick that starts more than one period
late is an overrun: counted, recorded, and the ticks it missed are skipped (never run in a burst).

Safety (``docs/device.md``): stimulation is stopped, the stop confirmed, and
:class:`~fesmj.errors.SafetyStop` raised on any exception, on SIGINT/SIGTERM
(:mod:`fesmj.interrupts`),
when a tick is later than ``max_lateness`` s or ``max_overruns`` overruns are exceeded (a monitor
thread stops stimulation when a tick has not *finished* ``max_lateness`` s after its deadline, so
a hanging controller or sensor read is stopped too), when a
sensor's sample is older than ``max_sensor_age`` s or outside its ``sensor_ranges``, on a lost
acknowledgement (the backend), and at the end of the protocol (``duration``).

``view``: a :class:`~fesmj.device.view.RealtimeView` (Rerun, live or saved) gets every row as the
loop runs (built from :meth:`RealTimeRunner.column_names`). The record is a
:class:`~fesmj.engine.record.TrialRecord`: ``time`` (s since the start),
``wall_time`` (s, Unix), ``sensor/<name>``, ``controller/<name>/<signal>``,
``stim/<channel>/command`` (what the controller asked), ``stim/<channel>/sent`` (what was sent),
``loop/lateness`` (s the tick started after its deadline), ``loop/compute`` (s from the tick to
the device's acknowledgement), ``loop/overrun`` (1 at an overrun).
"""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Protocol

import numpy as np

from fesmj import interrupts
from fesmj.device.backend import SciencemodeStimulator
from fesmj.engine.record import TrialRecord
from fesmj.errors import ParameterError, SafetyStop, positive
from fesmj.interrupts import Interrupted
from fesmj.parts.controller import Controller
from fesmj.rig.rig import Rig


class Source(Protocol):
    """A sensor: :meth:`read` returns ``(value, time)``, the value in SI units and the
    ``time.monotonic`` time it was sampled."""

    def read(self) -> tuple[float, float]: ...


class CallableSource:
    """Any function returning the value now (sampled when called)."""

    def __init__(self, fn: Callable[[], float]):
        self.fn = fn

    def read(self) -> tuple[float, float]:
        return float(self.fn()), time.monotonic()


class LineSource:
    """The virtual participant's sensor stream (``fesmj device serve``: TCP on 127.0.0.1, a header
    ``# time_s <sensor> ...``, then lines of numbers), or an encoder that writes lines the same
    way. :meth:`source` gives one :class:`Source` per sensor, sampled when its latest line
    arrived."""

    def __init__(self, port: int, host: str = "127.0.0.1", timeout: float = 5.0):
        self.sock = socket.create_connection((host, port), timeout=timeout)
        self.sock.setblocking(False)
        self._buffer = b""
        self.names: list[str] = []
        self.values: list[float] = []
        self.stamp = -float("inf")
        deadline = time.monotonic() + timeout
        while not self.names or not self.values:
            self.poll()
            if time.monotonic() > deadline:
                raise ParameterError(
                    "sensor port", port, "a stream that sends a header and samples"
                )
            time.sleep(0.001)

    def poll(self) -> None:
        try:
            while True:
                chunk = self.sock.recv(65536)
                if not chunk:
                    break
                self._buffer += chunk
        except BlockingIOError:
            pass
        *lines, self._buffer = self._buffer.split(b"\n")
        for line in lines:
            text = line.decode()
            if text.startswith("#"):
                self.names = text[1:].split()[1:]
            elif text.strip():
                self.values, self.stamp = [float(v) for v in text.split()[1:]], time.monotonic()

    def source(self, name: str) -> Source:
        return _Column(self, self.names.index(name))

    def close(self) -> None:
        self.sock.close()


class _Column:
    def __init__(self, stream: LineSource, index: int):
        self.stream, self.index = stream, index

    def read(self) -> tuple[float, float]:
        self.stream.poll()
        return self.stream.values[self.index], self.stream.stamp


class RealTimeRunner:
    """Run ``controllers`` on ``rig`` every ``period`` s for ``duration`` s through ``backend``
    with ``sources`` (sensor name -> :class:`Source`); see the module docstring."""

    def __init__(
        self,
        rig: str,
        controllers: Sequence[Controller],
        backend: SciencemodeStimulator,
        sources: Mapping[str, Source],
        period: float,
        duration: float,
        *,
        max_lateness: float | None = None,
        max_overruns: int = 10,
        max_sensor_age: float = 0.05,
        sensor_ranges: Mapping[str, tuple[float, float]] | None = None,
        spin: float = 0.001,
        view=None,
    ):
        self.rig = Rig(rig)
        self.period, self.duration = positive("period", period), positive("duration", duration)
        self.controllers, self.backend, self.sources = list(controllers), backend, dict(sources)
        channels = list(backend.stimulator.channels)
        for c in self.controllers:
            c.bind(self.rig, period)
            for o in c.outputs:
                if o not in channels:
                    raise ParameterError(f"controller '{c.name}' output", o, f"one of {channels}")
        self.channels = channels
        self.max_lateness = (
            3.0 * period if max_lateness is None else positive("max_lateness", max_lateness)
        )
        self.max_overruns, self.max_sensor_age, self.spin = max_overruns, max_sensor_age, spin
        self.sensor_ranges = dict(sensor_ranges or {})
        self.view = view  # a RealtimeView (fesmj.device.view), or None
        self.overruns = 0
        self.stop_reason: str | None = None
        self.monitor_stop: str | None = None
        self._tick_start, self._running = 0.0, False

    def _readings(self, now: float) -> list[float]:
        readings = [0.0] * len(self.rig.sensor_names)
        for name, src in self.sources.items():
            value, stamp = src.read()
            if now - stamp > self.max_sensor_age:
                raise SafetyStop(
                    "sensor",
                    f"'{name}' is {now - stamp:.3f} s old (limit {self.max_sensor_age:g} s)",
                )
            low, high = self.sensor_ranges.get(name, (-np.inf, np.inf))
            if not low <= value <= high:
                raise SafetyStop("sensor", f"'{name}' = {value:g} outside [{low:g}, {high:g}]")
            readings[self.rig.sensor_index(name)] = value
        return readings

    def _wait(self, deadline: float) -> None:
        rest = deadline - time.monotonic() - self.spin
        if rest > 0:
            time.sleep(rest)
        while time.monotonic() < deadline:
            pass

    def run(self) -> TrialRecord:
        """Run the protocol; the record also when a safety rule stopped it (``meta["stopped"]``:
        the reason, then :class:`SafetyStop` is raised after the record is returned through
        ``self.record``)."""
        rows: list[list[float]] = []
        self.record = None
        self.backend.start()
        t0 = time.monotonic()
        self._tick_start, self._running = t0, True
        monitor = threading.Thread(target=self._monitor, name="deadline-monitor", daemon=True)
        monitor.start()
        error: SafetyStop | None = None
        try:
            with interrupts.handled():
                self._loop(t0, rows)
            self.stop_reason = "end"
            self.backend.stop("end")
        except Interrupted as exc:
            error = SafetyStop("signal", f"signal {exc.signum}")
        except SafetyStop as exc:
            error = exc
        except BaseException as exc:
            error = SafetyStop("exception", f"{type(exc).__name__}: {exc}")
            error.__cause__ = exc
        self._running = False
        monitor.join()
        if self.view is not None:
            self.view.close()
        if error is not None:
            self.stop_reason = self.monitor_stop or error.reason
            self.backend.stop(self.stop_reason)
            if self.monitor_stop:
                error = SafetyStop("deadline", f"a tick ran longer than {self.max_lateness:g} s")
        self.record = self._record(rows)
        if error is not None:
            raise error
        return self.record

    def _monitor(self) -> None:
        """Stop stimulation from this thread when a tick has not finished ``max_lateness`` s after
        its deadline (a controller or a sensor that hangs: the main loop cannot notice)."""
        while self._running:
            time.sleep(self.period / 2.0)
            late = time.monotonic() - self._tick_start - self.period
            if self._running and late > self.max_lateness and self.monitor_stop is None:
                self.monitor_stop = "deadline"
                self.backend.stop("deadline")

    def _loop(self, t0: float, rows: list[list[float]]) -> None:
        k, n = 0, int(round(self.duration / self.period))
        while k < n:
            deadline = t0 + k * self.period
            self._wait(deadline)
            start = self._tick_start = time.monotonic()
            lateness = start - deadline
            overrun = lateness > self.period
            if overrun:
                self.overruns += 1
            if lateness > self.max_lateness or self.overruns > self.max_overruns:
                raise SafetyStop(
                    "deadline", f"tick {k} {lateness * 1000:.1f} ms late, {self.overruns} overruns"
                )
            t = k * self.period
            readings = self._readings(start)
            commands = [0.0] * len(self.channels)
            signals: list[float] = []
            for c in self.controllers:
                for o, v in zip(c.outputs, c.compute(t, readings), strict=True):
                    commands[self.channels.index(o)] = float(v)
                signals += c.signals
            sent = self.backend.send(commands)
            done = time.monotonic()
            rows.append(
                [
                    t,
                    time.time(),
                    *[readings[self.rig.sensor_index(s)] for s in self.sources],
                    *signals,
                    *commands,
                    *sent,
                    lateness,
                    done - start,
                    float(overrun),
                ]
            )
            if self.view is not None:
                self.view.add(rows[-1])
            k = k + 1 if not overrun else int((time.monotonic() - t0) / self.period) + 1

    def column_names(self) -> list[str]:
        """The record's columns, in the order of a row."""
        names = ["time", "wall_time", *[f"sensor/{s}" for s in self.sources]]
        names += [f"controller/{c.name}/{s}" for c in self.controllers for s in c.signal_names]
        names += [f"stim/{ch}/command" for ch in self.channels] + [
            f"stim/{ch}/sent" for ch in self.channels
        ]
        return names + ["loop/lateness", "loop/compute", "loop/overrun"]

    def _record(self, rows: list[list[float]]) -> TrialRecord:
        names = self.column_names()
        data = np.array(rows, dtype=float).reshape(-1, len(names))
        meta = {
            "model": self.rig.name,
            "realtime": {
                "period": self.period,
                "duration": self.duration,
                "overruns": self.overruns,
                "stopped": self.stop_reason,
                "limits": dict(self.backend.guard.counts),
            },
            "stimulator": self.backend.stimulator.settings(),
        }
        return TrialRecord({n: data[:, i] for i, n in enumerate(names)}, [], meta)
