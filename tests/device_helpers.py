"""Shared set-up of the device tests: the leg's PD (paper 001's, Table 1 gains of subject1-rl),
the stimulator the lab would configure, the pure-simulation twin of a closed loop."""

from __future__ import annotations

import math
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from fesmj.engine.simulation import Simulation
from fesmj.experiment.registry import build
from fesmj.participant import load_participant
from fesmj.parts.stimulator import Stimulator

RIG, PARTICIPANT = "leg_extension", "subject1-rl"
FREQUENCY = 1000.0 / 33.0  # Hz: stimulation_interval = 33 ms
REFERENCE = {
    "type": "sinusoid",
    "low": math.radians(10.0),
    "high": math.radians(50.0),
    "period": 6.0,
}


def stimulator(comfort: float = 90.0) -> Stimulator:
    """Amplitude modulation at 1000/33 Hz, 300 us, whole mA (the virtual device's resolution)."""
    return Stimulator(
        "amplitude",
        FREQUENCY,
        ["quadriceps"],
        (0.0, 126.0),
        1.0,
        comfort_limit=comfort,
        fixed_pulse_width=300.0,
    )


def rise():
    """Paper 002's RISE with the leg scenarios' gains for subject1-rl (``fesmj.scenarios.leg``)."""
    from fesmj.scenarios.leg.common import controller

    data = controller("rise", PARTICIPANT, REFERENCE)
    return build({k: v for k, v in data.items() if k != "name"} | {"reference": build(REFERENCE)})


def pd():
    """Paper 001's PD for subject1-rl (kp 1.9, kd 0.5 on the 30-80 mA recruitment range)."""
    return build(
        {
            "type": "pd.normalised",
            "reference": build(REFERENCE),
            "kp": 1.9,
            "kd": 0.5,
            "v_min": 30.0,
            "v_max": 80.0,
        }
    )


def pure_simulation(period: float, duration: float, make=None):
    """The same controller (``make()``, default :func:`pd`) at the same period on the simulated
    leg, no link."""
    ctl = (make or pd)()
    sim = Simulation(
        RIG,
        load_participant(RIG, PARTICIPANT),
        stimulator(),
        {ctl.name: ctl},
        control_period=period,
        loop="python",
    )
    return sim.run(duration)


def serve(out: Path, duration: float, *options: str) -> tuple[subprocess.Popen, str, int]:
    """``fesmj device serve`` in its own process: (process, serial port, sensor port)."""
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "fesmj",
            "device",
            "serve",
            "--rig",
            RIG,
            "--participant",
            PARTICIPANT,
            "--duration",
            str(duration),
            "--out",
            str(out),
            *options,
        ],
        stdout=subprocess.PIPE,
        stderr=(out / "serve-stderr.log").open("w"),  # not a pipe nobody reads while it runs
        text=True,
    )
    port = sensors = None
    deadline = time.monotonic() + 60.0
    while (port is None or sensors is None) and time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        if m := re.match(r"serial port: (\S+)", line):
            port = m.group(1)
        if m := re.match(r"sensors: 127\.0\.0\.1:(\d+)", line):
            sensors = int(m.group(1))
    if port is None or sensors is None:
        proc.kill()
        raise RuntimeError(
            f"fesmj device serve did not start: {(out / 'serve-stderr.log').read_text()}"
        )
    return proc, port, sensors


def rms_deg(values: np.ndarray) -> float:
    return float(np.degrees(np.sqrt(np.mean(np.square(values)))))
