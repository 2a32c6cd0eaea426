"""The virtual participant behind the virtual RehaStim: a fesmj :class:`Simulation` stepped in
real time whose stimulation is what the device delivers, and its sensors on a loopback port.

:class:`DeviceCommand` is the simulation's controller: its outputs are the stimulator channels
and its command is the amplitude (mA) the device pulses with on the mapped channel (device channel
1 drives the first stimulator channel, 2 the second, ...), read every physics step; the simulated
stimulator latches it at its pulse times (its frequency is the device's main stimulation interval,
so :class:`VirtualParticipant` accepts only that interval) and applies the device range 0-130 mA in
whole mA. The pulse width is recorded (``controller/device/pulse_width_<channel>``, us) but does
not scale the response: the participant's recruitment is identified in mA at one pulse width.

:class:`VirtualParticipant` steps the simulation in blocks of physics steps to keep its clock on
the wall clock (``time.monotonic``; the lag, if the machine cannot keep up, is in the record's
``meta["device"]``), and serves the sensors on ``127.0.0.1:<port>`` (TCP, loopback only): a
client gets one header line ``# time_s <sensor> ...`` and then one line per block, the simulated
time and every sensor value (SI units: rad, rad/s, N, N m) separated by spaces.
"""

from __future__ import annotations

import logging
import socket
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from fesmj.device.protocol import AMPLITUDE_RANGE, AMPLITUDE_STEP
from fesmj.device.virtual import StimulationState, VirtualRehastim
from fesmj.engine.record import TrialRecord
from fesmj.engine.simulation import Simulation
from fesmj.errors import ParameterError
from fesmj.participant import load_participant
from fesmj.parts.controller import Controller
from fesmj.parts.stimulator import Stimulator

log = logging.getLogger("fesmj")
BLOCK = 0.002  # s of simulated time stepped at a time (at most; more to catch up)


class DeviceCommand(Controller):
    """The amplitudes the (virtual) device delivers, as the simulation's controller: ``values``
    is set from the device's thread (one float per stimulator channel, mA) and returned by
    :meth:`law` every physics step."""

    name = "device"
    units = "mA"

    def __init__(self, channels: Sequence[str]):
        self.outputs = tuple(channels)
        self.signal_names = tuple(f"pulse_width_{c}" for c in channels)
        self.signal_units = {n: "us" for n in self.signal_names}
        self.values = [0.0] * len(self.outputs)
        self.pulse_widths = [0.0] * len(self.outputs)

    def reset(self) -> None:
        self.signals = [0.0] * len(self.signal_names)

    def law(self, t: float, readings: Sequence[float]) -> list[float]:
        self.signals[:] = self.pulse_widths
        return list(self.values)

    def get_state(self):
        return None


class VirtualParticipant:
    """A virtual participant on ``rig`` driven by a :class:`VirtualRehastim` (see the module
    docstring). ``frequency`` (Hz): the pulse rate the lab's script must initialise (main interval
    1000 / frequency ms, a multiple of 0.5 ms); ``sensor_port``: 0 picks a free port; ``sinks``:
    e.g. a :class:`~fesmj.view.rerun_sink.RerunSink`."""

    def __init__(
        self,
        rig: str,
        participant: str,
        frequency: float = 30.0,
        *,
        sensor_port: int | None = 0,
        sinks: Sequence[Any] = (),
        seed: int = 0,
        watchdog_timeout: float = 2.0,
    ):
        person = load_participant(rig, participant)
        channels = list(person.muscles)
        interval = 1000.0 / frequency
        if not 8.0 <= interval <= 1025.0 or abs(interval * 2 - round(interval * 2)) > 1e-9:
            raise ParameterError(
                "frequency", frequency, "1000 / (8 ... 1025 ms in steps of 0.5 ms) Hz, e.g. 30.303"
            )
        self.command = DeviceCommand(channels)
        stimulator = Stimulator("amplitude", frequency, channels, AMPLITUDE_RANGE, AMPLITUDE_STEP)
        self.sim = Simulation(
            rig, person, stimulator, {"device": self.command}, seed=seed, loop="python"
        )
        for sink in sinks:
            self.sim.add_sink(sink)
        self.rig, self.participant = rig, participant
        self.device = VirtualRehastim(watchdog_timeout=watchdog_timeout, main_interval=interval)
        self.device.listeners.append(self._on_state)
        self.sensor_names = list(self.sim.rig.sensor_names)
        self.max_lag = 0.0
        self._clients: list[socket.socket] = []
        self._server = None if sensor_port is None else self._listen(sensor_port)
        self.sensor_port = None if self._server is None else self._server.getsockname()[1]
        self._running = False
        self._thread: threading.Thread | None = None
        self.error: BaseException | None = None

    @property
    def port(self) -> str:
        """The serial port to give pysciencemode (the pseudo-terminal's slave end)."""
        return self.device.port

    def _on_state(self, state: StimulationState) -> None:
        self.command.values = [state.amplitude(c + 1) for c in range(len(self.command.outputs))]
        self.command.pulse_widths = [
            state.pulse_width(c + 1) if state.mode == 2 else 0.0
            for c in range(len(self.command.outputs))
        ]

    # ------------------------------------------------------------ sensors
    def _listen(self, port: int) -> socket.socket:
        server = socket.create_server(("127.0.0.1", port))
        server.settimeout(0.1)
        threading.Thread(target=self._accept, args=(server,), daemon=True).start()
        return server

    def _accept(self, server: socket.socket) -> None:
        while True:
            try:
                client, _ = server.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            client.sendall(("# time_s " + " ".join(self.sensor_names) + "\n").encode())
            self._clients.append(client)

    def _publish(self) -> None:
        if not self._clients:
            return
        readings = self.sim.state.readings
        line = f"{self.sim.time:.6f} " + " ".join(f"{v:.9g}" for v in readings) + "\n"
        for client in list(self._clients):
            try:
                client.sendall(line.encode())
            except OSError:
                self._clients.remove(client)

    # ------------------------------------------------------------ real time
    def start(self) -> None:
        """Start stepping the simulation on the wall clock (in a thread)."""
        self._running = True
        self._thread = threading.Thread(target=self._run, name="virtual-participant", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        dt, t0 = self.sim.timestep, time.monotonic()
        block = max(1, round(BLOCK / dt))
        try:
            self._publish()
            while self._running:
                behind = (time.monotonic() - t0) - self.sim.time
                self.max_lag = max(self.max_lag, behind)
                n = int(behind / dt)
                if n < block:
                    time.sleep((block - n) * dt)
                    continue
                self.sim.step(min(n, 50 * block))
                self._publish()
        except BaseException as exc:  # reported by stop(); the device stops stimulating
            self.error = exc
            log.error("virtual participant stopped: %s", exc)

    def stop(self) -> TrialRecord:
        """Stop stepping and serving; return the record (``meta["device"]``: the packets received,
        the stops, the problems the device logged, the largest lag behind the wall clock)."""
        self._running = False
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        self.device.close()
        if self._server is not None:
            self._server.close()
        for client in self._clients:
            client.close()
        self.sim.close_sinks()
        record = self.sim.record()
        record.meta["device"] = {
            "protocol": "ScienceMode 2 (virtual RehaStim 2, fesmj.device.virtual)",
            "packets": [[round(t, 6), p.name, list(p.data)] for t, p in self.device.received],
            "stops": self.device.stops,
            "problems": list(self.device.problems),
            "max_lag_s": self.max_lag,
        }
        return record

    def save(self, record: TrialRecord, folder: str | Path) -> dict[str, Path]:
        return record.save(folder)
