"""A fesmj stimulator on a real (or the virtual) Hasomed RehaStim 2, through pysciencemode.

:class:`SciencemodeStimulator` takes the same settings as fesmj's
:class:`~fesmj.parts.stimulator.Stimulator` (modulation, frequency, channels, comfort limits,
the fixed other parameter) and sends a controller's commands (one per channel, as the simulated
stimulator receives them) in the device's channel-list mode: ``init_channel`` once with the main
stimulation interval ``1000 / frequency`` ms (rounded to the device's 0.5 ms), then
``start_stimulation(upd_list_channels=...)`` per command, ``end_stimulation`` to stop. Device
limits (Hasomed's ScienceMode 2 documentation for the RehaStim 2: 0-126 mA in 2 mA steps, pulse
width 0 or 20-500 us in 1 us steps; pysciencemode accepts 0-130 mA in whole mA): the amplitude is
at most :data:`DEVICE_MAX_MA` in steps of :data:`DEVICE_STEP_MA` (``step`` may be 1 for the
virtual device), the pulse width within 20-500 us. Every command passes the
:class:`~fesmj.device.safety.CommandGuard` (comfort limit, ramp, rounding down, a last check
before encoding).

Acknowledgements: pysciencemode waits for the device's reply without a timeout, so each call runs
in a helper thread that must finish within ``ack_timeout`` s; if it does not (a lost
acknowledgement) stimulation is stopped and :class:`~fesmj.errors.SafetyStop` raised. A stop
writes StopChannelListMode through pysciencemode's own port and lock (even while a call waits for
a reply) and is *confirmed* when pysciencemode has read the device's reply within
``ack_timeout``; an unconfirmed stop raises :class:`~fesmj.errors.DeviceError` saying so.

``dry_run=True`` talks to no device: each packet that would be sent is encoded and decoded
(:mod:`fesmj.device.protocol`) and kept in :attr:`log` with its fields.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

from fesmj.device import protocol as sm
from fesmj.device.safety import CommandGuard
from fesmj.errors import DeviceError, ParameterError, SafetyStop, in_range
from fesmj.parts.stimulator import Stimulator

log = logging.getLogger("fesmj")
DEVICE_MAX_MA = 126.0  # RehaStim 2 (Hasomed ScienceMode 2 documentation)
DEVICE_STEP_MA = 2.0


class SciencemodeStimulator:
    """Drive ``device`` (a ``pysciencemode.Rehastim2``, or a port name to open one; None with
    ``dry_run``) with ``stimulator``'s settings. ``channel_numbers``: the device channel (1-8) of
    each stimulator channel (default 1, 2, ...); ``ramp_limit``: units per second; ``step``: the
    amplitude step in mA. A context manager: leaving it stops stimulation and disconnects."""

    def __init__(
        self,
        stimulator: Stimulator,
        device: Any = None,
        *,
        channel_numbers: Sequence[int] | None = None,
        ramp_limit: float | None = None,
        step: float = DEVICE_STEP_MA,
        ack_timeout: float = 0.25,
        dry_run: bool = False,
        clock: Callable[[], float] = time.monotonic,
    ):
        self.stimulator, self.dry_run, self.clock = stimulator, bool(dry_run), clock
        n = stimulator.n_channels
        numbers = list(channel_numbers or range(1, n + 1))
        if len(numbers) != n or len(set(numbers)) != n or not all(1 <= c <= 8 for c in numbers):
            raise ParameterError(
                "channel_numbers", channel_numbers, f"{n} distinct channels in 1-8"
            )
        self.channel_numbers = numbers
        self.modulation = stimulator.modulation
        if self.modulation == "amplitude":
            width = stimulator.fixed_pulse_width
            self.pulse_width = in_range(
                "fixed_pulse_width", 300.0 if width is None else width, 20.0, 500.0
            )
            top = min(DEVICE_MAX_MA, stimulator.high)
            limits = [min(v, top) for v in stimulator.comfort_limits]
            device_max = top
        else:
            amp = stimulator.fixed_amplitude
            if amp is None:
                raise ParameterError(
                    "fixed_amplitude", amp, f"0-{DEVICE_MAX_MA:g} mA for pulse-width modulation"
                )
            self.amplitude = in_range("fixed_amplitude", amp, 0.0, DEVICE_MAX_MA)
            device_max = min(sm.PULSE_WIDTH_RANGE[1], stimulator.high)
            limits = [min(v, device_max) for v in stimulator.comfort_limits]
            step = 1.0
        interval = round(2000.0 / stimulator.frequency) / 2.0
        self.interval = in_range("1000 / frequency (ms)", interval, *sm.MAIN_INTERVAL_RANGE)
        self.guard = CommandGuard(stimulator.channels, limits, device_max, step, ramp_limit)
        self.ack_timeout = ack_timeout
        self.log: list[tuple[float, str, dict[str, Any]]] = []
        self.sent: list[tuple[float, list[float]]] = []
        self.stimulating = False
        self.stopped_by: str | None = None
        self.halted: str | None = None  # a safety stop: send() refuses until start()
        self._busy: threading.Thread | None = None
        if device is None and not self.dry_run:
            raise ParameterError(
                "device", device, "a pysciencemode Rehastim2, a port, or dry_run=True"
            )
        if isinstance(device, str) and not self.dry_run:
            from pysciencemode import Rehastim2

            device = Rehastim2(device)
        self.device: Any = None if self.dry_run else device

    # ------------------------------------------------------------ channels
    def _channels(self, values: Sequence[float]) -> list[Any]:
        from pysciencemode import Channel

        out = []
        for number, v in sorted(zip(self.channel_numbers, values, strict=True)):
            amp, width = (
                (v, self.pulse_width) if self.modulation == "amplitude" else (self.amplitude, v)
            )
            if self.modulation == "pulse_width" and width < sm.PULSE_WIDTH_MINIMUM:
                amp, width = 0.0, sm.PULSE_WIDTH_MINIMUM  # the device would raise it to 20 us
            out.append(
                Channel(
                    mode="single",
                    no_channel=number,
                    amplitude=int(amp),
                    pulse_width=int(width),
                    device_type="Rehastim2",
                )
            )
        return out

    def _dry(self, name: str, data: list[int]) -> None:
        packet = sm.decode(sm.encode(len(self.log), name, data))
        fields: dict[str, Any] = {"data": list(packet.data)}
        if name == "InitChannelListMode":
            fields.update(vars(sm.ChannelListInit.from_data(packet.data)))
        elif name == "StartChannelListMode":
            updates = sm.channel_updates(packet.data, len(self.channel_numbers))
            fields["channels"] = [vars(u) for u in updates]
        self.log.append((self.clock(), name, fields))
        log.info("dry run: %s %s", name, fields)

    def _call(self, what: str, fn: Callable[[], Any]) -> None:
        """Run ``fn`` (a pysciencemode call that waits for the device's reply) within the
        acknowledgement timeout; a lost acknowledgement stops stimulation and raises."""
        done = threading.Event()
        failure: list[BaseException] = []

        def target() -> None:
            try:
                fn()
            except BaseException as exc:  # reported in the calling thread
                failure.append(exc)
            finally:
                done.set()

        self._busy = threading.Thread(target=target, name=f"sciencemode-{what}", daemon=True)
        self._busy.start()
        if not done.wait(self.ack_timeout):
            self.stop("acknowledgement")
            raise SafetyStop(
                "acknowledgement", f"no acknowledgement of {what} within {self.ack_timeout:g} s"
            )
        self._busy = None
        if failure:
            raise failure[0]

    # ------------------------------------------------------------ commands
    def start(self) -> None:
        """Initialise the channel list (no pulses until the first :meth:`send`)."""
        values = [0.0] * len(self.channel_numbers)
        if self.dry_run:
            mask = sum(1 << (c - 1) for c in self.channel_numbers)
            coded = int((self.interval - 1.0) / 0.5)
            self._dry("InitChannelListMode", [0, mask, 0, 1, coded // 256, coded % 256, 0])
        else:
            channels = self._channels(values)
            self._call(
                "InitChannelListMode", lambda: self.device.init_channel(self.interval, channels)
            )
        self.guard.reset()
        self.stopped_by = self.halted = None

    def send(self, commands: Sequence[float]) -> list[float]:
        """Send one command per channel (stimulator units) and return what was sent; a refused
        command stops stimulation first and raises :class:`SafetyStop`."""
        if self.halted is not None:
            raise SafetyStop(self.halted, "stimulation was stopped; start() again to resume")
        now = self.clock()
        try:
            values = self.guard.limit(commands, now)
            self.guard.verify(values, now)
        except SafetyStop as exc:
            self.stop(exc.reason)
            raise
        channels = None if self.dry_run else self._channels(values)
        if self.dry_run:
            data = []
            for v in values:
                amp, width = (
                    (v, self.pulse_width) if self.modulation == "amplitude" else (self.amplitude, v)
                )
                data += [0, int(width) // 256, int(width) % 256, int(amp)]
            self._dry("StartChannelListMode", data)
        else:
            self._call(
                "StartChannelListMode",
                lambda: self.device.start_stimulation(upd_list_channels=channels),
            )
        self.stimulating = True
        self.sent.append((now, values))
        return values

    def stop(self, reason: str = "end") -> None:
        """Send the stop command and wait for its acknowledgement (see the module docstring)."""
        if self.stopped_by is not None and not self.stimulating:
            return
        self.stopped_by = reason
        self.halted = None if reason == "end" else reason
        self.stimulating = False
        self.guard.reset()
        log.info("stimulation stop (%s)", reason)
        if self.dry_run:
            self._dry("StopChannelListMode", [])
            return
        busy = self._busy
        if (
            busy is not None and busy.is_alive()
        ):  # a call waits for a reply: write the stop beside it
            from pysciencemode.utils import packet_construction

            r = self.device
            with r.lock:
                r.port.write(packet_construction(r.packet_count, "StopChannelListMode"))
                r.packet_count = (r.packet_count + 1) % 256
            busy.join(self.ack_timeout)
            confirmed = not busy.is_alive()
        else:
            done = threading.Event()

            failure: list[BaseException] = []

            def end() -> None:
                try:
                    self.device.end_stimulation()
                    done.set()
                except Exception as exc:  # the port is gone: not confirmed
                    failure.append(exc)

            threading.Thread(target=end, daemon=True).start()
            confirmed = done.wait(self.ack_timeout)
        self._busy = None
        if not confirmed:
            raise DeviceError(
                f"stimulation stop ({reason}) not confirmed within "
                f"{self.ack_timeout:g} s{f' ({failure[0]})' if failure else ''}: "
                "switch the stimulator off"
            )

    def close(self) -> None:
        """Stop stimulation (if on) and disconnect pysciencemode's threads and port."""
        try:
            if self.stimulating or self.stopped_by is None:
                self.stop("end")
        finally:
            if self.device is not None:
                self.device.disconnect()
                self.device.close_port()
                self.device = None

    def __enter__(self) -> SciencemodeStimulator:
        return self

    def __exit__(self, kind, exc, tb) -> None:
        if exc is not None and self.stimulating:
            self.stop("exception")
        self.close()
