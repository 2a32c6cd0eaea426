"""A virtual RehaStim 2: the device side of ScienceMode 2 on a pseudo-terminal.

:class:`VirtualRehastim` opens a pseudo-terminal (``os.openpty``) whose slave end pyserial, and so
an unchanged ``pysciencemode.Rehastim2(port)``, opens like the device's USB serial port. It speaks
the device side as pysciencemode uses it (:mod:`fesmj.device.protocol`):

* it sends ``Init`` (protocol version 1) every 0.2 s until the PC answers ``InitAck`` (pyserial
  empties the input queue when it opens the port, so one early Init would be lost);
* ``Watchdog``: no reply; without any packet for ``watchdog_timeout`` s while stimulating, it stops
  stimulating (default 2 s: pysciencemode checks every 0.8 s whether 0.8 s passed since its last
  packet, so up to 1.6 s can separate two of its packets);
* ``GetStimulationMode`` -> ``GetStimulationModeAck`` (result 0, mode 0 start / 1 initialised / 2
  stimulating);
* ``InitChannelListMode`` -> ack 0, or -2 (parameter error) naming the bad field in
  :attr:`problems` (also a main interval other than ``main_interval``, the simulated
  stimulator's pulse period, when one is set); ``StartChannelListMode`` (start and update) ->
  ack 0, -3 (wrong mode) before an init, -2 if a channel's mode, pulse width or amplitude is
  out of range (nothing applied);
  ``StopChannelListMode`` -> ack 0 (stimulation off; also before any init, as pysciencemode's
  ``init_channel`` stops first);
* any other command -> ``UnknownCommand``; a packet whose framing, length or CRC is wrong is
  logged in :attr:`problems` and dropped (no reply).

Every packet received is kept in :attr:`received` (receive time, decoded :class:`Packet`) for the
tests and the record; ``listeners`` are called with the stimulation state after every change.
``drop_ack(command)`` makes it swallow the next acknowledgement of ``command`` (a lost
acknowledgement, for the safety tests).
"""

from __future__ import annotations

import contextlib
import os
import select
import threading
import time
import tty
from collections.abc import Callable
from dataclasses import dataclass, field

from fesmj.device import protocol as sm
from fesmj.errors import DeviceError

INIT_EVERY = 0.2  # s between Init packets until the PC answers


@dataclass
class StimulationState:
    """What the device is doing: ``mode`` 0 start, 1 initialised, 2 stimulating; the channel list
    (``init``), each channel's latest :class:`~fesmj.device.protocol.ChannelUpdate`; ``since``:
    wall time (``time.monotonic``) of the last change."""

    mode: int = 0
    init: sm.ChannelListInit | None = None
    channels: dict[int, sm.ChannelUpdate] = field(default_factory=dict)
    since: float = 0.0

    def amplitude(self, channel: int) -> float:
        """The amplitude (mA) channel ``channel`` pulses with now (0 unless stimulating)."""
        update = self.channels.get(channel)
        return float(update.amplitude) if self.mode == 2 and update else 0.0

    def pulse_width(self, channel: int) -> float:
        update = self.channels.get(channel)
        return float(max(update.pulse_width, sm.PULSE_WIDTH_MINIMUM)) if update else 0.0


