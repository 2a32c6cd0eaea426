"""The calibration targets of paper 000's virtual arm participants S1-S4
(models/arm_orthosis/participants): per target, the residuals of the simulated against the paper's
table and the fit that minimises them; :mod:`fesmj.scenarios.arm.calibrate` is the command line
that runs them and prints the results.

Organisation (so that the rest can move onto ``fesmj.fit.calibrate`` too): one function per
target, ``<target>_residuals(who, x, base) -> residuals`` (``x`` the fitted parameters in the order
of ``<TARGET>_PARAMETERS``, addressed like ``participant.muscles.biceps.emd``; ``base`` other
overrides held fixed), and one ``fit_<target>`` that minimises it. The trials are the scenarios' own
(``fesmj.scenarios.arm.emd_identification.spec``, ``arm_fatigue.spec``), with the values set through
``TrialSpec.with_values``; nothing here changes a file: the printed values, residuals and the
``calibrate`` command are what the participant files record as provenance.

Targets (paper 000):

* ``emd``: Table I, single-muscle and co-activated EMD per participant and muscle, as the paper's
  protocol measures it (``arm-emd-identification``: 20 Hz, 80 % of saturation, first confirmed
  encoder count). Parameters per muscle: the pure delay ``emd`` and the activation time constant
  2 / w (``activation_rate`` w), bounded to 30-200 ms. The protocol measures delay + first-pulse
  wait + force build-up until one count, so the two conditions (which differ in the build-up: the
  co-activated arm rests elsewhere, stiffer, the muscle weaker) constrain both (``fit_emd``: grid
  over the time constant, the delay from the mean residual; the measured values carry the
  first-pulse wait's noise, about 3 ms for a mean over 18 steps at 20 Hz).
* ``inputs``: Table IV, mean normalised inputs before 70 s (u_e 0.12 triceps, u_f 0.14 biceps) of
  the PD-DC 0-70 s tracking trial (``arm-fatigue``'s trial, 70 s). Parameters: ``max_force`` of
  biceps and triceps, with the gains retuned at every pass (``fit_inputs_with_tuning``: the
  high-gain controller's inputs depend on its gains at least as much as on the strength, and the
  tuned gains scale as 1 / F); ``fit_inputs`` (``least_squares`` with the file's gains held) is kept
  for comparison: with fixed gains a stronger arm rings more and *raises* the mean inputs.
* ``fatigue`` (its result was not adopted: models/arm_orthosis/README.md, "Fatigue (Table IV) --
  calibrated, and rejected"): Table IV, RMSE before 70 s (6.68 deg) and after (27.4 deg) of the
  2-minute PD-DC trial. Parameter: the pulse fatigue's ``pulses`` N_f (both muscles, the same);
  residuals the logs of the simulated over the paper's RMSEs; ``scipy.optimize.minimize_scalar``
  (bounded, log N_f).
* ``tune``: the section V-C gain tuning (``fesmj.scenarios.arm.tuning.tune_antagonist``) of the
  participant file, from several starting K (``TUNING_STARTS``).
"""

from __future__ import annotations

import math
import re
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
from fesmj.scenarios.arm.tuning import ANTAGONIST_RULES, tune_antagonist

MUSCLES = common.CHANNELS
TIME_CONSTANTS = tuple(round(0.03 + 0.01 * i, 3) for i in range(18))  #: s, 2 / w grid, 30-200 ms
#: s, pure delay: at least the excitation-contraction part (Begovic et al. 2014: EMG onset to
#: muscle-fibre motion 28.6 +- 6.3 ms, voluntary; 20 ms is about its mean - 1.3 SD), at most
#: Table I's largest value
EMD_BOUNDS = (0.020, 0.150)
#: s: where the fixed-point passes leave a residual beyond 10 ms, delays within +/- SCAN_SPAN of the
#: best are tried every SCAN_STEP (the single-muscle condition's steps share one count boundary, so
#: the measured mean moves in jumps of 5-15 ms as the delay changes: arm-emd-identification's
#: docstring)
SCAN_SPAN, SCAN_STEP = 0.020, 0.002
TABLE_IV = {"u_e": 0.12, "u_f": 0.14, "rmse_before": 6.68, "rmse_after": 27.4}
FORCE_BOUNDS = (10.0, 400.0)  #: N
PULSES_BOUNDS = (50.0, 5000.0)  #: N_f
#: us per rad/s: starting K of the section V-C tuning
TUNING_STARTS = (50.0, 80.0, 125.0, 200.0, 320.0, 500.0, 800.0)


