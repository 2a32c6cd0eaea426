"""Hardware in the loop without the hardware: the unmodified ``pysciencemode.Rehastim2`` talks to
fesmj's virtual RehaStim 2 over a pseudo-terminal. Every packet the library sends is checked
byte by byte against what the script asked for; then paper 001's PD closes the loop through the
pysciencemode backend, the serial line, the virtual device (``fesmj device serve`` in its own
process) and the simulated leg, and tracks like the same PD in pure simulation."""

from __future__ import annotations

import json
import signal
import sys

import crccheck
import numpy as np
import pytest

from fesmj.device import protocol as sm
from tests.device_helpers import RIG, pd, pure_simulation, rise, rms_deg, serve, stimulator

pytestmark = pytest.mark.skipif(
    sys.platform != "linux", reason="the virtual RehaStim serves on a Linux pseudo-terminal"
)
Rehastim2 = pytest.importorskip("pysciencemode").Rehastim2
Channel = pytest.importorskip("pysciencemode").Channel


def _framing(raw: bytes) -> None:
    """Start, stop and stuffing bytes, length and checksum, checked on the raw bytes with
    crccheck (not fesmj's CRC)."""
    assert raw[0] == 0xF0 and raw[-1] == 0x0F
    assert raw[1] == 0x81 and raw[3] == 0x81
    payload = raw[5:-1]
    assert raw[4] ^ 0x55 == len(payload)
    assert raw[2] ^ 0x55 == crccheck.crc.Crc8.calc(payload)
    for i, byte in enumerate(payload[2:]):  # no unstuffed special byte inside the data
        if byte in (0xF0, 0x0F, 0x55, 0x0A):
            assert payload[2 + i - 1] == 0x81


def test_a_pysciencemode_script_packet_by_packet():
    from fesmj.device.virtual import VirtualRehastim

    with VirtualRehastim() as dev:
        r = Rehastim2(dev.port)
        channels = [
            Channel("single", 1, 20, 300, device_type="Rehastim2"),
            Channel("doublet", 3, 35.7, 150, enable_low_frequency=True, device_type="Rehastim2"),
        ]
        r.init_channel(25, channels, inter_pulse_interval=5, low_frequency_factor=2)
        channels[0].set_amplitude(42)
        channels[1].set_pulse_width(480)
        r.start_stimulation(upd_list_channels=channels)
        assert dev.state.amplitude(1) == 42.0 and dev.state.amplitude(3) == 35.0
        channels[0].set_amplitude(0)
        r.start_stimulation(upd_list_channels=channels)
        r.end_stimulation()
        r.disconnect()
        r.close_port()
    packets = [p for _, p in dev.received if p.name != "Watchdog"]
    for p in packets:
        _framing(p.raw)
    names = [p.name for p in packets]
    assert names == [
        "InitAck",
        "StopChannelListMode",  # init_channel stops first
        "InitChannelListMode",
        "StartChannelListMode",
        "StartChannelListMode",
        "StopChannelListMode",
    ]
    # packet numbers: +1 per packet sent (watchdogs included), back to 0 after end_stimulation;
    # pysciencemode's watchdog thread races the InitAck at connection, so the count is checked
    # from the first stop on
    after = [p for _, p in dev.received]
    after = after[next(i for i, p in enumerate(after) if p.name == "StopChannelListMode") :]
    expected = None
    for p in after:
        if expected is not None:
            assert p.number == sm.wire_number(expected), (p.name, p.number, expected)
        expected = 0 if p.name == "StopChannelListMode" else (expected + 1) % 256  # type: ignore[operator]
    assert [p.number for p in packets[2:]] == [0, 1, 2, 3]
    init = packets[2].raw[7:-1]
    assert list(init) == [
        2,
        0b101,
        0b100,
        7,
        0,
        48,
        0,
    ]  # lff, channels 1+3, 3 low, (5-1.5)*2, 25 ms
    decoded = sm.ChannelListInit.from_data(packets[2].data)
    assert decoded.main_interval == 25.0 and decoded.inter_pulse_interval == 5.0
    assert list(packets[3].data) == [
        0,
        1,
        44,
        42,
        1,
        1,
        224,
        35,
    ]  # single 300 us 42 mA; doublet 480 us 35 mA
    assert list(packets[4].data) == [0, 1, 44, 0, 1, 1, 224, 35]
    assert packets[5].data == ()
    acks = [sm.decode(raw) for _, raw in dev.sent]
    assert [a.name for a in acks if a.name != "Init"] == [
        "StopChannelListModeAck",
        "InitChannelListModeAck",
        "StartChannelListModeAck",
        "StartChannelListModeAck",
        "StopChannelListModeAck",
    ]
    assert all(a.data == (sm.OK,) for a in acks if a.name != "Init")
    assert dev.problems == [] and dev.state.mode == 0


