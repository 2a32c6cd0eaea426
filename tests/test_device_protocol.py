"""ScienceMode 2 packets (fesmj.device.protocol) against pysciencemode's own framing, and the
virtual RehaStim's replies to raw packets on its pseudo-terminal: acknowledgements, error
replies, dropped corrupt packets, the watchdog."""

from __future__ import annotations

import sys
import time

import crccheck
import pytest
from pysciencemode.utils import packet_construction

from fesmj.device import protocol as sm
from fesmj.errors import DeviceError

LINUX = pytest.mark.skipif(
    sys.platform != "linux", reason="the virtual RehaStim serves on a Linux pseudo-terminal"
)


def test_crc8_is_crccheck_crc8():
    import random

    rng = random.Random(3)
    for _ in range(300):
        data = [rng.randrange(256) for _ in range(rng.randrange(1, 40))]
        assert sm.crc8(data) == crccheck.crc.Crc8.calc(data)


@pytest.mark.parametrize(
    "command, data",
    [
        ("Watchdog", None),
        ("GetStimulationMode", None),
        ("StopChannelListMode", None),
        ("InitAck", [0]),
        ("InitChannelListMode", [0, 1, 0, 1, 0, 64, 0]),
        ("StartChannelListMode", [0, 1, 44, 15, 1, 0, 240, 129]),  # bytes that need stuffing
    ],
)
def test_encode_is_pysciencemode_framing_for_every_packet_number(command, data):
    for number in range(256):
        raw = packet_construction(number, command, data)
        assert sm.encode(number, command, data or ()) == raw
        packet = sm.decode(raw)
        assert packet.number == sm.wire_number(number)
        assert packet.command == sm.wire_number(sm.COMMANDS[command])
        assert list(packet.data) == (data or [])


def test_decode_rejects_what_is_not_a_packet():
    raw = bytearray(sm.encode(7, "InitChannelListMode", [0, 1, 0, 1, 0, 64, 0]))
    with pytest.raises(DeviceError, match="checksum"):
        sm.decode(bytes(raw[:-2] + bytes([raw[-2] ^ 1, raw[-1]])))
    with pytest.raises(DeviceError, match="length"):
        sm.decode(bytes(raw[:-2] + raw[-1:]))
    with pytest.raises(DeviceError, match="start"):
        sm.decode(bytes([0xF1]) + bytes(raw[1:]))
    with pytest.raises(DeviceError, match="0x81"):
        sm.decode(bytes(raw[:1] + b"\x00" + raw[2:]))
    with pytest.raises(DeviceError, match="stuffing"):
        sm.unstuff([1, sm.STUFFING])


def test_channel_list_fields_and_their_ranges():
    init = sm.ChannelListInit.from_data([2, 0b101, 0b100, 7, 1, 4, 0])
    assert init.channels == (1, 3) and init.low_frequency_channels == (3,)
    assert init.inter_pulse_interval == 5.0 and init.main_interval == (260 * 0.5 + 1.0)
    assert init.problems() == []
    assert sm.ChannelListInit.from_data([9, 0, 0, 0, 0, 0, 0]).problems() == [
        "low-frequency factor 9 not in 0-7",
        "no channel selected",
        "main interval 1 ms not in 8-1025 ms",
        "inter-pulse interval 1.5 ms not in 2-129",
    ]
    (update,) = sm.channel_updates([0, 1, 244, 131], 1)
    assert (update.mode, update.pulse_width, update.amplitude) == (0, 500, 131)
    assert update.problems() == ["amplitude 131 mA not in 0-130 mA"]
    with pytest.raises(DeviceError, match="8 data bytes"):
        sm.channel_updates([0, 1, 2], 2)


# ---------------------------------------------------------------- raw packets to the device


def _reply(port, number: int, command: str, data=(), timeout: float = 2.0) -> sm.Packet | None:
    """Send one packet to the virtual device and read its reply (None when it sends none)."""
    port.write(sm.encode(number, command, data))
    return _read(port, timeout)