def _with(spec: TrialSpec, values: Mapping[str, float]) -> TrialSpec:
    return spec.with_values({f"participant.{k}": v for k, v in values.items()})


# ---------------------------------------------------------------- EMD (Table I)

#: Seeds of the EMD protocol's trigger waits a measured EMD is averaged over (``emd --seeds N``:
#: 0 .. N-1; :func:`fesmj.scenarios.arm.calibrate.main` sets it).
EMD_SEEDS: tuple[int, ...] = (0,)


def measured_emd(who: str, muscle: str, values: Mapping[str, float]) -> dict[str, float]:
    """Measured mean EMD (ms) of ``muscle`` in both conditions of ``arm-emd-identification`` with
    participant ``values`` (dotted paths without ``participant.``), averaged over
    :data:`EMD_SEEDS`."""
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
    most four), then, if they are not, a scan of delays around the best (``SCAN_SPAN``). With
    ``delay_only`` the participant's activation rate is kept and only the passes run."""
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
        tcs, single, co = (np.array(c) for c in zip(*rows, strict=True))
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
            f"  {who} {muscle}: difference single - co = {intercept:+.1f} "
            f"{slope * 1e-3:+.3f} x (2/w in ms) ms "
            f"(residual SD {float(np.std(single - co - (slope * tcs + intercept))):.1f} ms) "
            f"-> 2/w {1e3 * tc:.0f} ms"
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
    # the measurement moves in steps with the delay: scan around the best
    if np.max(np.abs(best[1])) > 10.0:
        for d in np.arange(best[0] - SCAN_SPAN, best[0] + SCAN_SPAN + 1e-9, SCAN_STEP):
            if EMD_BOUNDS[0] <= d <= EMD_BOUNDS[1]:
                r = emd_residuals(who, muscle, (float(d), tc), base)
                log(
                    f"  {who} {muscle}: scan: delay {1e3 * d:.1f} ms -> residuals "
                    f"{r[0]:+.1f} / {r[1]:+.1f} ms"
                )
                if np.max(np.abs(r)) < np.max(np.abs(best[1])):
                    best = (float(d), r)
    # the evaluated delay with the smallest largest residual (the measurement is not smooth in it)
    delay, r = best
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
    """Section V-C's tuning (:func:`fesmj.scenarios.arm.tuning.tune_antagonist`) of the participant
    file ``path``, from each starting K in ``starts`` (the paper tuned "on a separate day to find
    initial control gains"; the automated procedure needs a start whose first trial does not already
    ring, which depends on the participant's strength); the result with the lowest PD-DC RMSE."""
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
    """Fixed-point passes on the two strengths with the tuning redone at each: with gains retuned
    for each strength, the normalised input a task needs scales as 1 / F (eq 17: u = K e2 / span,
    and the tuned K scales as 1 / F), so F <- F u / u_target per muscle; stops when both inputs are
    within 0.01 of Table IV's."""
    forces = [float(f) for f in start]
    for _ in range(passes):
        out = inputs_with_tuning(who, forces)
        m = out["metrics"]
        u = (m["mean_u_biceps_before"], m["mean_u_triceps_before"])
        log(
            f"  {who}: max_force biceps {forces[0]:.1f} N, triceps {forces[1]:.1f} N -> "
            f"u_f {u[0]:.3f}, u_e {u[1]:.3f}, "
            f"RMSE before 70 s {m['rmse_before_70s_deg']:.2f} deg; "
            f"gains {out['tuning']['result']['pd-dc']}"
        )
        if abs(u[0] - TABLE_IV["u_f"]) <= 0.01 and abs(u[1] - TABLE_IV["u_e"]) <= 0.01:
            break
        forces = [
            float(np.clip(f * ui / target, *FORCE_BOUNDS))
            for f, ui, target in zip(forces, u, (TABLE_IV["u_f"], TABLE_IV["u_e"]), strict=True)
        ]
    return {
        "max_force_biceps": forces[0],
        "max_force_triceps": forces[1],
        "residual_u_f": u[0] - TABLE_IV["u_f"],
        "residual_u_e": u[1] - TABLE_IV["u_e"],
        "tuning": out["tuning"],
        "metrics": m,
    }


# ---------------------------------------------------------- fatigue (Table IV, before / after 70 s)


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
    """``minimize_scalar`` (bounded, on log N_f) of the sum of squares of
    :func:`fatigue_residuals`."""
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
