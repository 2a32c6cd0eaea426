"""Calibrate paper 000's virtual arm participants S1-S4 (models/arm_orthosis/participants) to the
paper's tables, with scipy directly.

    python -m fesmj.scenarios.arm.calibrate inputs  [--participant S1 ...]   # strength -> Table IV mean inputs
    python -m fesmj.scenarios.arm.calibrate emd     [--participant S1 ...] [--muscle biceps] [--delay-only] [--seeds N]
                                                                     # pure delay + activation -> Table I
    python -m fesmj.scenarios.arm.calibrate fatigue [--participant S1 ...]   # pulse fatigue -> Table IV collapse
    python -m fesmj.scenarios.arm.calibrate tune    [--participant S1 ...]   # section V-C's gain tuning, from
                                                                     # several starting K (the [gains] tables)
    python -m fesmj.scenarios.arm.calibrate check   [--participant S1 ...]   # every target's residual, no fit

The delays' last steps (2026-12-15, after the protocol's trigger waits were added): ``emd --participant
S4 --muscle biceps`` (with the time constant), then ``emd --delay-only --seeds 4`` for every participant
(fixed-point passes on the delay, then a scan where a residual stayed beyond 10 ms; each evaluation the
mean over the trigger waits of seeds 0-3). ``fesmj calibrate`` does the same
kind of fit through the executors (least squares against Table I weighted by its SDs), e.g.:

    fesmj calibrate arm-emd-identification --participant S1 \
        --fit participant.muscles.biceps.emd=0.02:0.15 --fit participant.muscles.triceps.emd=0.02:0.15 \
        --target S1-biceps-single/emd_mean_ms=118+-11 --target S1-biceps-co-activation/emd_mean_ms=125+-7 \
        --target S1-triceps-single/emd_mean_ms=131+-14 --target S1-triceps-co-activation/emd_mean_ms=142+-13 \
        --method lsq --max-evaluations 16

but a gradient method is lost on a measurement that moves in steps with the delay.

Organisation (so that the rest can move onto ``fesmj.fit.calibrate`` too): one function per
target, ``<target>_residuals(who, x, base) -> residuals`` (``x`` the fitted parameters in the order of
``<TARGET>_PARAMETERS``, addressed like ``participant.muscles.biceps.emd``; ``base`` other overrides
held fixed), and one ``fit_<target>`` that minimises it. The trials are the scenarios' own
(``fesmj.scenarios.arm.emd_identification.spec``, ``arm_fatigue.spec``), with the values set through
``TrialSpec.with_values``; nothing here changes a file: the printed values, residuals and this
command are what the participant files record as provenance.

Targets (paper 000):

* ``emd``: Table I, single-muscle and co-activated EMD per participant and muscle, as the paper's
  protocol measures it (``arm-emd-identification``: 20 Hz, 80 % of saturation, first confirmed encoder
  count). Parameters per muscle: the pure delay ``emd`` and the activation time constant 2 / w
  (``activation_rate`` w), bounded to 30-200 ms. The protocol measures delay + first-pulse wait +
  force build-up until one count, so the two conditions (which differ in the build-up: the
  co-activated arm rests elsewhere, stiffer, the muscle weaker) constrain both (``fit_emd``: grid
  over the time constant, the delay from the mean residual; the measured values carry the
  first-pulse wait's noise, about 3 ms for a mean over 18 steps at 20 Hz).
* ``inputs``: Table IV, mean normalised inputs before 70 s (u_e 0.12 triceps, u_f 0.14 biceps) of the
  PD-DC 0-70 s tracking trial (``arm-fatigue``'s trial, 70 s). Parameters: ``max_force`` of biceps and
  triceps, with the gains retuned at every pass (``fit_inputs_with_tuning``: the high-gain controller's
  inputs depend on its gains at least as much as on the strength, and the tuned gains scale as 1 / F);
  ``fit_inputs`` (``least_squares`` with the file's gains held) is kept for comparison: with fixed gains
  a stronger arm rings more and *raises* the mean inputs.
* ``fatigue`` (its result was not adopted: models/arm_orthosis/README.md, "Fatigue (Table IV) --
  calibrated, and rejected"): Table IV, RMSE before 70 s (6.68 deg) and after (27.4 deg) of the 2-minute PD-DC trial.
  Parameter: the pulse fatigue's ``pulses`` N_f (both muscles, the same); residuals the logs of the
  simulated over the paper's RMSEs; ``scipy.optimize.minimize_scalar`` (bounded, log N_f).
* ``tune``: the section V-C gain tuning (``fesmj.scenarios.arm.tuning.tune_antagonist``) of the participant file,
  from several starting K (``TUNING_STARTS``).
"""

