"""The ScienceMode 2 packets of the Hasomed RehaStim 2, as pysciencemode 1.1.5 frames them.

Source: Hasomed, "ScienceMode2 - Description and Protocol" (the document pysciencemode cites,
sections 2.2 Packet structure and 4.3 Stimulation commands), and pysciencemode 1.1.5
(``pysciencemode/utils.py: packet_construction``, ``rehastim2_interface.py``), whose bytes are
what a lab's script sends. A packet on the wire is::

    0xF0 | 0x81 | checksum ^ 0x55 | 0x81 | length ^ 0x55 | number | command | data ... | 0x0F

* the checksum is CRC-8 (polynomial x^8 + x^2 + x + 1 = 0x07, initial value 0, no reflection:
  crccheck's ``Crc8``) over the payload ``number, command, data`` as transmitted (stuffed), and
  ``length`` is that payload's length in bytes;
* stuffing: a data byte that is one of 0xF0, 0x0F, 0x81, 0x55, 0x0A is sent as 0x81 followed by
  the byte XOR 0x55. pysciencemode always stuffs the checksum and the length (so the checksum
  byte itself may be 0x0F: packets are framed by their length, not by the stop byte), and
  replaces a packet number or command that needs stuffing by its XOR 0x55 in place, without the
  0x81 (:func:`wire_number` gives what a packet number becomes on the wire).

The device's limits, from the same sources: amplitude 0-130 mA, sent as a whole number of mA
(pysciencemode ``Channel.check_value_param`` and ``int(amplitude)``); pulse width 0-500 us in 1 us
(the device raises anything below 20 us to 20 us), sent as (msb, lsb) with msb 0 or 1; main
stimulation interval ``coded x 0.5 ms + 1 ms``, coded = 256 msb + lsb in 0-2048, in the current
firmware at least 8 ms (pysciencemode: 8-1025 ms); inter-pulse interval ``coded / 2 + 1.5`` ms,
2-129 ms; low-frequency factor 0-7; channels 1-8 as a bit mask (channel c is bit c - 1).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from fesmj.errors import DeviceError

START, STOP, STUFFING, STUFFING_KEY = 0xF0, 0x0F, 0x81, 0x55
STUFFED = (0xF0, 0x0F, 0x81, 0x55, 0x0A)
VERSION = 0x01  # the protocol version the Init packet announces

#: ScienceMode 2 command codes (pysciencemode ``enums.Rehastim2Commands``).
COMMANDS = {
    "Init": 1,
    "InitAck": 2,
    "UnknownCommand": 3,
    "Watchdog": 4,
    "GetStimulationMode": 10,
    "GetStimulationModeAck": 11,
    "InitChannelListMode": 30,
    "InitChannelListModeAck": 31,
    "StartChannelListMode": 32,
    "StartChannelListModeAck": 33,
    "StopChannelListMode": 34,
    "StopChannelListModeAck": 35,
    "SinglePulse": 36,
    "SinglePulseAck": 37,
    "StimulationError": 38,
    "ActualValues": 60,
}
NAMES = {code: name for name, code in COMMANDS.items()}

#: Result codes of the acknowledgements (pysciencemode ``acks.stimulation_error``).
OK, TRANSFER_ERROR, PARAMETER_ERROR, WRONG_MODE_ERROR, BUSY_ERROR = 0, -1, -2, -3, -8

AMPLITUDE_RANGE = (0.0, 130.0)  # mA, whole mA on the wire
AMPLITUDE_STEP = 1.0  # mA
PULSE_WIDTH_RANGE = (0.0, 500.0)  # us
PULSE_WIDTH_MINIMUM = 20.0  # us: the device delivers at least this
MAIN_INTERVAL_RANGE = (8.0, 1025.0)  # ms
INTER_PULSE_RANGE = (2.0, 129.0)  # ms
MODES = {0: "single", 1: "doublet", 2: "triplet"}


def crc8(payload: bytes | Sequence[int]) -> int:
    """CRC-8, polynomial 0x07, initial value 0, no reflection, no final XOR (crccheck ``Crc8``)."""
    crc = 0
    for byte in payload:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x07) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc


def wire_number(number: int) -> int:
    """What packet number ``number`` (0-255) becomes on the wire from pysciencemode: XOR 0x55 if
    it is a byte that needs stuffing (stuffed in place, without the 0x81)."""
    return number ^ STUFFING_KEY if number in STUFFED else number


def stuff(data: Sequence[int]) -> list[int]:
    """Data bytes as transmitted: a byte in :data:`STUFFED` becomes 0x81, byte XOR 0x55."""
    out: list[int] = []
    for byte in data:
        out.extend((STUFFING, byte ^ STUFFING_KEY) if byte in STUFFED else (byte,))
    return out


def unstuff(data: Sequence[int]) -> list[int]:
    """Inverse of :func:`stuff`; a 0x81 at the very end is a transfer error."""
    out, i = [], 0
    while i < len(data):
        if data[i] == STUFFING:
            if i + 1 >= len(data):
                raise DeviceError("a stuffing byte 0x81 ends the data")
            out.append(data[i + 1] ^ STUFFING_KEY)
            i += 2
        else:
            out.append(data[i])
            i += 1
    return out


def encode(number: int, command: str | int, data: Sequence[int] = ()) -> bytes:
    """One packet as the device sends it (framed as pysciencemode frames its own: checksum and
    length always stuffed; data bytes are 0-255, a negative result code as its two's complement)."""
    code = COMMANDS[command] if isinstance(command, str) else command
    payload = [wire_number(number % 256), wire_number(code)] + stuff([b & 0xFF for b in data])
    checksum, length = crc8(payload), len(payload)
    frame = [START, STUFFING, checksum ^ STUFFING_KEY, STUFFING, length ^ STUFFING_KEY]
    return bytes(frame + payload + [STOP])


@dataclass(frozen=True)
class Packet:
    """A decoded packet: ``number`` and ``command`` as on the wire (see :func:`wire_number`),
    ``data`` unstuffed, ``checksum`` and ``length`` as the sender computed them, ``raw`` bytes."""

    number: int
    command: int
    data: tuple[int, ...]
    checksum: int
    length: int
    raw: bytes

    @property
    def name(self) -> str:
        return NAMES.get(self.command, f"command {self.command}")


def frame_length(buffer: bytes | bytearray) -> int | None:
    """The length of the packet at the start of ``buffer`` (which starts with 0xF0), or None
    while its header has not arrived."""
    if len(buffer) < 5:
        return None
    if buffer[1] != STUFFING or buffer[3] != STUFFING:
        raise DeviceError(f"bytes 1 and 3 of a packet must be 0x81, got {bytes(buffer[:5]).hex()}")
    return 5 + (buffer[4] ^ STUFFING_KEY) + 1


def decode(raw: bytes) -> Packet:
    """Check and decode one packet: start and stop bytes, the stuffing bytes before checksum and
    length, the length, the CRC-8; raises :class:`DeviceError` naming what is wrong."""
    if len(raw) < 8 or raw[0] != START or raw[-1] != STOP:
        raise DeviceError(f"not a ScienceMode 2 packet (start 0xF0 ... stop 0x0F): {raw.hex()}")
    if raw[1] != STUFFING or raw[3] != STUFFING:
        raise DeviceError(f"bytes 1 and 3 of a packet must be 0x81: {raw.hex()}")
    checksum, length = raw[2] ^ STUFFING_KEY, raw[4] ^ STUFFING_KEY
    payload = raw[5:-1]
    if len(payload) != length:
        raise DeviceError(f"length byte says {length}, the payload has {len(payload)}: {raw.hex()}")
    if crc8(payload) != checksum:
        raise DeviceError(f"checksum {checksum:#04x} != CRC-8 {crc8(payload):#04x}: {raw.hex()}")
    data = tuple(unstuff(payload[2:]))
    return Packet(payload[0], payload[1], data, checksum, length, bytes(raw))


def signed(byte: int) -> int:
    """A data byte as a signed 8-bit number (the acknowledgements' result codes)."""
    return byte - 256 if byte > 127 else byte


@dataclass(frozen=True)
class ChannelListInit:
    """The fields of InitChannelListMode (ScienceMode 2, 4.3): ``low_frequency_factor`` (0-7),
    ``channels`` (1-8, from the bit mask), ``low_frequency_channels``, ``inter_pulse_interval``
    (ms) and ``main_interval`` (ms), ``mode`` (0 single, 1 doublet, 2 triplet)."""

    low_frequency_factor: int
    channels: tuple[int, ...]
    low_frequency_channels: tuple[int, ...]
    inter_pulse_interval: float
    main_interval: float
    mode: int

    @classmethod
    def from_data(cls, data: Sequence[int]) -> ChannelListInit:
        if len(data) != 7:
            raise DeviceError(f"InitChannelListMode has 7 data bytes, got {len(data)}")
        lff, mask, low_mask, ipi, msb, lsb, mode = data
        return cls(
            lff,
            bits(mask),
            bits(low_mask),
            ipi / 2.0 + 1.5,
            (256 * msb + lsb) * 0.5 + 1.0,
            mode,
        )

    def problems(self) -> list[str]:
        """What is out of the device's range (empty when the command is valid)."""
        out = []
        if not 0 <= self.low_frequency_factor <= 7:
            out.append(f"low-frequency factor {self.low_frequency_factor} not in 0-7")
        if not self.channels:
            out.append("no channel selected")
        low, high = MAIN_INTERVAL_RANGE
        if not low <= self.main_interval <= high:
            out.append(f"main interval {self.main_interval:g} ms not in {low:g}-{high:g} ms")
        low, high = INTER_PULSE_RANGE
        if not low <= self.inter_pulse_interval <= high:
            out.append(
                f"inter-pulse interval {self.inter_pulse_interval:g} ms not in {low:g}-{high:g}"
            )
        return out


@dataclass(frozen=True)
class ChannelUpdate:
    """One channel of StartChannelListMode: ``mode``, ``pulse_width`` (us), ``amplitude`` (mA)."""

    mode: int
    pulse_width: int
    amplitude: int

    def problems(self) -> list[str]:
        out = []
        if self.mode not in MODES:
            out.append(f"mode {self.mode} not in {sorted(MODES)}")
        if not PULSE_WIDTH_RANGE[0] <= self.pulse_width <= PULSE_WIDTH_RANGE[1]:
            out.append(f"pulse width {self.pulse_width} us not in 0-500 us")
        if not AMPLITUDE_RANGE[0] <= self.amplitude <= AMPLITUDE_RANGE[1]:
            out.append(f"amplitude {self.amplitude} mA not in 0-130 mA")
        return out


def channel_updates(data: Sequence[int], n_channels: int) -> list[ChannelUpdate]:
    """The channels of a StartChannelListMode packet: 4 bytes each (mode, pulse width msb and
    lsb, amplitude), one per initialised channel in ascending order."""
    if len(data) != 4 * n_channels:
        raise DeviceError(
            f"StartChannelListMode for {n_channels} channels has {4 * n_channels} data bytes, "
            f"got {len(data)}"
        )
    return [
        ChannelUpdate(data[i], 256 * data[i + 1] + data[i + 2], data[i + 3])
        for i in range(0, len(data), 4)
    ]


def bits(mask: int) -> tuple[int, ...]:
    """The channels (1-8) a bit mask selects."""
    return tuple(c + 1 for c in range(8) if mask >> c & 1)
