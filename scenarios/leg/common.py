"""The leg extension machine protocol of paper 002 (Sharma et al. 2009), shared by its scenarios
(``leg-tracking``, ``leg-trajectories``, ``leg-step-load``).

Stimulation as in paper 002 section V: amplitude modulation at a fixed 30 Hz with a fixed
100 us pulse width (the paper modulated voltage; fesmj's virtual participants are identified in
current, mA). Device: 0-100 mA in 0.1 mA steps (the FNS-16 of paper 001), comfort limit 90 mA.
Knee encoder: 10 000 counts per revolution (a 2500-line quadrature encoder; paper 002 only says
"optical encoders"). Control and physics at 1 kHz.

Gains: paper 002 gives neither RISE's gains nor how it chose them (only eq 24's sufficient condition
on beta and "k_s ... selected sufficiently large"). fesmj's were tuned on the virtual participant
``REFERENCE_PARTICIPANT`` (``subject3-rl``; why that leg: the leg README) with
:func:`fesmj.fit.tuning.tune_gains`: the gains that minimise the 30-s RMS error of
the two-period trajectory (Table II's protocol) among those that hold ``leg-step-load``'s set points
within 1 deg (what Fig. 7 reports of the paper's gains; the command is in the file); they are that
participant's ``[gains.rise]`` and every leg without its own uses them. RISE starts at each leg's
threshold estimate (:func:`rise_start`; why: :mod:`fesmj.scenarios.leg.tracking`). PD is paper
001's (``PD.normalised``) with each leg's Table 1 gains; on this machine it limit-cycles through the
EMD on some legs whatever the knee viscosity (``tests/test_paper002.py``, the leg README).
"""

from __future__ import annotations

import math
from typing import Any

from fesmj.experiment.metrics import mean_sd
from fesmj.participant import Participant, load_participant

RIG = "leg_extension"
REFERENCE_PARTICIPANT = "subject3-rl"
LEGS = ("subject1-rl", "subject1-ll", "subject2-rl", "subject2-ll", "subject3-rl", "subject3-ll")
LOW, HIGH, HIGH_RANGE = math.radians(10.0), math.radians(50.0), math.radians(75.0)
CONTROLLERS = ("rise", "pd")
STIMULATOR = {
    "modulation": "amplitude",
    "frequency": 30.0,
    "channels": ["quadriceps"],
    "device_range": [0.0, 100.0],
    "resolution": 0.1,
    "comfort_limit": 90.0,
    "fixed_pulse_width": 100.0,
}
MEASUREMENTS = {"knee_angle": {"type": "encoder", "counts_per_rev": 10000}}
TITLE = "leg extension machine"
#: ``fesmj evaluate``'s row labels of the built-in controllers, and the tracking metrics it reads
EVALUATION_LABELS = {"rise": "RISE (paper 002)", "pd": "PD (paper 001's)"}
TRACKING_METRICS = ("rms_error_deg", "max_steady_state_error_deg", "steady_state_rms_error_deg")


def trajectories() -> dict[str, dict[str, Any]]:
    """Paper 002's desired trajectories as components. The paper gives periods, not ranges:
    10-50 deg is used (the hanging leg rests near 3 deg, where gravity barely pulls it down), and
    10-75 deg for the "higher range of motion of 65 deg"."""
    return {
        "two-period": {"type": "sum_of_sinusoids", "low": LOW, "high": HIGH, "periods": [4.0, 6.0]},
        "constant-6s": {"type": "sinusoid", "low": LOW, "high": HIGH, "period": 6.0},
        "constant-2s": {"type": "sinusoid", "low": LOW, "high": HIGH, "period": 2.0},
        "triple": {
            "type": "sum_of_sinusoids",
            "low": LOW,
            "high": HIGH,
            "periods": [2.0, 4.0, 6.0],
        },
        "triple-high-range": {
            "type": "sum_of_sinusoids",
            "low": LOW,
            "high": HIGH_RANGE,
            "periods": [2.0, 4.0, 6.0],
        },
    }