from __future__ import annotations

import argparse
import math
import re
import sys
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares, minimize_scalar

from fesmj.errors import ParameterError
from fesmj.experiment.trial import TrialSpec, run_trial
from fesmj.models import participants_dir
from fesmj.scenarios.arm import common
from fesmj.scenarios.arm import emd_identification as emd_scenario
from fesmj.scenarios.arm import fatigue as fatigue_scenario
from fesmj.scenarios.arm.tuning import (
    ANTAGONIST_RULES,
    antagonist_tuning_trial,
    gains_toml,
    tune_antagonist,
)

MUSCLES = common.CHANNELS
TIME_CONSTANTS = tuple(round(0.03 + 0.01 * i, 3) for i in range(18))  #: s, 2 / w grid, 30-200 ms
#: s, pure delay: at least the excitation-contraction part (Begovic et al. 2014: EMG onset to muscle-fibre
#: motion 28.6 +- 6.3 ms, voluntary; 20 ms is about its mean - 1.3 SD), at most Table I's largest value
EMD_BOUNDS = (0.020, 0.150)
#: s: where the fixed-point passes leave a residual beyond 10 ms, delays within +/- SCAN_SPAN of the best
#: are tried every SCAN_STEP (the single-muscle condition's steps share one count boundary, so the
#: measured mean moves in jumps of 5-15 ms as the delay changes: arm-emd-identification's docstring)
SCAN_SPAN, SCAN_STEP = 0.020, 0.002
TABLE_IV = {"u_e": 0.12, "u_f": 0.14, "rmse_before": 6.68, "rmse_after": 27.4}
FORCE_BOUNDS = (10.0, 400.0)  #: N
PULSES_BOUNDS = (50.0, 5000.0)  #: N_f
#: tune --rested: the pulse fatigue of paper 004's able-bodied cohort (fesmj.scenarios.asynchronous.virtual_legs.AB_FATIGUE medians),
#: slow enough that an 8-s tuning trial does not fatigue the muscles
RESTED_FATIGUE = {"pulses": 2000.0, "min_fitness": 0.1}
TUNING_STARTS = (
    50.0,
    80.0,
    125.0,
    200.0,
    320.0,
    500.0,
    800.0,
)  #: us per rad/s: starting K of the section V-C tuning


def _with(spec: TrialSpec, values: Mapping[str, float]) -> TrialSpec:
    return spec.with_values({f"participant.{k}": v for k, v in values.items()})


# ---------------------------------------------------------------- EMD (Table I)

#: Seeds of the EMD protocol's trigger waits a measured EMD is averaged over (``emd --seeds N``: 0 .. N-1).
EMD_SEEDS: tuple[int, ...] = (0,)


def measured_emd(who: str, muscle: str, values: Mapping[str, float]) -> dict[str, float]:
    """Measured mean EMD (ms) of ``muscle`` in both conditions of ``arm-emd-identification`` with
    participant ``values`` (dotted paths without ``participant.``), averaged over :data:`EMD_SEEDS`."""
    return {
        c: float(
            np.mean(
                [
                    run_trial(_with(emd_scenario.spec(who, muscle, c, seed=seed), values)).metrics[
                        "emd_mean_ms"
                    ]
                    for seed in EMD_SEEDS
                ]
            )
        )
        for c in emd_scenario.CONDITIONS
    }


