"""Calibrate paper 000's virtual arm participants S1-S4 (models/arm_orthosis/participants) to the
paper's tables, with scipy directly.

    # strength -> Table IV mean inputs
    python -m fesmj.scenarios.arm.calibrate inputs  [--participant S1 ...]
    # pure delay + activation -> Table I
    python -m fesmj.scenarios.arm.calibrate emd     [--participant S1 ...] [--muscle biceps]
        [--delay-only] [--seeds N]
    # pulse fatigue -> Table IV collapse
    python -m fesmj.scenarios.arm.calibrate fatigue [--participant S1 ...]
    # section V-C's gain tuning, from several starting K (the [gains] tables)
    python -m fesmj.scenarios.arm.calibrate tune    [--participant S1 ...]
    # every target's residual, no fit
    python -m fesmj.scenarios.arm.calibrate check   [--participant S1 ...]

The delays' last steps (2026-12-15, after the protocol's trigger waits were added):
``emd --participant S4 --muscle biceps`` (with the time constant), then
``emd --delay-only --seeds 4`` for every participant (fixed-point passes on the delay, then a scan
where a residual stayed beyond 10 ms; each evaluation the mean over the trigger waits of seeds 0-3).
``fesmj calibrate`` does the same kind of fit through the executors (least squares against Table I
weighted by its SDs), e.g.:

    fesmj calibrate arm-emd-identification --participant S1 \
        --fit participant.muscles.biceps.emd=0.02:0.15 \
        --fit participant.muscles.triceps.emd=0.02:0.15 \
        --target S1-biceps-single/emd_mean_ms=118+-11 \
        --target S1-biceps-co-activation/emd_mean_ms=125+-7 \
        --target S1-triceps-single/emd_mean_ms=131+-14 \
        --target S1-triceps-co-activation/emd_mean_ms=142+-13 \
        --method lsq --max-evaluations 16

but a gradient method is lost on a measurement that moves in steps with the delay.

The targets (Table I's EMD, Table IV's mean inputs and fatigue, section V-C's gain tuning), their
parameters and fits are :mod:`fesmj.scenarios.arm.calibration_targets`'s; this module is the command
line: it runs a target's fit for each participant and prints the values, residuals and gains
tables.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from fesmj.models import participants_dir
from fesmj.scenarios.arm import calibration_targets as targets
from fesmj.scenarios.arm import common
from fesmj.scenarios.arm import emd_identification as emd_scenario
from fesmj.scenarios.arm.calibration_targets import (
    MUSCLES,
    TABLE_IV,
    fatigue_metrics,
    fit_emd,
    fit_fatigue,
    fit_inputs_with_tuning,
    measured_emd,
    paper_emd,
    participant_file,
    tune,
)
from fesmj.scenarios.arm.tuning import antagonist_tuning_trial, gains_toml

#: tune --rested: the pulse fatigue of paper 004's able-bodied cohort
#: (fesmj.scenarios.asynchronous.virtual_legs.AB_FATIGUE medians), slow enough that an 8-s tuning
#: trial does not fatigue the muscles
RESTED_FATIGUE = {"pulses": 2000.0, "min_fitness": 0.1}


# ---------------------------------------------------------------- command line


def check(who: str) -> dict[str, float]:
    """Every target's residual with the participant file as it is."""
    out = {}
    for muscle in MUSCLES:
        got, want = measured_emd(who, muscle, {}), paper_emd(who, muscle)
        for c in emd_scenario.CONDITIONS:
            out[f"emd {muscle} {c} (ms)"] = got[c] - want[c]
    m = fatigue_metrics(who, {})
    out["u_e before 70 s"] = m["mean_u_triceps_before"] - TABLE_IV["u_e"]
    out["u_f before 70 s"] = m["mean_u_biceps_before"] - TABLE_IV["u_f"]
    out["rmse before 70 s (deg)"] = m["rmse_before_70s_deg"] - TABLE_IV["rmse_before"]
    out["rmse after 70 s (deg)"] = m["rmse_after_70s_deg"] - TABLE_IV["rmse_after"]
    return out


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("target", choices=("emd", "inputs", "fatigue", "tune", "check"))
    ap.add_argument("--participant", action="append", default=None)
    ap.add_argument("--muscle", action="append", default=None, help="emd: only these muscles")
    ap.add_argument(
        "--rested",
        action="store_true",
        help=(
            "tune: on a copy with RESTED_FATIGUE (the paper tuned on a separate day, rested "
            "muscles)"
        ),
    )
    ap.add_argument(
        "--delay-only",
        action="store_true",
        help="emd: keep the file's activation rate, fit the pure delay alone",
    )
    ap.add_argument(
        "--seeds",
        type=int,
        default=1,
        help="emd, check: average the measured EMD over the trigger waits of seeds 0 .. N-1",
    )
    args = ap.parse_args(argv)
    targets.EMD_SEEDS = tuple(range(max(args.seeds, 1)))  # read by measured_emd
    for who in args.participant or common.PARTICIPANTS:
        p = common.participant(who)
        if args.target == "emd":
            for muscle in args.muscle or MUSCLES:
                r = fit_emd(who, muscle, delay_only=args.delay_only)
                print(
                    f"{who} {muscle}: emd = {r['emd']:.4f} s, "
                    f"activation_rate = {r['activation_rate']:.3f} 1/s "
                    f"(2/w = {1e3 * r['time_constant']:.0f} ms); "
                    f"residuals single {r['residual_single_ms']:+.1f} ms, "
                    f"co-activated {r['residual_co_ms']:+.1f} ms",
                    flush=True,
                )
        elif args.target == "inputs":
            start = [p.muscles[mu]["max_force"] for mu in MUSCLES]
            r = fit_inputs_with_tuning(who, start)
            print(
                f"{who}: biceps max_force = {r['max_force_biceps']:.1f} N, triceps max_force = "
                f"{r['max_force_triceps']:.1f} N; residuals u_e {r['residual_u_e']:+.4f}, "
                f"u_f {r['residual_u_f']:+.4f}; "
                f"RMSE before 70 s {r['metrics']['rmse_before_70s_deg']:.2f} deg",
                flush=True,
            )
            print(gains_toml(who, r["tuning"]["result"], r["tuning"]["rules"]), flush=True)
        elif args.target == "tune":
            path = participants_dir(common.RIG) / f"{who}.toml"
            if args.rested:
                path = participant_file(
                    who,
                    {
                        f"muscles.{mu}.fatigue.{k}": v
                        for mu in MUSCLES
                        for k, v in RESTED_FATIGUE.items()
                    },
                )
            t = tune(path)
            print(gains_toml(who, t["result"], t["rules"]), flush=True)
            # what the gains give on the participant itself (the files' "source" RMSE)
            if args.rested:
                for name in common.CONTROLLERS:
                    m = antagonist_tuning_trial(who, name, t["result"][name])
                    print(
                        f"{who} {name}: on the participant's own file 8-s RMSE "
                        f"{m['rmse']:.2f} deg, oscillation {m['oscillation']:.2f} deg",
                        flush=True,
                    )
        elif args.target == "fatigue":
            r = fit_fatigue(who)
            print(
                f"{who}: fatigue pulses = {r['pulses']:.0f}; RMSE before / after 70 s "
                f"{r['rmse_before_70s_deg']:.2f} / {r['rmse_after_70s_deg']:.2f} deg "
                f"({r['evaluations']} trials)",
                flush=True,
            )
        else:
            for k, v in check(who).items():
                print(f"{who} {k}: {v:+.3f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
