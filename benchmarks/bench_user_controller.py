"""The README's custom controller (``BangBang``) two ways, side by side in one process: as a
plain-Python ``fesmj.Controller`` (the README's route before ``fesmj.control_law``; the Python
loop) and as a ``fesmj.control_law`` (the compiled loop). Each round builds and runs the README's
trial (leg extension, subject1-rl, 8 s) with each, alternating; medians of the rounds. The first,
untimed round loads (or compiles) the compiled structure; its cost is printed apart.

    python benchmarks/bench_user_controller.py [--rounds 7] [--seconds 8]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

import fesmj
from fesmj import Controller, LawController, Simulation, Stimulator, load_participant
from fesmj.parts.trajectories import Sinusoid


class PythonBangBang(Controller):
    """The README's BangBang as it was: full stimulation below the reference, none above it."""

    name, outputs, units, signal_names = "bang-bang", ("quadriceps",), "mA", ("error",)

    def __init__(self, reference, on=70.0):
        self.reference, self.on = reference, on

    def bind(self, rig, period):
        self.iq = rig.sensor_index("knee_angle")
        super().bind(rig, period)

    def law(self, t, readings):
        error = self.reference(t)[0] - readings[self.iq]
        self.signals = [error]
        return [self.on if error > 0.0 else 0.0]


@fesmj.control_law(sensors=("knee_angle",), signals=("error",))
def bang_bang(t, q_d, knee_angle, on=70.0):
    """The README's BangBang as a control law."""
    error = q_d - knee_angle
    return (on if error > 0.0 else 0.0), error


class BangBang(LawController):
    name, outputs, units, kernel = "bang-bang", ("quadriceps",), "mA", bang_bang


def trial(kind: type, seconds: float):
    """Build and run the README's trial; (seconds taken, record, loop name)."""
    start = time.perf_counter()
    sim = Simulation(
        "leg_extension",
        load_participant("leg_extension", "subject1-rl"),
        Stimulator("amplitude", 30.0, ["quadriceps"], (0.0, 100.0), 0.1),
        kind(Sinusoid(math.radians(10), math.radians(50), 4.0)),
    )
    record = sim.run(seconds)
    loop = "python" if sim._compiled is None else "compiled"
    return time.perf_counter() - start, record, loop


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--seconds", type=float, default=8.0)
    args = parser.parse_args()
    first, _, _ = trial(BangBang, args.seconds)
    print(f"first compiled trial (loads or compiles the structure): {first:.2f} s")
    times: dict[str, list[float]] = {"python": [], "compiled": []}
    records = {}
    for _ in range(args.rounds):
        for kind in (PythonBangBang, BangBang):
            seconds, record, loop = trial(kind, args.seconds)
            times[loop].append(seconds)
            records[loop] = record
    a, b = records["python"], records["compiled"]
    same = all(np.array_equal(a[n], b[n]) for n in a.columns)
    py, comp = statistics.median(times["python"]), statistics.median(times["compiled"])
    print(f"README BangBang, {args.seconds:g} s simulated, median of {args.rounds} rounds:")
    print(f"  plain-Python Controller (Python loop): {py:.3f} s")
    print(f"  fesmj.control_law (compiled loop):     {comp:.3f} s  ({py / comp:.2f}x faster)")
    print(f"  records identical: {same}")


if __name__ == "__main__":
    main()