def paper_emd(who: str, muscle: str) -> dict[str, float]:
    t = common.table_i(who)
    return {"single": t[f"emd_{muscle}_ms"], "co-activation": t[f"emd_co_{muscle}_ms"]}


def emd_residuals(
    who: str, muscle: str, x: Sequence[float], base: Mapping[str, float] = {}
) -> np.ndarray:
    """Measured - Table I (ms), single and co-activated, for pure delay ``x[0]`` (s) and activation
    time constant ``x[1]`` = 2 / w (s)."""
    values = {
        **base,
        f"muscles.{muscle}.emd": float(x[0]),
        f"muscles.{muscle}.activation_rate": 2.0 / float(x[1]),
    }
    got, want = measured_emd(who, muscle, values), paper_emd(who, muscle)
    return np.array([got[c] - want[c] for c in emd_scenario.CONDITIONS])


def fit_emd(
    who: str,
    muscle: str,
    base: Mapping[str, float] = {},
    grid: Sequence[float] = TIME_CONSTANTS,
    log=print,
    delay_only: bool = False,
) -> dict[str, float]:
    """Grid over the activation time constant 2 / w, one trial pair each at a reference delay (the
    measurement is delay + a bias that does not depend on the delay, so the delay only shifts both
    residuals). The time constant sets the *difference* of the two conditions' residuals; that
    difference is noisy (the first-pulse waits and the count boundaries, +/- 10 ms between
    neighbouring grid points), so a straight line is fitted to it over the grid (least squares) and
    the time constant where the line is nearest zero is taken; the delay then comes from the mean
    residual, with fixed-point passes on the delay alone until both residuals are within 10 ms (at
    most four), then, if they are not, a scan of delays around the best (``SCAN_SPAN``). With ``delay_only`` the participant's activation rate is kept and only the passes run."""
    p = common.participant(who).muscles[muscle]
    ref = float(p["emd"])
    if delay_only:
        tc, delay = 2.0 / float(p["activation_rate"]), ref
    else:
        rows = []
        for tc in grid:
            r = emd_residuals(who, muscle, (ref, tc), base)
            log(
                f"  {who} {muscle}: 2/w {1e3 * tc:.0f} ms at delay {1e3 * ref:.1f} ms -> residuals "
                f"{r[0]:+.1f} / {r[1]:+.1f} ms"
            )
            rows.append((tc, float(r[0]), float(r[1])))
        tcs, single, co = (np.array(c) for c in zip(*rows))
        slope, intercept = np.polyfit(tcs, single - co, 1)
        mean_line = np.polyfit(tcs, 0.5 * (single + co), 1)
        fine = np.linspace(tcs[0], tcs[-1], 171)
        delays = ref - 1e-3 * np.polyval(mean_line, fine)
        allowed = (delays >= EMD_BOUNDS[0]) & (delays <= EMD_BOUNDS[1])
        cost = np.where(allowed, np.abs(slope * fine + intercept), np.inf)
        k = (
            int(np.argmin(cost))
            if allowed.any()
            else int(np.argmin(np.abs(delays - EMD_BOUNDS[0])))
        )
        tc, delay = float(fine[k]), float(np.clip(delays[k], *EMD_BOUNDS))
        log(
            f"  {who} {muscle}: difference single - co = {intercept:+.1f} {slope * 1e-3:+.3f} x (2/w in ms) ms "
            f"(residual SD {float(np.std(single - co - (slope * tcs + intercept))):.1f} ms) -> 2/w {1e3 * tc:.0f} ms"
        )
    best = None
    for _ in range(4):
        r = emd_residuals(who, muscle, (delay, tc), base)
        log(
            f"  {who} {muscle}: 2/w {1e3 * tc:.0f} ms, delay {1e3 * delay:.1f} ms -> residuals "
            f"{r[0]:+.1f} / {r[1]:+.1f} ms"
        )
        if best is None or np.max(np.abs(r)) < np.max(np.abs(best[1])):
            best = (delay, r)
        if np.max(np.abs(r)) <= 10.0:
            break
        delay = float(np.clip(delay - 1e-3 * float(np.mean(r)), *EMD_BOUNDS))
    if (
        np.max(np.abs(best[1])) > 10.0
    ):  # the measurement moves in steps with the delay: scan around the best
        for d in np.arange(best[0] - SCAN_SPAN, best[0] + SCAN_SPAN + 1e-9, SCAN_STEP):
            if EMD_BOUNDS[0] <= d <= EMD_BOUNDS[1]:
                r = emd_residuals(who, muscle, (float(d), tc), base)
                log(
                    f"  {who} {muscle}: scan: delay {1e3 * d:.1f} ms -> residuals {r[0]:+.1f} / {r[1]:+.1f} ms"
                )
                if np.max(np.abs(r)) < np.max(np.abs(best[1])):
                    best = (float(d), r)
    delay, r = (
        best  # the evaluated delay with the smallest largest residual (the measurement is not smooth in it)
    )
    return {
        "emd": delay,
        "time_constant": tc,
        "activation_rate": 2.0 / tc,
        "residual_single_ms": float(r[0]),
        "residual_co_ms": float(r[1]),
    }


