"""Gains and currents of paper 004's tracking controllers on the virtual tracking legs.

    python -m fesmj.scenarios.asynchronous.tuning [async-rise|switched ...] [--participant P ...]
        [--executor E] [--workers N]

Paper 004 reports no gains: they "were adjusted in pretrial tests" with the 2-s moving RMS error
(section 4.4.5), "targeting 5 degrees of RMS error" (section 5.4.6), the same for both protocols but
for the scaling factor k_s (section 4.4.5, footnote 4). Here, per leg and protocol (A16, C64):

* the shape of the gains is common (:data:`SHAPES`; RISE: alpha1, alpha2 > the conditions (4-27),
  beta, nu0 = 0, Delta t 5 ms; switched: alpha0, alpha1 > 1/2, k2 = k1, k3; the switched
  controller's per-channel gains are scaled by the inverse of each channel's effectiveness,
  :func:`fesmj.scenarios.asynchronous.tracking.channel_weights`);
* one scale (RISE's ks, the switched controller's k) is found by bisection (on its logarithm) so
  that the baseline RMS error of a :data:`~fesmj.scenarios.asynchronous.tracking.TUNING_DURATION`-s
  trial is 5 deg (:data:`~fesmj.scenarios.asynchronous.tracking.BASELINE_TARGET`);
* the current is the lowest of the RehaStim's 2 mA grid at which, with that scale, the largest
  delivered pulse width after the onset of steady tracking stays within :data:`PULSE_WIDTH_LIMIT` of
  the device's 500 us: section 4.4.5's rule ("small enough so that there is a sufficient range of
  pulsewidth values corresponding to the desired range of motion ... large enough so that the
  pulsewidth does not saturate"); paper 004 reports the means that rule gave (65 mA A16, 85 mA C64
  in Ch. 4) and fixed 70 mA in Ch. 5.

The results are written into each leg's ``[gains.async-rise]`` / ``[gains.switched]`` (the rest of
the file is kept), with their source; then regenerate the golden values.
"""

from __future__ import annotations

import argparse
import math
import sys
import tomllib
from collections.abc import Sequence
from typing import Any

SHAPES = {
    "async-rise": {"alpha1": 2.0, "alpha2": 2.0, "beta": 20.0, "nu0": 0.0, "transition": 0.005},
    "switched": {"alpha0": 1.0, "alpha1": 2.0, "k2_of_k1": 1.0, "k3": 5.0},
}
SCALE = {"async-rise": "ks", "switched": "k"}
PULSE_WIDTH_LIMIT = (
    0.9  #: of the device's 500 us: the fresh tracking's largest pulse may use this much
)
SCALE_RANGE = (0.5, 2000.0)  #: bisection range of the scale (us per rad/s)
CURRENTS = [2.0 * i for i in range(5, 64)]  #: mA: 10 ... 126


def trial_metrics(
    controller: str, leg: str, protocol: str, current: float, scale: float
) -> dict[str, float]:
    """Baseline RMS (deg) and the largest delivered pulse width after the onset (us) of a tuning
    trial."""
    import numpy as np

    from fesmj.experiment.trial import run_trial
    from fesmj.scenarios.asynchronous import tracking as at

    spec = at.tracking_trial(
        "tuning",
        controller,
        leg,
        protocol,
        at.TUNING_DURATION,
        scale=scale,
        current_mA=current,
        shape=SHAPES[controller],
    )
    result = run_trial(spec)
    rec, m = result.record, result.metrics
    late = rec.time >= m["onset_s"]
    peak = max(float(np.max(rec[f"stim/{c}/delivered"][late])) for c in spec.stimulator["channels"])
    return {"baseline_rms_deg": m["baseline_rms_deg"], "peak_us": peak}


