"""The arm orthosis protocol of paper 000 (Sun, Qiu, Iyer, Dicianno, Sharma: PD-DC continuous
switching control of an input-delayed antagonistic muscle pair), shared by its scenarios
(``arm-tracking``, ``arm-disturbance``, ``arm-fatigue``, ``arm-emd-identification``,
``arm-recruitment-identification``).

Rig and participants: ``models/arm_orthosis`` (q = 0 at 90 deg of elbow flexion, positive towards
extension, the paper's convention; the triceps raises q), virtual participants S1-S4 whose
threshold, saturation and single-muscle EMD are paper 000 Table I (stored once, in each participant
file's ``[paper.table_I]``).

Stimulation (section V): pulse-width modulation at 35 Hz on a RehaStim 8-channel: 20-500 us in 1 us
steps, current fixed (not reported in the paper). Control and physics at 1 kHz.

Sensing (``MEASUREMENTS``): the orthosis' incremental encoder, 1024 pulses per revolution
(measurement ``encoder`` on ``elbow_angle``, 0.35 deg per count). The paper differentiates the
encoder for e1'; so does the rig here: the measurement model ``encoder_velocity``
(:class:`fesmj.parts.sensors.EncoderVelocity`) on sensor ``elbow_velocity``, from the quantised
``elbow_angle``: the backward difference through a critically damped second-order low-pass (two
first-order stages of ``VELOCITY_FILTER_TAU`` = 10 ms each; -3 dB at 10 Hz, group delay 20 ms). The
controllers read it as their velocity sensor, so a record's ``sensor/elbow_velocity`` is the
estimate and ``joint/elbow_joint/velocity`` the true velocity. Why not the perfect jointvel
velocity: the paper's set-up did not have it, and the delay and noise of the differentiated encoder
are what limit the gains (the PD-DC gains first found with the perfect velocity,
K = 1000, alpha = 6, beta = 0.08, give 7-12 deg RMSE and oscillate once the velocity comes from the
encoder). Why a filter: one count in 1 ms is a 6.1 rad/s spike; the filter turns it into a blip of
0.23 rad/s peak, 24 ms wide at half height. Why 10 ms per stage: on the PD-A gain grid (S1, S3)
8, 15 and 25 ms gave the same best RMSE within 0.4 deg; with the final gains (8-s trials, S1 and S3,
both controllers) the velocity error against the true velocity is 2.6-3.0 deg/s RMS at 10 ms,
6.2-6.5 at 5 ms (quantisation noise), 2.7-3.5 at 15 ms and 3.9-5.9 at 20 ms (lag), and the tracking
RMSE is the lowest or within 0.1 deg of it.

Controller estimates: Table I: thresholds and saturations per muscle, and for PD-DC one delay, the
mean of the two single-muscle EMDs ("EMD values were averaged and used in the controller",
:func:`fesmj.controllers.antagonistic_pair.estimates_from_table_i`).

Gains: each participant file's ``[gains.pd-a]`` and ``[gains.pd-dc]``, the output of the automated
section V-C tuning (:func:`fesmj.scenarios.arm.tuning.tune_antagonist`;
``python -m fesmj.scenarios.arm.tuning`` reruns it and prints them).

Initial state: the relaxed arm at rest at q = 0 for the tracking trials (the ``home`` keyframe), at
its passive rest angle k3 for the identification protocols (:func:`rest_pose`).
"""

from __future__ import annotations

import math
from typing import Any

from fesmj.controllers.antagonistic_pair import estimates_from_table_i
from fesmj.experiment.metrics import mean_sd
from fesmj.participant import Participant, load_participant

RIG = "arm_orthosis"
PARTICIPANTS = ("S1", "S2", "S3", "S4")
CHANNELS = ("biceps", "triceps")  #: stimulator channels = muscles; the triceps raises q
FREQUENCY = 35.0  #: Hz, pulse rate of the tracking trials (section V)
DEVICE_RANGE, RESOLUTION = (20.0, 500.0), 1.0  #: us: RehaStim pulse widths
ENCODER_COUNTS = 1024  #: pulses per revolution (section V)
COUNT = 2.0 * math.pi / ENCODER_COUNTS  #: rad, one encoder count (0.35 deg)
VELOCITY_FILTER_TAU = 0.010  #: s, each of the two stages of the velocity filter
LOW, HIGH, PERIOD = 0.0, math.radians(60.0), 4.0  #: the tracking sinusoid (section V-C)
CONTROLLERS = ("pd-dc", "pd-a")
MEASUREMENTS = {
    "elbow_angle": {"type": "encoder", "counts_per_rev": ENCODER_COUNTS},
    "elbow_velocity": {
        "type": "encoder_velocity",
        "source": "elbow_angle",
        "tau": VELOCITY_FILTER_TAU,
    },
}
TITLE = "arm orthosis"
#: ``fesmj evaluate``: the built-in controllers' row labels, and the set-up arguments a user's
#: controller in PD-DC's slot is given if its constructor names them (Table I's thresholds and
#: saturations, the EMD's tau)
EVALUATION_LABELS = {"pd-dc": "PD-DC (paper 000)", "pd-a": "PD-A (paper 000)"}
EVALUATION_SETUP = ("thresholds", "saturations", "tau")