# ---------------------------------------------------------------- mean inputs (Table IV, t < 70 s)


def inputs_spec(who: str, duration: float = fatigue_scenario.SPLIT) -> TrialSpec:
    return fatigue_scenario.spec("pd-dc", who, duration)


def inputs_residuals(who: str, x: Sequence[float], base: Mapping[str, float] = {}) -> np.ndarray:
    """Mean u_e - 0.12 and mean u_f - 0.14 over the first 70 s of PD-DC tracking, for biceps and
    triceps ``max_force`` exp(x[0]), exp(x[1]) (N)."""
    values = {
        **base,
        "muscles.biceps.max_force": math.exp(x[0]),
        "muscles.triceps.max_force": math.exp(x[1]),
    }
    m = run_trial(_with(inputs_spec(who), values)).metrics
    return np.array(
        [m["mean_u_triceps_before"] - TABLE_IV["u_e"], m["mean_u_biceps_before"] - TABLE_IV["u_f"]]
    )


def fit_inputs(
    who: str, start: Sequence[float], base: Mapping[str, float] = {}
) -> dict[str, float]:
    """``least_squares`` over log(max_force) of (biceps, triceps) from ``start`` (N)."""
    lo, hi = (math.log(b) for b in FORCE_BOUNDS)
    fit = least_squares(
        lambda x: inputs_residuals(who, x, base),
        np.log(np.asarray(start, float)),
        bounds=([lo, lo], [hi, hi]),
        diff_step=0.05,
        xtol=1e-3,
        ftol=1e-4,
        max_nfev=30,
    )
    return {
        "max_force_biceps": math.exp(fit.x[0]),
        "max_force_triceps": math.exp(fit.x[1]),
        "residual_u_e": float(fit.fun[0]),
        "residual_u_f": float(fit.fun[1]),
        "evaluations": int(fit.nfev),
    }


def participant_file(who: str, values: Mapping[str, float], folder: str | None = None) -> Path:
    """A copy of participant ``who``'s file with ``values`` (dotted paths ``<table>.<key>``, e.g.
    ``muscles.biceps.max_force``, ``gains.pd-dc.K``) replaced, in a temporary folder: the tuning
    reads a participant by name or path, so a candidate participant is a file."""
    text = (participants_dir(common.RIG) / f"{who}.toml").read_text().split("\n")
    for path, value in values.items():
        table, key = path.rsplit(".", 1)
        section, hit = None, False
        for i, line in enumerate(text):
            m = re.match(r"^\[([^\]]+)\]", line)
            if m:
                section = m.group(1)
            elif section == table and re.match(rf"^{re.escape(key)}\s*=", line):
                text[i] = f"{key} = {value!r}"
                hit = True
        if not hit:
            raise KeyError(path)
    out = Path(folder or tempfile.mkdtemp(prefix="calibrate_arm_")) / f"{who}.toml"
    out.write_text("\n".join(text))
    return out