def tune_scale(
    controller: str, leg: str, protocol: str, current: float, steps: int = 9
) -> tuple[float, dict]:
    """The scale giving the 5-deg baseline at ``current`` (the baseline falls as the scale
    grows)."""
    from fesmj.scenarios.asynchronous.tracking import BASELINE_TARGET

    lo, hi = SCALE_RANGE
    best = None
    for _ in range(steps):
        mid = math.sqrt(lo * hi)
        m = trial_metrics(controller, leg, protocol, current, mid)
        if best is None or abs(m["baseline_rms_deg"] - BASELINE_TARGET) < abs(
            best[1]["baseline_rms_deg"] - BASELINE_TARGET
        ):
            best = (mid, m)
        lo, hi = (lo, mid) if m["baseline_rms_deg"] < BASELINE_TARGET else (mid, hi)
    return float(f"{best[0]:.4g}"), best[1]


def tune_leg(item: tuple[str, str, str]) -> dict[str, Any]:
    """Current and scale of one (controller, leg, protocol): bisection over the current grid for the
    lowest current whose tuned trial keeps its largest pulse within the limit."""
    controller, leg, protocol = item
    limit = PULSE_WIDTH_LIMIT * 500.0
    cache: dict[float, tuple[float, dict]] = {}

    def tuned(i: float) -> tuple[float, dict]:
        if i not in cache:
            cache[i] = tune_scale(controller, leg, protocol, i)
        return cache[i]

    lo, hi = 0, len(CURRENTS) - 1
    while lo < hi:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if tuned(CURRENTS[mid])[1]["peak_us"] <= limit else (mid + 1, hi)
    current = CURRENTS[lo]
    scale, m = tuned(current)
    return {
        "controller": controller,
        "leg": leg,
        "protocol": protocol,
        "current_mA": current,
        "scale": scale,
        **m,
    }


def write_gains(results: Sequence[dict[str, Any]]) -> None:
    """Put the tuned values into the legs' participant files (``[gains.<controller>]``)."""
    from fesmj.models import participants_dir
    from fesmj.scenarios.asynchronous.virtual_legs import RIG, to_toml

    by_leg: dict[str, list[dict[str, Any]]] = {}
    for r in results:
        by_leg.setdefault(r["leg"], []).append(r)
    for leg, rows in by_leg.items():
        path = participants_dir(RIG) / f"{leg}.toml"
        data = tomllib.loads(path.read_text())
        for r in rows:
            ctl = r["controller"]
            table = data.setdefault("gains", {}).setdefault(ctl, {"source": "", **SHAPES[ctl]})
            table.update(SHAPES[ctl])
            table[f"{SCALE[ctl]}_{r['protocol']}"] = r["scale"]
            table[f"current_mA_{r['protocol']}"] = r["current_mA"]
            table["source"] = (
                "python -m fesmj.scenarios.asynchronous.tuning: the scale to a 5-deg baseline RMS, "
                "the lowest "
                "2 mA current whose largest pulse stays within 90 % of 500 us (tuning trials of 24 "
                "s)"
            )
        path.write_text(to_toml(data))


def main(argv: Sequence[str] | None = None) -> int:
    from fesmj.experiment.executors import BACKENDS, make_executor
    from fesmj.scenarios.asynchronous.virtual_legs import COHORTS

    ap = argparse.ArgumentParser(
        prog="python -m fesmj.scenarios.asynchronous.tuning",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("controllers", nargs="*", default=list(SHAPES))
    ap.add_argument("--participant", action="append")
    ap.add_argument("--executor", choices=BACKENDS, default="process")
    ap.add_argument("--workers", type=int)
    args = ap.parse_args(list(argv) if argv is not None else None)
    legs = args.participant or [stem for stem, _ in COHORTS["tracking"].legs()]
    items = [(c, leg, p) for c in args.controllers for leg in legs for p in ("C64", "A16")]
    results = make_executor(args.executor, args.workers, None).map(tune_leg, items)
    for r in results:
        print(
            f"{r['controller']:10s} {r['leg']:22s} {r['protocol']}: {r['current_mA']:.0f} mA, "
            f"{SCALE[r['controller']]} "
            f"{r['scale']:g}, baseline {r['baseline_rms_deg']:.2f} deg, largest pulse "
            f"{r['peak_us']:.0f} us"
        )
    write_gains(results)
    return 0


if __name__ == "__main__":
    sys.exit(main())