def stimulator(frequency: float = FREQUENCY) -> dict[str, Any]:
    """The RehaStim as :class:`~fesmj.parts.stimulator.Stimulator` keywords: pulse width at
    ``frequency`` Hz."""
    return {
        "modulation": "pulse_width",
        "frequency": frequency,
        "channels": list(CHANNELS),
        "device_range": list(DEVICE_RANGE),
        "resolution": RESOLUTION,
    }


def participant(name: str) -> Participant:
    return load_participant(RIG, name)


def table_i(name: str) -> dict[str, float]:
    """Paper 000 Table I for participant ``name`` (its file's ``[paper.table_I]``): ``emd_<m>_ms``,
    ``emd_<m>_sd_ms``, ``emd_co_<m>_ms``, ``emd_co_<m>_sd_ms``, ``threshold_<m>_us``,
    ``saturation_<m>_us``."""
    return dict(participant(name).paper["table_I"])


def rest_pose(name: str) -> dict[str, float]:
    """The relaxed arm at its passive rest angle k3 (rad), as a trial's ``initialize``."""
    return {"elbow_joint": participant(name).joints["elbow_joint"]["passive"]["k3"]}


def reference() -> dict[str, Any]:
    """The tracking task: 0 -> 60 deg -> 0 (q; 90 -> 30 deg of flexion), period 4 s, from rest at
    0."""
    return {"type": "sinusoid", "low": LOW, "high": HIGH, "period": PERIOD}


def estimates(name: str, delay: bool = True) -> dict[str, Any]:
    """Table I's estimates (thresholds, saturations and, with ``delay``, the averaged EMD
    ``tau``)."""
    return estimates_from_table_i(participant(name), delay=delay)


def controller(
    name: str, who: str, ref: dict[str, Any], gains: dict[str, float] | None = None
) -> dict[str, Any]:
    """``"pd-dc"`` or ``"pd-a"`` for participant ``who`` as a component: its ``[gains.<name>]`` (or
    ``gains``) and Table I's estimates."""
    if name not in CONTROLLERS:
        raise KeyError(name)
    g = dict(gains) if gains is not None else participant(who).gains_for(name)
    return {
        "name": name,
        "type": name,
        "reference": ref,
        **g,
        **estimates(who, delay=name == "pd-dc"),
    }


def trial(
    scenario: str,
    name: str,
    who: str,
    controllers: list[dict[str, Any]],
    duration: float,
    seed: int,
    metrics: list[dict[str, Any]],
    frequency: float = FREQUENCY,
    **fields: Any,
) -> dict[str, Any]:
    """The keyword arguments of a :class:`~fesmj.experiment.trial.TrialSpec` for one trial on the
    orthosis (physics and control every ``timestep``, 1 ms by default: the paper's 1 kHz
    control)."""
    tags = {
        "participant": who,
        "controller": controllers[0]["name"] if controllers else "",
        "title": TITLE,
    }
    tags.update(fields.pop("tags", {}))
    return dict(
        name=name,
        scenario=scenario,
        rig=RIG,
        participant=who,
        duration=duration,
        stimulator=stimulator(frequency),
        controllers=controllers,
        measurements=MEASUREMENTS,
        seed=seed,
        metrics=metrics,
        tags=tags,
        **fields,
    )


def impulse_events(name: str, at: float, torque: float, duration: float) -> list[dict[str, Any]]:
    """A rectangular torque impulse about the elbow at the hand: ``torque`` N m (positive extends
    the elbow, raises q) from ``at`` for ``duration`` s, as two events (apply, release) with the
    ``joint_axis_torque`` action on body ``hand`` about ``elbow_joint`` (world -z on this rig)."""

    def push(value: float) -> list[dict[str, Any]]:
        return [
            {"type": "joint_axis_torque", "body": "hand", "joint": "elbow_joint", "torque": value}
        ]

    return [
        {"name": f"{name}: {torque:+g} N m at the hand", "at": at, "actions": push(torque)},
        {"name": f"{name}: released", "at": at + duration, "actions": push(0.0)},
    ]


def mean_rows(prefix: str, who_all, values, paper: tuple) -> list[tuple]:
    """:class:`~fesmj.experiment.report.Comparison` rows beside a published value that is not per
    participant (``paper``: mean and SD, either None): one participant, its value (labelled
    ``prefix``, or the participant); several, one row per participant (no paper value) and their
    mean beside it."""
    if len(values) == 1:
        return [(prefix or who_all[0], values[0], *paper)]
    rows = [
        (f"{prefix} {who}".strip(), v, None, None) for who, v in zip(who_all, values, strict=True)
    ]
    return rows + [(f"{prefix} mean".strip(), mean_sd(values)[0], *paper)]


def table_i_rows(who_all, simulated, key: str, sd: str | None = None) -> list[tuple]:
    """:class:`~fesmj.experiment.report.Comparison` rows of a Table I column: per participant and
    muscle, ``simulated(who, muscle)`` beside the paper's ``key`` and its SD column ``sd`` (names
    with ``{}`` for the muscle, e.g. ``"emd_{}_ms"``)."""
    return [
        (
            f"{who} {muscle}",
            simulated(who, muscle),
            paper[key.format(muscle)],
            paper[sd.format(muscle)] if sd else None,
        )
        for who in who_all
        for paper in [table_i(who)]
        for muscle in CHANNELS
    ]