def _read(port, timeout: float) -> sm.Packet | None:
    buffer, end = b"", time.monotonic() + timeout
    while time.monotonic() < end:
        buffer += port.read(port.in_waiting or 1)
        start = buffer.find(bytes([sm.START]))
        if start >= 0:
            length = sm.frame_length(buffer[start:])
            if length is not None and len(buffer) - start >= length:
                return sm.decode(buffer[start : start + length])
    return None


@LINUX
def test_virtual_device_replies_and_error_replies():
    import serial

    from fesmj.device.virtual import VirtualRehastim

    with VirtualRehastim(watchdog_timeout=1.0) as dev:
        port = serial.Serial(dev.port, 460800, parity=serial.PARITY_EVEN, timeout=0.05)
        init = _read(port, 2.0)
        assert init is not None and init.name == "Init" and init.data == (sm.VERSION,)
        port.write(sm.encode(init.number, "InitAck", [0]))
        assert dev.connected.wait(2.0)
        time.sleep(0.3)  # an Init sent meanwhile
        port.reset_input_buffer()

        mode = _reply(port, 1, "GetStimulationMode")  # command 10 arrives XOR 0x55
        assert (mode.name, mode.data) == ("GetStimulationModeAck", (0, 0))
        wrong_mode = _reply(port, 2, "StartChannelListMode", [0, 1, 44, 20])
        assert (wrong_mode.name, sm.signed(wrong_mode.data[0])) == ("StartChannelListModeAck", -3)
        bad_init = _reply(port, 3, "InitChannelListMode", [0, 1, 0, 1, 0, 0, 0])  # 1 ms interval
        assert (bad_init.name, sm.signed(bad_init.data[0])) == ("InitChannelListModeAck", -2)
        assert "main interval 1 ms not in 8-1025 ms" in dev.problems
        ok = _reply(port, 4, "InitChannelListMode", [0, 1, 0, 1, 0, 64, 0])
        assert (ok.name, ok.data) == ("InitChannelListModeAck", (0,))
        too_high = _reply(port, 5, "StartChannelListMode", [0, 1, 44, 131])
        assert (too_high.name, sm.signed(too_high.data[0])) == ("StartChannelListModeAck", -2)
        assert dev.state.mode == 1 and dev.state.amplitude(1) == 0.0  # nothing applied
        started = _reply(port, 6, "StartChannelListMode", [0, 1, 44, 40])
        assert started.data == (0,) and dev.state.amplitude(1) == 40.0
        assert dev.state.pulse_width(1) == 300.0
        unknown = _reply(port, 7, "SinglePulse", [1, 0, 100, 10])
        assert unknown.name == "UnknownCommand"

        corrupt = bytearray(sm.encode(8, "StopChannelListMode"))
        corrupt[2] ^= 0x01
        port.write(bytes(corrupt))
        assert _read(port, 0.2) is None  # dropped, no reply
        assert any("checksum" in p for p in dev.problems) and dev.state.mode == 2

        time.sleep(1.5)  # no packet for longer than the watchdog timeout: stimulation stops
        assert dev.state.mode == 1 and dev.state.amplitude(1) == 0.0
        assert any(p.startswith("watchdog") for p in dev.problems)
        stop = _reply(port, 9, "StopChannelListMode")
        assert stop.name == "StopChannelListModeAck" and dev.stops == 1
        port.close()


@pytest.mark.parametrize(
    "argv, says",
    [
        (["--frequency", "7"], "'frequency' = 7"),  # 142.857 ms is no multiple of 0.5 ms
        (["--frequency", "200"], "'frequency' = 200"),  # 5 ms < the device's 8 ms
        (["--duration", "0"], "'--duration' = 0"),
        (["--participant", "nobody"], "nobody"),
    ],
)
def test_device_serve_bad_input_exits_2_without_a_traceback(argv, says, capsys, tmp_path):
    from fesmj.cli import main

    assert main(["device", "serve", "--out", str(tmp_path), *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("fesmj: error:") and says in err and "Traceback" not in err
