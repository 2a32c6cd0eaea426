"""Gain tuning of any scenario's controller on its first trial (Nelder-Mead).

    python -m fesmj.fit.tuning SCENARIO CONTROLLER [--participant P] [--duration S]
                           [--evaluations N] [--fixed G ...]
                           [--constraint SCENARIO:METRIC<=LIMIT ...]

Each section is self-contained. Both print the gains in the form of the participant files'
``[gains.<controller>]`` tables; copying them there is a deliberate step (then regenerate the golden
values, ``python tests/golden/regenerate.py``, and say why in the commit).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Sequence

import numpy as np

# =========================================================== any scenario: Nelder-Mead on one trial


def parse_constraint(text: str) -> tuple[str, str, float]:
    """``SCENARIO:METRIC<=LIMIT`` -> (scenario, metric, limit);
    :class:`~fesmj.errors.ParameterError` otherwise."""
    from fesmj.errors import ParameterError

    head, sep, limit = str(text).partition("<=")
    scenario, colon, metric = head.partition(":")
    try:
        value = float(limit)
    except ValueError:
        value = math.nan
    if not (sep and colon and scenario and metric and math.isfinite(value)):
        raise ParameterError(
            "constraint",
            text,
            "SCENARIO:METRIC<=LIMIT, e.g. leg-step-load:steady_state_error_low_deg<=1",
        )
    return scenario.strip(), metric.strip(), value


def tune_gains(
    scenario: str,
    controller: str,
    *,
    participant: str | None = None,
    duration: float | None = None,
    metric: str = "rms_error_deg",
    evaluations: int = 80,
    fixed: Sequence[str] = (),
    constraints: Sequence[tuple[str, str, float]] = (),
    penalty: float = 10.0,
    log: Callable[[str], None] = lambda s: None,
) -> tuple[dict[str, float], float]:
    """Tune ``controller``'s gains on the first trial of ``scenario`` (for ``participant``):
    Nelder-Mead on the logarithm of the positive numeric gains (so they stay positive; those in
    ``fixed`` stay put), minimising the trial's ``metric``, from the gains the scenario uses now.
    Paper 002 tunes RISE by hand on short trials (ks and beta first) and paper 001 "through trial
    and error"; this is the same search done systematically. A trial that fails (e.g. diverges)
    costs 90.

    ``constraints``: ``(scenario, metric, limit)`` each: the first trial of that scenario (same
    participant, the scenario's duration) runs with the same gains, and every unit by which its
    ``metric`` exceeds ``limit`` (a NaN metric counts as 10) adds ``penalty`` to the cost -- e.g.
    paper 002's Fig. 7 result (steps held within 1 deg) as a condition on the gains that minimise
    its Table II RMS. Returns the best gains (4 significant digits) and their cost (the metric when
    no constraint is violated)."""
    from scipy.optimize import minimize

    from fesmj.errors import FesmjError, ParameterError, UnknownNameError
    from fesmj.experiment.registry import table
    from fesmj.experiment.scenario import RunOptions
    from fesmj.experiment.trial import TrialSpec, run_trial

    options = RunOptions(
        controller=controller,
        duration=duration,
        participants=(participant,) if participant else None,
    )
    scenarios = table("scenario")
    base = next(j for j in scenarios[scenario].plan(options) if isinstance(j, TrialSpec))
    gains = {
        k: v
        for k, v in base.controller(controller).items()
        if isinstance(v, (int, float)) and not isinstance(v, bool)
    }
    names = [k for k, v in gains.items() if v > 0 and k not in fixed]
    checks = []
    opts = RunOptions(controller=controller, participants=(participant,) if participant else None)
    for name, key, limit in constraints:
        if name not in scenarios:
            raise UnknownNameError("constraint scenario", name, scenarios)
        spec = next((j for j in scenarios[name].plan(opts) if isinstance(j, TrialSpec)), None)
        if spec is None:
            raise ParameterError(
                "constraint",
                name,
                "a scenario whose plan has a plain trial (not only chains or tasks)",
            )
        checks.append((spec, name, key, limit))

    def cost(z) -> float:
        values = {f"{controller}.{k}": float(v) for k, v in zip(names, np.exp(z), strict=True)}
        try:
            value = float(run_trial(base.with_values(values)).metrics[metric])
        except FesmjError:
            value = 90.0
        value = value if math.isfinite(value) else 90.0
        excess, done = 0.0, {}
        for spec, name, key, limit in checks:
            if name not in done:
                try:
                    done[name] = run_trial(spec.with_values(values)).metrics
                except FesmjError:
                    done[name] = {}
            if (
                done[name] and key not in done[name]
            ):  # a mistyped metric would add the same penalty everywhere
                raise UnknownNameError(f"metric of {name}", key, done[name])
            got = float(done[name].get(key, math.nan))
            excess += max(0.0, got - limit) if math.isfinite(got) else 10.0
        log(
            f"  {values}: {metric} {value:.3f}"
            + (f", constraint excess {excess:.3f}" if checks else "")
        )
        return value + penalty * excess

    res = minimize(
        cost,
        np.log([gains[k] for k in names]),
        method="Nelder-Mead",
        options=dict(maxfev=evaluations, xatol=0.01, fatol=0.005),
    )
    best = {**gains, **{k: float(f"{v:.4g}") for k, v in zip(names, np.exp(res.x), strict=True)}}
    return best, float(res.fun)


def gains_main(argv: Sequence[str]) -> int:
    """``python -m fesmj.fit.tuning SCENARIO CONTROLLER ...``: :func:`tune_gains`, printed as a
    gains table."""
    ap = argparse.ArgumentParser(prog="python -m fesmj.fit.tuning", description=tune_gains.__doc__)
    ap.add_argument("scenario")
    ap.add_argument("controller")
    ap.add_argument("--participant")
    ap.add_argument("--duration", type=float, help="trial length (default: the scenario's)")
    ap.add_argument("--metric", default="rms_error_deg")
    ap.add_argument("--evaluations", type=int, default=80)
    ap.add_argument("--fixed", nargs="*", default=[], help="gains kept at their current value")
    ap.add_argument(
        "--constraint",
        action="append",
        default=[],
        metavar="SCENARIO:METRIC<=LIMIT",
        help="a condition on another scenario's first trial with the same gains (repeatable)",
    )
    args = ap.parse_args(list(argv))
    best, value = tune_gains(
        args.scenario,
        args.controller,
        participant=args.participant,
        duration=args.duration,
        metric=args.metric,
        evaluations=args.evaluations,
        fixed=args.fixed,
        constraints=[parse_constraint(c) for c in args.constraint],
        log=lambda s: print(s, flush=True),
    )
    print(
        f"\n[gains.{args.controller}]   # {args.metric} {value:.3f} on {args.scenario}"
        f"{' (' + args.participant + ')' if args.participant else ''}"
    )
    print(f'source = "python -m fesmj.fit.tuning {" ".join(argv)}"')
    for k, v in best.items():
        print(f"{k} = {v!r}")
    return 0


# ================================================================ entry point


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if len(argv) >= 2 and not argv[0].startswith("-"):
        return gains_main(argv)
    print(__doc__.split("\n\n")[1], file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