def controller(name: str, participant: str, reference: dict[str, Any]) -> dict[str, Any]:
    """The controller ``name`` for ``participant`` as a component: RISE with the participant's (or
    the reference participant's) ``[gains.rise]``; PD as paper 001's, with the leg's Table 1 gains
    on its recruitment range; any other registered controller with the participant's
    ``[gains.<name>]`` if it has them (its constructor takes the reference first)."""
    p = load_participant(RIG, participant)
    if name == "pd":
        table, q = p.paper["table_1"], p.muscles["quadriceps"]
        return {
            "name": name,
            "type": "pd.normalised",
            "reference": reference,
            "kp": table["kp"],
            "kd": table["kd"],
            "v_min": q["threshold"],
            "v_max": q["saturation"],
        }
    gains = (
        p.gains_for(name)
        if name in p.gains
        else (
            load_participant(RIG, REFERENCE_PARTICIPANT).gains_for(name) if name == "rise" else {}
        )
    )
    if name == "rise" and "nu0" not in gains:
        gains = {**gains, "nu0": rise_start(p)}
    return {"name": name, "type": name, "reference": reference, **gains}


def rise_start(participant: Participant) -> float:
    """RISE's starting stimulation nu0 (mA) for ``participant``: the leg's recruitment threshold as
    the lab measures it (``[estimates.identified] v_min``, fitted by ``leg-identification``; the
    participant's true threshold only if the file has no estimate). Why the threshold: see
    :mod:`fesmj.scenarios.leg.tracking` (paper 002 eqs 6, 12 and 22)."""
    estimate = participant.estimates.get("identified", {}).get("v_min")
    return float(
        estimate if estimate is not None else participant.muscles["quadriceps"]["threshold"]
    )


def trial(
    scenario: str,
    name: str,
    controller_name: str,
    participant: str,
    reference: dict[str, Any],
    duration: float,
    seed: int,
    metrics: list[dict[str, Any]],
    **fields: Any,
) -> dict[str, Any]:
    """The keyword arguments of a :class:`~fesmj.experiment.trial.TrialSpec` for one trial on the
    machine."""
    return dict(
        name=name,
        scenario=scenario,
        rig=RIG,
        participant=participant,
        duration=duration,
        stimulator=STIMULATOR,
        controllers=[controller(controller_name, participant, reference)],
        measurements=MEASUREMENTS,
        seed=seed,
        metrics=metrics,
        tags={"participant": participant, "controller": controller_name, "title": TITLE},
        **fields,
    )


def tracking(controller_name: str, steady_after: float = 4.0) -> dict[str, Any]:
    """The tracking metrics (:func:`fesmj.experiment.metrics.tracking_metrics`) of a trial on the
    machine."""
    return {
        "type": "tracking",
        "error": f"controller/{controller_name}/error",
        "steady_after": steady_after,
        "stimulation": "stim/quadriceps/delivered",
        "units": "mA",
    }


def leg_label(leg: str) -> str:
    """A leg as a short chart label: ``subject1-rl`` -> ``S1 RL``."""
    return leg.replace("subject", "S").replace("-", " ").upper()


def mean_rows(prefix: str, legs, values, paper: tuple) -> list[tuple]:
    """:class:`~fesmj.experiment.report.Comparison` rows beside a published value that is not per
    leg (``paper``: mean and SD, either None): one leg, its value (labelled ``prefix``, or the leg);
    several, one row per leg (no paper value) and their mean beside it."""
    if len(values) == 1:
        return [(prefix or leg_label(legs[0]), values[0], *paper)]
    rows = [
        (f"{prefix} {leg_label(leg)}".strip(), v, None, None)
        for leg, v in zip(legs, values, strict=True)
    ]
    return rows + [(f"{prefix} mean".strip(), mean_sd(values)[0], *paper)]
