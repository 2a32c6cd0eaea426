"""Control-loop jitter against the virtual RehaStim 2: paper 001's PD on the leg at 50, 100 and
200 Hz through the pysciencemode backend, the serial line (a pseudo-terminal) and ``fesmj device
serve`` (its own process), on this machine.

    python benchmarks/bench_device.py [--seconds 3] [--rounds 3]

Per rate and round, :class:`fesmj.device.runner.RealTimeRunner` runs ``--seconds`` of wall
time; the rates run interleaved (50, 100, 200, 50, ...) so a change in the machine's load falls
on all of them, and the table gives the median over rounds of each statistic:

  lateness   how long after its deadline a tick started (sleep, then spin the last 1 ms)
  send->ack  from the tick's start to pysciencemode's reading of the device's acknowledgement
  overruns   ticks that started more than one period late (their missed ticks are skipped)

The safety limits on lateness are lifted here (the run measures them instead of stopping).
"""

from __future__ import annotations

import argparse
import signal
import statistics
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from fesmj.device.backend import SciencemodeStimulator  # noqa: E402
from fesmj.device.runner import LineSource, RealTimeRunner  # noqa: E402
from tests.device_helpers import RIG, pd, serve, stimulator  # noqa: E402

RATES = (50.0, 100.0, 200.0)


def one_run(backend, stream: LineSource, rate: float, seconds: float) -> dict[str, float]:
    sources = {name: stream.source(name) for name in ("knee_angle", "knee_velocity")}
    runner = RealTimeRunner(
        RIG,
        [pd()],
        backend,
        sources,
        1.0 / rate,
        seconds,
        max_overruns=10**9,
        max_lateness=10.0,
        max_sensor_age=1.0,
    )
    record = runner.run()
    late, ack = record["loop/lateness"] * 1000.0, record["loop/compute"] * 1000.0
    return {
        "ticks": float(len(late)),
        "late_p50": float(np.percentile(late, 50)),
        "late_p99": float(np.percentile(late, 99)),
        "late_max": float(late.max()),
        "ack_p50": float(np.percentile(ack, 50)),
        "ack_p99": float(np.percentile(ack, 99)),
        "overruns": float(runner.overruns),
        "expected": rate * seconds,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    results: dict[float, list[dict[str, float]]] = {r: [] for r in RATES}
    with tempfile.TemporaryDirectory() as out:
        proc, port, sensor_port = serve(Path(out), 3600.0)
        try:  # one connection for every run (the virtual device serves one)
            stream = LineSource(sensor_port)
            with SciencemodeStimulator(stimulator(), port, step=1.0, ack_timeout=1.0) as backend:
                for _ in range(args.rounds):
                    for rate in RATES:
                        results[rate].append(one_run(backend, stream, rate, args.seconds))
            stream.close()
        finally:
            proc.send_signal(signal.SIGINT)
            proc.communicate(timeout=60)
    print(
        "| control rate | ticks run / due | lateness p50 | p99 | max | send->ack p50 | p99 "
        "| overruns |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for rate in RATES:
        m = {k: statistics.median(r[k] for r in results[rate]) for k in results[rate][0]}
        print(
            f"| {rate:g} Hz | {m['ticks']:.0f} / {m['expected']:.0f} | {m['late_p50']:.2f} ms "
            f"| {m['late_p99']:.2f} ms | {m['late_max']:.2f} ms | {m['ack_p50']:.2f} ms "
            f"| {m['ack_p99']:.2f} ms | {m['overruns']:.0f} |"
        )


if __name__ == "__main__":
    main()