def tune(path: Path, starts: Sequence[float] = TUNING_STARTS) -> dict:
    """Section V-C's tuning (:func:`fesmj.scenarios.arm.tuning.tune_antagonist`) of the participant file ``path``,
    from each starting K in ``starts`` (the paper tuned "on a separate day to find initial control
    gains"; the automated procedure needs a start whose first trial does not already ring, which
    depends on the participant's strength); the result with the lowest PD-DC RMSE."""
    best = None
    for K0 in starts:
        rules = replace(ANTAGONIST_RULES, K0=K0)
        try:
            r = tune_antagonist(str(path), rules=rules)
        except ParameterError:  # no non-oscillating PD-A from this start
            continue
        if best is None or r["rmse"]["pd-dc"] < best[0]["rmse"]["pd-dc"]:
            best = (r, rules)
    if best is None:
        raise RuntimeError(f"no tuning start in {starts} gave gains for {path}")
    return {"result": best[0], "rules": best[1]}


def inputs_with_tuning(who: str, forces: Sequence[float]) -> dict:
    """Mean inputs before 70 s with the gains the section V-C tuning finds for biceps / triceps
    ``max_force`` = ``forces`` (N): (the 70-s PD-DC metrics, the tuning)."""
    folder = tempfile.mkdtemp(prefix="calibrate_arm_")
    path = participant_file(
        who,
        {
            "muscles.biceps.max_force": float(forces[0]),
            "muscles.triceps.max_force": float(forces[1]),
        },
        folder,
    )
    tuned = tune(path)
    gains = {f"gains.pd-dc.{k}": v for k, v in tuned["result"]["pd-dc"].items()}
    gains.update({f"gains.pd-a.{k}": v for k, v in tuned["result"]["pd-a"].items()})
    path = participant_file(
        who,
        {
            "muscles.biceps.max_force": float(forces[0]),
            "muscles.triceps.max_force": float(forces[1]),
            **gains,
        },
        folder,
    )
    spec = replace(
        inputs_spec(who),
        participant=str(path),
        controllers=[common.controller("pd-dc", str(path), common.reference())],
    )
    return {"metrics": run_trial(spec).metrics, "tuning": tuned}


def fit_inputs_with_tuning(who: str, start: Sequence[float], log=print, passes: int = 4) -> dict:
    """Fixed-point passes on the two strengths with the tuning redone at each: with gains retuned for
    each strength, the normalised input a task needs scales as 1 / F (eq 17: u = K e2 / span, and the
    tuned K scales as 1 / F), so F <- F u / u_target per muscle; stops when both inputs are within
    0.01 of Table IV's."""
    forces = [float(f) for f in start]
    for _ in range(passes):
        out = inputs_with_tuning(who, forces)
        m = out["metrics"]
        u = (m["mean_u_biceps_before"], m["mean_u_triceps_before"])
        log(
            f"  {who}: max_force biceps {forces[0]:.1f} N, triceps {forces[1]:.1f} N -> u_f {u[0]:.3f}, u_e {u[1]:.3f}, "
            f"RMSE before 70 s {m['rmse_before_70s_deg']:.2f} deg; gains {out['tuning']['result']['pd-dc']}"
        )
        if abs(u[0] - TABLE_IV["u_f"]) <= 0.01 and abs(u[1] - TABLE_IV["u_e"]) <= 0.01:
            break
        forces = [
            float(np.clip(f * ui / target, *FORCE_BOUNDS))
            for f, ui, target in zip(forces, u, (TABLE_IV["u_f"], TABLE_IV["u_e"]))
        ]
    return {
        "max_force_biceps": forces[0],
        "max_force_triceps": forces[1],
        "residual_u_f": u[0] - TABLE_IV["u_f"],
        "residual_u_e": u[1] - TABLE_IV["u_e"],
        "tuning": out["tuning"],
        "metrics": m,
    }


# ---------------------------------------------------------------- fatigue (Table IV, before / after 70 s)


def fatigue_metrics(
    who: str, values: Mapping[str, float], duration: float = 120.0
) -> dict[str, float]:
    return run_trial(_with(fatigue_scenario.spec("pd-dc", who, duration), values)).metrics