@pytest.mark.parametrize("make", [pd, rise], ids=["pd", "rise"])
def test_a_controller_closes_the_loop_through_pysciencemode_like_in_simulation(
    make, tmp_path, capsys
):
    """5 s of wall time at 100 Hz; the margin: RMS tracking error within 4 deg of the pure
    simulation's, and the knee angles within 5 deg RMS of each other. Timing is not the subject
    here: overruns on a loaded machine are allowed (they are counted and reported)."""
    from fesmj.device.backend import SciencemodeStimulator
    from fesmj.device.runner import LineSource, RealTimeRunner
    from fesmj.engine.record import TrialRecord

    period, duration = 0.01, 5.0
    reference = pure_simulation(period, duration, make)
    ctl = make()
    proc, port, sensor_port = serve(tmp_path, 60.0)
    try:
        stream = LineSource(sensor_port)
        sources = {name: stream.source(name) for name in ("knee_angle", "knee_velocity")}
        with SciencemodeStimulator(stimulator(), port, step=1.0) as backend:
            runner = RealTimeRunner(
                RIG,
                [ctl],
                backend,
                sources,
                period,
                duration,
                max_overruns=10**6,
                max_lateness=0.5,
            )
            record = runner.run()
        stream.close()
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=60)
    assert proc.returncode == 130, (tmp_path / "serve-stderr.log").read_text()
    error = f"controller/{ctl.name}/error"
    t, e = record.time, record[error]
    rms_loop = rms_deg(e[t >= 1.0])
    rms_sim = rms_deg(reference[error][reference.time >= 1.0])
    q_sim = np.interp(t, reference.time, reference["sensor/knee_angle"])
    angle_gap = rms_deg(record["sensor/knee_angle"] - q_sim)
    lateness = record["loop/lateness"] * 1000.0
    with capsys.disabled():
        print(
            f"\nclosed loop, {ctl.name}: RMS error {rms_loop:.2f} deg (pure simulation "
            f"{rms_sim:.2f}), angle gap RMS {angle_gap:.2f} deg; {runner.overruns} overruns of "
            f"{len(t)} ticks; lateness "
            f"p50 {np.median(lateness):.2f} ms, p99 {np.percentile(lateness, 99):.2f} ms; "
            f"send->ack p50 {1000 * np.median(record['loop/compute']):.2f} ms"
        )
    assert abs(rms_loop - rms_sim) < 4.0
    assert angle_gap < 5.0
    assert np.all(record["stim/quadriceps/sent"] <= 90.0)
    assert np.all(np.diff(record["wall_time"]) > 0)
    served = TrialRecord.load(tmp_path / f"device-{RIG}-subject1-rl")
    assert served.n_rows() > 1000 and served["stim/quadriceps/delivered"].max() > 30.0
    meta = json.loads((tmp_path / f"device-{RIG}-subject1-rl" / "record.json").read_text())
    assert meta["meta"]["device"]["stops"] >= 1


def test_the_documented_lab_script_stimulates_the_virtual_leg(tmp_path):
    """docs/device.md's pysciencemode script, unchanged but for the port, against ``fesmj device
    serve``: the leg moves, and the record and the Rerun recording appear."""
    import re
    import subprocess
    from pathlib import Path

    from fesmj.engine.record import TrialRecord
    from tests.device_helpers import PARTICIPANT

    doc = (Path(__file__).resolve().parent.parent / "docs" / "device.md").read_text()
    section = doc[doc.index("## A lab's script") :]
    script = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    proc, port, _ = serve(tmp_path, 60.0, "--rerun", "save")
    try:
        lab = subprocess.run(
            [sys.executable, "-u", "-c", script.replace("/dev/pts/3", port)],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            timeout=60,
        )
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=60)
    assert lab.returncode == 0, lab.stdout
    assert "Ack received by rehastim: StartChannelListModeAck" in lab.stdout
    folder = tmp_path / f"device-{RIG}-{PARTICIPANT}"
    record = TrialRecord.load(folder)
    delivered = record["stim/quadriceps/delivered"]
    assert {60.0, 75.0} <= set(np.unique(delivered))
    assert np.degrees(record["sensor/knee_angle"].max()) > 20.0
    assert (folder / "device.rrd").stat().st_size > 0
    names = [p[1] for p in record.meta["device"]["packets"]]
    assert names.count("StartChannelListMode") == 4  # two starts, two pauses (duration given)
    assert record.meta["device"]["problems"] == []
