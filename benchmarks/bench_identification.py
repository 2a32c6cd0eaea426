"""CPU time of leg-identification's fit (``scenarios/leg/isometric.py::identify``) in this checkout
and in a git revision's ``isometric.py``, side by side in one process on the same sessions
(interleaved rounds, medians of ``time.process_time``: the CPU of every thread, BLAS's included),
and how far apart their estimates are (this checkout's fit runs BLAS on one thread, which moves
them by up to 4e-7 relative; to the bit otherwise).

    python benchmarks/bench_identification.py --baseline main --rounds 3 [--leg subject1-rl ...]

The sessions (recruitment, step, fatigue days) are simulated once per leg with this checkout (seed
0, nothing saved); the revision's module is read with ``git show REV:scenarios/leg/isometric.py``.
"""

from __future__ import annotations

import argparse
import statistics
import time
import types
from dataclasses import asdict

from revisions import module_at

from fesmj.experiment.trial import run_trial
from fesmj.scenarios.leg import common, identification
from fesmj.scenarios.leg import isometric as candidate

PARAMETERS = ("v_min", "v_max", "A", "w", "delay", "T_f", "phi_min", "T_r", "phi0", "phi_r0")


def revision_module(rev: str) -> types.ModuleType:
    """``scenarios/leg/isometric.py`` at git revision ``rev`` as a module of its own."""
    return module_at(rev, "scenarios/leg/isometric.py", "isometric_baseline")


def sessions(legs: list[str]) -> list[tuple[dict, object]]:
    """``(days, protocol)`` that each leg's identification task hands to ``identify``."""
    captured = []
    real = identification.identify

    def spy(days, protocol, *args, **kwargs):
        captured.append((days, protocol))
        return real(days, protocol, *args, **kwargs)

    identification.identify = spy
    try:
        for leg in legs:
            identification.identify_leg({"leg": leg, "seed": 0}, run_trial)
    finally:
        identification.identify = real
    return captured


def identify_all(module, data) -> list:
    """``module.identify`` on every leg's sessions, with the module's own Day and Protocol."""
    out = []
    for days, protocol in data:
        own = {k: module.Day(d.t, d.torque, d.current, d.dt) for k, d in days.items()}
        fields = [getattr(protocol, f) for f in protocol.__dataclass_fields__]
        out.append(module.identify(own, module.Protocol(*fields)))
    return out


def largest_difference(baseline: list, candidate: list) -> float:
    """The largest ``|b - c| / |b|`` over the paper's and the corrected estimates of every leg."""
    worst = 0.0
    for (pb, eb, _), (pc, ec, _) in zip(baseline, candidate, strict=True):
        for b, c in ((pb, pc), (eb, ec)):
            for name in PARAMETERS:
                x, y = getattr(b, name), getattr(c, name)
                worst = max(worst, abs(x - y) / max(abs(x), 1e-300))
    return worst


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", default="main", help="git revision (default: main)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--leg", action="append", help="(repeatable; default: the six legs)")
    args = ap.parse_args()
    baseline = revision_module(args.baseline)
    data = sessions(args.leg or list(common.LEGS))
    results = [identify_all(m, data) for m in (baseline, candidate)]  # also warms both up
    same = all(
        asdict(pb) == asdict(pc) and asdict(eb) == asdict(ec) and nb == nc
        for (pb, eb, nb), (pc, ec, nc) in zip(*results, strict=True)
    )
    print(f"same estimates, fit RMS and passes to the bit: {same}")
    print(f"largest relative difference of an estimate: {largest_difference(*results):.1e}")
    times: dict[str, list[float]] = {"baseline": [], "candidate": []}
    for _ in range(args.rounds):
        for name, module in (("baseline", baseline), ("candidate", candidate)):
            start = time.process_time()
            identify_all(module, data)
            times[name].append(time.process_time() - start)
    b, c = (statistics.median(times[k]) for k in ("baseline", "candidate"))
    print(
        f"identify on {len(data)} legs, median of {args.rounds} rounds: {args.baseline} {b:.3f} s, "
        f"this checkout {c:.3f} s ({b / c:.2f}x)"
    )


if __name__ == "__main__":
    main()