def fatigue_residuals(who: str, x: Sequence[float], base: Mapping[str, float] = {}) -> np.ndarray:
    """log(RMSE before 70 s / 6.68) and log(RMSE after 70 s / 27.4) (paper 000 Table IV) for pulse
    fatigue N_f = exp(x[0]) (both muscles)."""
    values = {**base, **{f"muscles.{mu}.fatigue.pulses": math.exp(x[0]) for mu in MUSCLES}}
    m = fatigue_metrics(who, values)
    return np.array(
        [
            math.log(m["rmse_before_70s_deg"] / TABLE_IV["rmse_before"]),
            math.log(m["rmse_after_70s_deg"] / TABLE_IV["rmse_after"]),
        ]
    )


def fit_fatigue(who: str, base: Mapping[str, float] = {}, log=print) -> dict[str, float]:
    """``minimize_scalar`` (bounded, on log N_f) of the sum of squares of :func:`fatigue_residuals`."""
    lo, hi = (math.log(b) for b in PULSES_BOUNDS)

    def cost(y: float) -> float:
        r = fatigue_residuals(who, [y], base)
        log(f"  {who}: N_f {math.exp(y):.0f} -> log residuals {r[0]:+.3f} / {r[1]:+.3f}")
        return float(np.sum(r**2))

    fit = minimize_scalar(
        cost, bounds=(lo, hi), method="bounded", options={"xatol": 0.02, "maxiter": 25}
    )
    pulses = math.exp(fit.x)
    m = fatigue_metrics(who, {**base, **{f"muscles.{mu}.fatigue.pulses": pulses for mu in MUSCLES}})
    return {
        "pulses": pulses,
        "rmse_before_70s_deg": m["rmse_before_70s_deg"],
        "rmse_after_70s_deg": m["rmse_after_70s_deg"],
        "evaluations": int(fit.nfev),
    }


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
        help="tune: on a copy with RESTED_FATIGUE (the paper tuned on a separate day, rested muscles)",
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
    global EMD_SEEDS
    EMD_SEEDS = tuple(range(max(args.seeds, 1)))
    for who in args.participant or common.PARTICIPANTS:
        p = common.participant(who)
        if args.target == "emd":
            for muscle in args.muscle or MUSCLES:
                r = fit_emd(who, muscle, delay_only=args.delay_only)
                print(
                    f"{who} {muscle}: emd = {r['emd']:.4f} s, activation_rate = {r['activation_rate']:.3f} 1/s "
                    f"(2/w = {1e3 * r['time_constant']:.0f} ms); residuals single {r['residual_single_ms']:+.1f} ms, "
                    f"co-activated {r['residual_co_ms']:+.1f} ms",
                    flush=True,
                )
        elif args.target == "inputs":
            start = [p.muscles[mu]["max_force"] for mu in MUSCLES]
            r = fit_inputs_with_tuning(who, start)
            print(
                f"{who}: biceps max_force = {r['max_force_biceps']:.1f} N, triceps max_force = "
                f"{r['max_force_triceps']:.1f} N; residuals u_e {r['residual_u_e']:+.4f}, u_f {r['residual_u_f']:+.4f}; "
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
            if (
                args.rested
            ):  # what the gains give on the participant itself (the files' "source" RMSE)
                for name in common.CONTROLLERS:
                    m = antagonist_tuning_trial(who, name, t["result"][name])
                    print(
                        f"{who} {name}: on the participant's own file 8-s RMSE {m['rmse']:.2f} deg, oscillation "
                        f"{m['oscillation']:.2f} deg",
                        flush=True,
                    )
        elif args.target == "fatigue":
            r = fit_fatigue(who)
            print(
                f"{who}: fatigue pulses = {r['pulses']:.0f}; RMSE before / after 70 s {r['rmse_before_70s_deg']:.2f} / "
                f"{r['rmse_after_70s_deg']:.2f} deg ({r['evaluations']} trials)",
                flush=True,
            )
        else:
            for k, v in check(who).items():
                print(f"{who} {k}: {v:+.3f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