class VirtualRehastim:
    """The device side of ScienceMode 2 on a pseudo-terminal (see the module docstring); a
    context manager (``with VirtualRehastim() as dev: Rehastim2(dev.port)``)."""

    def __init__(self, watchdog_timeout: float = 2.0, main_interval: float | None = None):
        self.watchdog_timeout = watchdog_timeout
        self.main_interval = (
            main_interval  # ms: the only one accepted (the simulation's pulse rate)
        )
        self.state = StimulationState()
        self.received: list[tuple[float, sm.Packet]] = []
        self.sent: list[tuple[float, bytes]] = []
        self.problems: list[str] = []
        self.listeners: list[Callable[[StimulationState], None]] = []
        self.connected = threading.Event()
        self.stops = 0
        self._drop: set[int] = set()
        self._number = 0
        self._lock = threading.Lock()
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.port = os.ttyname(self._slave)
        self._running = True
        self._last_packet = time.monotonic()
        self._thread = threading.Thread(target=self._serve, name="virtual-rehastim", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------ life cycle
    def __enter__(self) -> VirtualRehastim:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Stop serving and close the pseudo-terminal."""
        if not self._running:
            return
        self._running = False
        self._thread.join(timeout=2.0)
        for fd in (self._master, self._slave):
            with contextlib.suppress(OSError):
                os.close(fd)

    def drop_ack(self, command: str) -> None:
        """Swallow the next acknowledgement of ``command`` (e.g. ``"StartChannelListMode"``)."""
        self._drop.add(sm.COMMANDS[command])

    def packets(self, name: str) -> list[tuple[float, sm.Packet]]:
        """The received packets of command ``name``, with their receive times."""
        code = sm.COMMANDS[name]
        return [(t, p) for t, p in list(self.received) if p.command == sm.wire_number(code)]

    # ------------------------------------------------------------ the serial line
    def _send(self, command: str, data: tuple[int, ...] = ()) -> None:
        raw = sm.encode(self._number, command, data)
        self._number = (self._number + 1) % 256
        os.write(self._master, raw)
        self.sent.append((time.monotonic(), raw))

    def _serve(self) -> None:
        buffer = bytearray()
        next_init = 0.0
        while self._running:
            now = time.monotonic()
            if not self.connected.is_set() and now >= next_init:
                self._send("Init", (sm.VERSION,))
                next_init = now + INIT_EVERY
            self._check_watchdog(now)
            ready, _, _ = select.select([self._master], [], [], 0.005)
            if not ready:
                continue
            try:
                buffer += os.read(self._master, 4096)
            except OSError:  # the PC closed its end: wait for it to reopen
                time.sleep(0.01)
                continue
            self._frames(buffer)

    def _frames(self, buffer: bytearray) -> None:
        """Cut the complete packets off the front of ``buffer`` and handle them."""
        while buffer:
            start = buffer.find(bytes([sm.START]))
            if start < 0:
                self.problems.append(f"bytes outside a packet dropped: {bytes(buffer).hex()}")
                buffer.clear()
                return
            if start:
                self.problems.append(f"bytes before a start byte dropped: {buffer[:start].hex()}")
                del buffer[:start]
            try:
                length = sm.frame_length(buffer)
            except DeviceError as exc:
                self.problems.append(str(exc))
                del buffer[:1]
                continue
            if length is None or len(buffer) < length:
                return
            raw = bytes(buffer[:length])
            del buffer[:length]
            try:
                packet = sm.decode(raw)
            except DeviceError as exc:
                self.problems.append(str(exc))
                continue
            self._last_packet = time.monotonic()
            self.received.append((self._last_packet, packet))
            self._handle(packet)

    def _check_watchdog(self, now: float) -> None:
        if self.state.mode == 2 and now - self._last_packet > self.watchdog_timeout:
            self.problems.append(f"watchdog: no packet for {now - self._last_packet:.2f} s")
            self._change(mode=1)

    # ------------------------------------------------------------ the commands
    def _handle(self, packet: sm.Packet) -> None:
        code = packet.command ^ sm.STUFFING_KEY if packet.command in _WIRE else packet.command
        name = sm.NAMES.get(code)
        if name == "InitAck":
            self.connected.set()
        elif name == "Watchdog":
            pass
        elif name == "GetStimulationMode":
            self._ack("GetStimulationModeAck", (sm.OK, self.state.mode))
        elif name == "InitChannelListMode":
            self._init(packet)
        elif name == "StartChannelListMode":
            self._start(packet)
        elif name == "StopChannelListMode":
            self.stops += 1
            self._change(mode=0, init=None, channels={})
            self._ack("StopChannelListModeAck", (sm.OK,))
        else:
            self.problems.append(f"unknown command {packet.command}")
            self._send("UnknownCommand", (packet.command,))

    def _ack(self, name: str, data: tuple[int, ...]) -> None:
        command = sm.COMMANDS[name] - 1
        if command in self._drop:
            self._drop.discard(command)
            return
        self._send(name, data)

    def _init(self, packet: sm.Packet) -> None:
        try:
            init = sm.ChannelListInit.from_data(packet.data)
            problems = init.problems()
            wanted = self.main_interval
            if wanted is not None and abs(init.main_interval - wanted) > 0.5:
                problems.append(
                    f"main interval {init.main_interval:g} ms: this virtual device pulses every "
                    f"{wanted:g} ms (start it with: fesmj device serve --frequency "
                    f"{1000.0 / init.main_interval:g})"
                )
        except DeviceError as exc:
            problems = [str(exc)]
        if problems:
            self._refuse("InitChannelListModeAck", problems, sm.PARAMETER_ERROR)
            return
        self._change(mode=1, init=init, channels={})
        self._ack("InitChannelListModeAck", (sm.OK,))

    def _start(self, packet: sm.Packet) -> None:
        init = self.state.init
        if init is None or self.state.mode == 0:
            problem = "StartChannelListMode before InitChannelListMode"
            self._refuse("StartChannelListModeAck", [problem], sm.WRONG_MODE_ERROR)
            return
        try:
            updates = sm.channel_updates(packet.data, len(init.channels))
            channels = dict(zip(init.channels, updates, strict=True))
            problems = [f"channel {c}: {p}" for c, u in channels.items() for p in u.problems()]
        except DeviceError as exc:
            problems = [str(exc)]
        if problems:
            self._refuse("StartChannelListModeAck", problems, sm.PARAMETER_ERROR)
            return
        self._change(mode=2, channels=channels)
        self._ack("StartChannelListModeAck", (sm.OK,))

    def _refuse(self, ack: str, problems: list[str], error: int) -> None:
        """Note ``problems`` and answer with the acknowledgement ``ack`` carrying the (negative)
        ``error`` code as the device's signed byte."""
        self.problems.extend(problems)
        self._ack(ack, (error & 0xFF,))

    def _change(self, **fields) -> None:
        with self._lock:
            for key, value in fields.items():
                setattr(self.state, key, value)
            self.state.since = time.monotonic()
        for listener in list(self.listeners):
            listener(self.state)


#: What the commands that need stuffing (GetStimulationMode = 0x0A) arrive as: pysciencemode sends
#: them XOR 0x55 in place (0x5F), see :func:`fesmj.device.protocol.wire_number`.
_WIRE = {c ^ sm.STUFFING_KEY for c in sm.COMMANDS.values() if c in sm.STUFFED}
