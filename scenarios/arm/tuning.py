"""PD-A and PD-DC gains for the arm orthosis participants, tuned the way paper 000 section V-C tunes
them, on 8-s trials of the tracking task.

    python -m fesmj.scenarios.arm.tuning [S1 ...] [--executor serial|process|ray] [--workers N]

runs it per participant and prints the ``[gains.pd-a]`` / ``[gains.pd-dc]`` tables that the
participant files ``models/arm_orthosis/participants/S*.toml`` hold (rounded to 3 significant
digits); copying them there is a deliberate step (then regenerate the golden values,
``python tests/golden/regenerate.py``, and say why in the commit).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

from fesmj.experiment.metrics import oscillation_deg, overshoot_deg


@dataclass(frozen=True)
class AntagonistRules:
    """The choices of :func:`tune_antagonist` (the paper gives the procedure, not these numbers)."""

    oscillation_deg: float = (
        1.0  #: deg: RMS of the error above 1 Hz that counts as "the output oscillated"
    )
    overshoot_deg: float = (
        3.0  #: deg: acceptable overshoot beyond the reference's range (5 % of 60 deg)
    )
    trial: float = 8.0  #: s: two periods of the task per tuning trial
    step: float = 1.25  #: factor between successive gain values ("gradually increased")
    K0: float = 50.0  #: us per rad/s: the starting K (section V-C says 0, which stimulates nothing)
    beta0: float = 0.01  #: rad/s per us s: the first beta tried
    worse: float = 1.25  #: a scan stops once RMSE is this factor above its best
    max_alpha: float = 1000.0  #: 1/s: alpha scans end here (never reached on S1-S4)
    kappa: float = 10.0  #: s/rad: PD-DC's switching gain (the paper tunes no kappa)
    dt: float = 0.001  #: s: control period (K beta dt < 1 bounds PD-DC's e_z loop)


ANTAGONIST_RULES = AntagonistRules()


def antagonist_tuning_trial(
    who: str, name: str, gains: dict[str, float], rules: AntagonistRules = ANTAGONIST_RULES
) -> dict[str, float]:
    """One tuning trial (a :class:`~fesmj.experiment.trial.TrialSpec` of the arm tracking task,
    ``rules.trial`` s, fatigue on, seed 0): RMSE, oscillation and overshoot (deg); inf for PD-DC
    gains with K beta dt >= 1 (its e_z loop diverges, :class:`~fesmj.controllers.PDDC`)."""
    from fesmj.experiment.metrics import rms
    from fesmj.experiment.trial import TrialSpec, run_trial
    from fesmj.scenarios.arm import common as arm

    if name == "pd-dc" and gains["K"] * gains["beta"] * rules.dt >= 1.0:
        return dict(rmse=math.inf, oscillation=math.inf, overshoot=math.inf)
    spec = TrialSpec(
        **arm.trial(
            "tuning",
            f"{name}-{who}",
            who,
            [arm.controller(name, who, arm.reference(), gains)],
            rules.trial,
            0,
            [],
        )
    )
    record = run_trial(spec).record
    return dict(
        rmse=math.degrees(rms(record[f"controller/{name}/error"])),
        oscillation=oscillation_deg(record, name),
        overshoot=overshoot_deg(record, name),
    )


class _Trials:
    """The tuning trials of one participant, each run once (cached by gains), logged."""

    def __init__(self, who: str, rules: AntagonistRules, log: Callable[[str], None]):
        self.who, self.rules, self.log, self.cache = who, rules, log, {}

    def __call__(self, name: str, g: dict[str, float]) -> dict[str, float]:
        key = (name, tuple(sorted(g.items())))
        if key not in self.cache:
            m = self.cache[key] = antagonist_tuning_trial(self.who, name, g, self.rules)
            self.log(
                f"  {self.who} {name} {g}: RMSE {m['rmse']:.2f}, oscillation "
                f"{m['oscillation']:.2f}, "
                f"overshoot {m['overshoot']:.2f} deg"
            )
        return self.cache[key]

    def up(self, x: float) -> float:
        """The next gain value: ``x * step`` to 3 significant digits."""
        return float(f"{x * self.rules.step:.3g}")

    def oscillates(self, m: dict[str, float]) -> bool:
        return m["oscillation"] > self.rules.oscillation_deg


def _tune_pda(trial: _Trials, max_passes: int) -> tuple[float, dict[str, float]]:
    """PD-A: per pass, alpha up to the last value before the trial oscillates, then a K scan (K up
    while the trial does not oscillate and its RMSE stays within ``worse`` of the best; keep the
    best K); passes repeat while they lower the RMSE. Returns (RMSE, gains)."""
    r = trial.rules
    g, best = dict(K=r.K0, alpha=1.0), None
    for _ in range(max_passes):
        a = g["alpha"]
        while a < r.max_alpha and not trial.oscillates(trial("pd-a", dict(g, alpha=trial.up(a)))):
            a = trial.up(a)
        g = dict(g, alpha=a)
        found, K = None, g["K"]
        while True:
            m = trial("pd-a", dict(g, K=K))
            if trial.oscillates(m):
                break
            if found is None or m["rmse"] < found[0]:
                found = (m["rmse"], K)
            elif m["rmse"] > r.worse * found[0]:
                break
            K = trial.up(K)
        if found is None:
            break
        g = dict(g, K=found[1])
        if best is not None and found[0] >= best[0]:
            break
        best = (found[0], dict(g))
    if best is None:
        from fesmj.errors import ParameterError

        raise ParameterError(
            "K0", r.K0, "a starting gain whose first PD-A trial does not oscillate"
        )
    return best


def _tame(trial: _Trials, g: dict[str, float]):
    """Raise beta (from ``beta0``) until the PD-DC trial neither oscillates nor overshoots by more
    than ``overshoot_deg``: (gains, metrics), or (None, None) once K beta dt reaches 1."""
    r = trial.rules
    b = max(g["beta"], r.beta0)
    while g["K"] * b * r.dt < 1.0:
        m = trial("pd-dc", dict(g, beta=b))
        if not trial.oscillates(m) and m["overshoot"] <= r.overshoot_deg:
            return dict(g, beta=b), m
        b = trial.up(b)
    return None, None


def _tune_pddc(
    trial: _Trials, pda: dict[str, float], max_passes: int
) -> tuple[float, dict[str, float]]:
    """PD-DC from PD-A's gains, beta 0, kappa ``kappa``: per pass, alpha up to the first value at
    which the trial oscillates, beta up until it is tame (:func:`_tame`), then K up, taming beta
    again at each K, while the RMSE stays within ``worse`` of the best; passes repeat while they
    lower the RMSE. Returns (RMSE, gains) (nan and PD-A's gains without compensation if no pass
    works)."""
    r = trial.rules
    g, best_dc = dict(pda, beta=0.0, kappa=r.kappa), None
    for _ in range(max_passes):
        a = g["alpha"]
        while a < r.max_alpha and not trial.oscillates(trial("pd-dc", dict(g, alpha=a))):
            a = trial.up(a)
        g, m = _tame(trial, dict(g, alpha=a))
        if g is None:
            break
        best = (m["rmse"], g)
        K_g = g
        while True:
            cand, m = _tame(trial, dict(K_g, K=trial.up(K_g["K"])))
            if cand is None or m["rmse"] > r.worse * best[0]:
                break
            if m["rmse"] < best[0]:
                best = (m["rmse"], cand)
            K_g = cand
        g = best[1]
        if best_dc is not None and best[0] >= best_dc[0]:
            break
        best_dc = (best[0], dict(g))
    return best_dc if best_dc is not None else (math.nan, dict(pda, beta=0.0, kappa=r.kappa))


def tune_antagonist(
    who: str,
    log: Callable[[str], None] = lambda s: None,
    max_passes: int = 6,
    rules: AntagonistRules = ANTAGONIST_RULES,
) -> dict[str, Any]:
    """Section V-C's tuning procedure, automated, on ``rules.trial``-s trials of the tracking task
    for arm participant ``who``: returns
    ``{"pd-a": gains, "pd-dc": gains, "rmse": {...}, "trials": n}``.

    A trial *oscillates* when :func:`oscillation_deg` > ``rules.oscillation_deg`` (well-tuned
    trials: 0.4-0.8 deg, visibly ringing ones 1.2-1.8, limit cycles 2.5-5); gains go up by factors
    of ``rules.step``.

    PD-A ("K and beta were firstly set to be zero and alpha was increased until the output elbow
    angle oscillated. Then K was gradually increased until the output was acceptably near its
    reference"): K = ``K0`` (K = 0 would stimulate nothing), alpha = 1 (:func:`_tune_pda`).
    PD-DC ("we tuned the PD-DC controller starting with the previous control gains. We gradually
    increased alpha to make the output oscillate and increased the delay compensation gain beta to
    lower the overshoot. Finally gain K was increased to achieve a good tracking result"): from
    PD-A's K and alpha (:func:`_tune_pddc`). Both repeat passes ("the gains needed only minor
    tuning" on the second day) while a pass lowers the RMSE, and keep the best pass.

    Choices this procedure needs that the paper does not give, and what they do (measured on the 8-s
    trials): K0 -- PD-A's best gains lie on a ridge K alpha = 250-300 us/rad (its stability limit
    through the EMD, activation and velocity-filter lags) and an axis-wise search stops where it
    first meets the ridge: from K0 = 20 PD-A ends at K 20, alpha 11.6-14.5 (RMSE 6.6-7.3 deg), from
    K0 = 50 at K 50, alpha 4.8-7.4 (5.7-6.6 deg), within 0.2-0.6 deg of PD-A's optimum over K and
    alpha (Nelder-Mead from two starts: 5.4-6.4 deg), so PD-A is not handicapped. Re-raising beta
    inside the K scan: without it the first pass's smallest overshoot-free beta (0.01-0.04) leaves K
    beta tau well below 1, every higher K oscillates, and PD-DC gains only 7-16 % on PD-A; with it
    PD-DC reaches K 100-240, beta 0.12-0.15 (RMSE 4.7-5.3 deg; its Nelder-Mead optimum:
    4.1-5.2 deg), beta of the order of Omega / J (eq 23: saturated torque / span / J = 0.17 rad/s^2
    per us for the triceps, 0.17-0.31 for the biceps)."""
    trial = _Trials(who, rules, log)
    pda_rmse, pda = _tune_pda(trial, max_passes)
    dc_rmse, pddc = _tune_pddc(trial, pda, max_passes)
    log(
        f"{who}: PD-A {pda} (RMSE {pda_rmse:.2f} deg), PD-DC {pddc} (RMSE {dc_rmse:.2f} deg), "
        f"{len(trial.cache)} trials"
    )
    return {
        "pd-a": pda,
        "pd-dc": pddc,
        "rmse": {"pd-a": pda_rmse, "pd-dc": dc_rmse},
        "trials": len(trial.cache),
    }


def _tune_antagonist_logged(who: str) -> dict[str, Any]:
    """Worker side of :func:`antagonist_main` (module level, so an executor can send it)."""
    return tune_antagonist(who, log=lambda s: print(s, flush=True))


def gains_toml(who: str, result: dict[str, Any], rules: AntagonistRules = ANTAGONIST_RULES) -> str:
    """The ``[gains.pd-a]`` / ``[gains.pd-dc]`` tables of participant ``who``'s file for a
    :func:`tune_antagonist` result."""
    source = (
        '"fesmj tuning of paper 000 section V-C (fesmj.scenarios.arm.tuning.tune_antagonist, '
        f"{rules.trial:g}-s trials): "
        f"{rules.trial:g}-s RMSE"
    )
    a, d = result["pd-a"], result["pd-dc"]
    return "\n".join(
        [
            f"# {who} ({result['trials']} tuning trials)",
            "[gains.pd-a]      # K us per rad/s, alpha 1/s",
            f'source = {source} {result["rmse"]["pd-a"]:.2f} deg"',
            f"K = {a['K']!r}",
            f"alpha = {a['alpha']!r}",
            "",
            "[gains.pd-dc]     # K us per rad/s, alpha 1/s, beta rad/s per us s, kappa s/rad "
            "(kappa not tuned)",
            f'source = {source} {result["rmse"]["pd-dc"]:.2f} deg"',
            f"K = {d['K']!r}",
            f"alpha = {d['alpha']!r}",
            f"beta = {d['beta']!r}",
            f"kappa = {d['kappa']!r}",
            "",
        ]
    )


def antagonist_main(argv: Sequence[str]) -> int:
    """``python -m fesmj.scenarios.arm.tuning [S1 ...]``: tune each participant (one job per
    participant through :func:`fesmj.experiment.executors.make_executor`) and print its gains
    tables."""
    from fesmj.experiment.executors import BACKENDS, make_executor
    from fesmj.scenarios.arm import common as arm

    ap = argparse.ArgumentParser(
        prog="python -m fesmj.scenarios.arm.tuning",
        description="paper 000 section V-C gain tuning of PD-A and PD-DC, per arm participant",
    )
    ap.add_argument(
        "participants",
        nargs="*",
        default=list(arm.PARTICIPANTS),
        help="arm participants (default S1-S4)",
    )
    ap.add_argument("--executor", choices=BACKENDS, default="process")
    ap.add_argument("--workers", type=int)
    ap.add_argument("--address")
    args = ap.parse_args(list(argv))
    names = list(args.participants)
    results = make_executor(args.executor, args.workers, args.address).map(
        _tune_antagonist_logged, names
    )
    print(f"\n# rules: {asdict(ANTAGONIST_RULES)}")
    for who, r in zip(names, results, strict=True):
        print(f"\n{gains_toml(who, r)}")
    return 0


if __name__ == "__main__":
    sys.exit(antagonist_main(sys.argv[1:]))
