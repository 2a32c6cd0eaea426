"""arm-emd-identification: paper 000 section V-A, Table I (upper half), Fig. 3: the
electromechanical delay (EMD) of the biceps and the triceps from step stimulation, alone and with
the antagonist co-activated.

    fesmj run arm-emd-identification [--participant S1 ...] [--seed N] [--rerun ...]

Protocol (section V-A): the participant relaxed in the orthosis; a pulse train at 80 % of the
muscle's saturation pulse width (Table I), 3 s on / 2 s off, three trials per muscle, at **20 Hz**
("the pulse train with an amplitude of 10 mA, frequency of 20 Hz and pulse width with 80 % of each
subject's saturation level"; the current is not modelled, the recruitment curve is the
participant's). The single-muscle protocol is also run at 35 Hz, the tracking rate (trials
``<participant>-<muscle>-single-35Hz``). Co-activation: the antagonist at a constant "10 % of its
saturation level" above "its stimulation threshold" (pulse width = threshold + 0.1 x saturation,
u = 0.15-0.17) from t = 0, the first step after 4 s (single muscle: after 1 s, from the passive rest
angle k3).

One deviation: the rest between steps is at least the paper's 2 s *and* until the encoder has not
changed for ``STILL`` = 1 s (at most ``MAX_OFF`` = 8 s; the registered controller ``step-protocol``,
:class:`fesmj.scenarios.arm.step_protocol.StepProtocol`). The virtual arm returns from
a 3-s train slowly (its viscous and tanh friction, 1.5 N m s/rad at low speed, over a 1 N m/rad
spring: a 1.5-s creep), and after 2 s it still moves by a count every 0.1-0.3 s, which the first
count change after the next trigger would measure instead of the evoked movement. The rests come out
3-8 s. The trigger is not locked to the stimulator's free-running pulse clock: each step begins a
wait drawn uniformly over one pulse period (50 ms at 20 Hz; seeded by ``--seed`` and the trial)
after the rest and stillness conditions hold, so the wait for the first pulse ``L`` (below) is
uniform over the steps, as for an experimenter's trigger. Without it the stillness rule ties every
trigger to the arm's last count, so the steps shared nearly one phase of the pulse clock: the
measured mean stood still over 10 ms of pure delay, then jumped by 5-15 ms. (It still moves in steps
with the delay, through the count boundary: below.)

Measurement ("the time difference between the stimulation trigger and an observable finite angle
change from the encoder"): the encoder count (1024 per revolution, 0.35 deg) is followed from the
trigger; the EMD is the time of the first count change in the direction the muscle moves the elbow
(biceps: q falls, triceps: q rises) that is *confirmed* by a second count the same way within
``CONFIRM`` = 100 ms (the evoked movement's second count follows its first within 10-75 ms; the
creep of a resting arm gives one count per second or slower); an unconfirmed change, or one the
other way, becomes the new baseline (:func:`fesmj.scenarios.arm.step_protocol.detect`).

Why the measured delay exceeds the configured EMD, and by how much (the bias model, per trial,
:func:`fesmj.scenarios.arm.step_protocol.emd_metrics`):

    measured = EMD_configured + L + lag + t_move(delta)

* ``L``: the wait from the trigger to the first pulse that carries the command (0 <= L < 1 / f:
  50 ms at 20 Hz, 28.6 ms at 35 Hz); read from the record (first delivered pulse).
* ``lag``: the step loop, 1 ms (the pulse is written to ``ctrl`` in the step after which the delayed
  activation first rises).
* ``t_move(delta)``: the force does not jump. The activation rises as x = u (1 - exp(-w t / 2))
  (2 / w = 0.2 s), so the angle starts as theta ~ G u w t^3 / (12 J) (G = F_max phi f_L |r| at the
  rest angle, 3-6 N m; u = 0.64-0.74; J = 0.083 kg m^2), and the encoder changes once the angle has
  crossed the next count boundary, ``delta`` away from where the arm rests (0 < delta <= 1 count):
  20-75 ms. Computed by integrating the one-joint model (that torque with first-order activation,
  the participant's passive moment, J, and whatever else acted at the force onset held constant)
  from the arm's state at the force onset, and applying the same detection rule to its quantised
  angle.

Calibration (``scenarios/arm/calibrate.py emd``): Table I is what this protocol measures on people,
so the participants' pure delay ``emd`` (and activation rate) are fitted so that the *measured* EMD
matches Table I, single-muscle and co-activated, per participant and muscle (residuals in the
participant files and ``models/arm_orthosis/README.md``); the controllers keep Table I's values as
their estimate, as the paper did. The bias model above still explains every step to about 1 ms;
``emd_corrected`` recovers the configured pure delay. The fitted pure delays are 25-73 ms (Table I:
97-155 ms): the measured 40-80 ms on top are the first-pulse wait, the force build-up and the count.
They are fitted to the mean over four draws of the trigger waits (seeds 0-3): 13 of the 16 means are
within 10 ms of Table I, 14 of 16 for seed 0, 12 for each other seed
(``models/arm_orthosis/README.md``). A fatigue fast enough for Table IV's collapse (pulse fatigue
N_f about 124, ``arm-fatigue``) would make the later steps slower (S1 biceps: 80, 107, 111 ms over
the first three, 150-210 ms from the sixth on), which Table I's trials do not show; the
participants' fatigue is slower (N_f 2000). What the fit cannot do: one pure delay per muscle gives
co-activated values within about 10 ms of the single ones, so S2's biceps (113 single,
155 co-activated) stays about 20 ms off in both; the single-muscle steps all start at one distance
from the next count boundary (the virtual arm rests at the same angle within a fraction of a count),
so the mean moves in steps of 5-15 ms with the delay and the fit scans for it; the time constant is
only weakly identified by the co-activated - single difference (the trend over 30-200 ms is about
10 ms, as large as the measurement's noise).

Co-activation: the participants have one EMD per muscle (the co-activated values of
``[paper.table_I]`` are targets, not muscle parameters), so the virtual co-activated delay differs
from the single one only mechanically (the co-activated rest angle, stiffness and the muscle's
moment arm and fatigue there), not physiologically.
"""

from __future__ import annotations

import zlib

from fesmj.experiment.report import Comparison, Report, print_table
from fesmj.experiment.scenario import RunOptions, Scenario
from fesmj.experiment.trial import TrialSpec
from fesmj.scenarios.arm import common

FREQUENCY = 20.0  #: Hz, the paper's EMD protocol
ALSO_AT = 35.0  #: Hz, the tracking rate, run beside it (single muscle)
ON, OFF, TRIALS = (
    3.0,
    2.0,
    3,
)  #: s, s, trials per muscle and condition (Table I: mean +/- SD over three)
#: 3 s on / >= 2 s off steps averaged per trial (the paper averages "all the EMDs along the
#: experiment" but gives no count; assumed). Six steps of 3 s make a 30-s trial; averaging them
#: reduces the noise of the first-pulse wait (0-50 ms at 20 Hz) in a trial's value
STEPS_PER_TRIAL = 6
STEPS = TRIALS * STEPS_PER_TRIAL  #: steps per muscle and condition, run as one simulation
STILL = 1.0  #: s without an encoder count change before a step starts
MAX_OFF = 8.0  #: s: a step starts after this rest even if the arm is not still (flagged)
STIM_FRACTION = 0.8  #: of the saturation pulse width
CO_FRACTION = 0.1  #: antagonist: threshold + this fraction of its saturation
PRE = {"single": 1.0, "co-activation": 4.0}  #: s before the first onset
CONFIRM = 0.1  #: s: a second count in the same direction within this confirms a change
SEARCH = 1.0  #: s after an onset searched for the change
MODEL_HORIZON = 400  #: samples (physics steps) of the model of the first movement
ANTAGONIST = {"biceps": "triceps", "triceps": "biceps"}
CONDITIONS = ("single", "co-activation")
PROTOCOL = "step-protocol"  #: the controller's name in the trials


def pulse_widths(who: str, muscle: str) -> tuple[float, float]:
    """(step pulse width of ``muscle``, co-activation pulse width of its antagonist), us, from
    Table I."""
    table, antagonist = common.table_i(who), ANTAGONIST[muscle]
    return (
        round(STIM_FRACTION * table[f"saturation_{muscle}_us"]),
        round(
            table[f"threshold_{antagonist}_us"] + CO_FRACTION * table[f"saturation_{antagonist}_us"]
        ),
    )


def duration(condition: str, frequency: float = FREQUENCY) -> float:
    """Long enough for ``STEPS`` steps and the search after the last whatever the rests: the first
    step starts by max(pre, MAX_OFF) + its wait, each later one at most ON + MAX_OFF + its wait
    after the previous (waits < 1 / ``frequency``)."""
    return max(PRE[condition], MAX_OFF) + (STEPS - 1) * (ON + MAX_OFF) + STEPS / frequency + SEARCH


def trial_seed(name: str, seed: int) -> list[int]:
    """The seed of a trial's trigger waits: ``--seed`` and the trial's name, so trials differ."""
    return [int(seed), zlib.crc32(name.encode())]


def trial_name(who: str, muscle: str, condition: str, frequency: float = FREQUENCY) -> str:
    name = f"{who}-{muscle}-{condition}"
    return name if frequency == FREQUENCY else f"{name}-{frequency:g}Hz"


def spec(
    who: str, muscle: str, condition: str, frequency: float = FREQUENCY, seed: int = 0
) -> TrialSpec:
    """One muscle's three steps in one condition, from the relaxed arm at its rest angle."""
    level, co_level = pulse_widths(who, muscle)
    name = trial_name(who, muscle, condition, frequency)
    protocol = {
        "name": PROTOCOL,
        "type": PROTOCOL,
        "muscle": muscle,
        "level": level,
        "co_level": co_level if condition == "co-activation" else 0.0,
        "pre": PRE[condition],
        "on": ON,
        "off": OFF,
        "still": STILL,
        "max_off": MAX_OFF,
        "steps": STEPS,
        "trigger_jitter": 1.0 / frequency,
        "seed": trial_seed(name, seed),
    }
    measure = {
        "type": "arm_emd",
        "muscle": muscle,
        "level": level,
        "controller": PROTOCOL,
        "counts_per_rev": common.ENCODER_COUNTS,
        "still": STILL,
        "search": SEARCH,
        "confirm": CONFIRM,
        "horizon": MODEL_HORIZON,
        "steps_per_trial": STEPS_PER_TRIAL,
    }
    return TrialSpec(
        **common.trial(
            SCENARIO.name,
            name,
            who,
            [protocol],
            duration(condition, frequency),
            seed,
            [measure],
            frequency=frequency,
            initialize=common.rest_pose(who),
            tags={"muscle": muscle, "condition": condition, "frequency_hz": frequency},
        )
    )


def plan(options: RunOptions) -> list[TrialSpec]:
    if options.duration is not None:
        SCENARIO.duration(options)  # raises: the protocol fixes its durations
    return [
        spec(who, muscle, condition, frequency, options.seed)
        for frequency in (FREQUENCY, ALSO_AT)
        for who in SCENARIO.participant_names(options)
        for muscle in common.CHANNELS
        for condition in (CONDITIONS if frequency == FREQUENCY else CONDITIONS[:1])
    ]


def report(metrics: dict[str, dict], options: RunOptions) -> Report:
    who_all = SCENARIO.participant_names(options)
    out = Report(
        tables=[
            table_i(metrics, who_all, FREQUENCY),
            bias_table(metrics, who_all, FREQUENCY),
            short_table(metrics, who_all, ALSO_AT),
        ]
    )
    for who in who_all:
        paper = common.table_i(who)
        for muscle in common.CHANNELS:
            for condition, frequency in ((c, FREQUENCY) for c in CONDITIONS):
                m = metrics[trial_name(who, muscle, condition, frequency)]
                key = f"emd_co_{muscle}" if condition == "co-activation" else f"emd_{muscle}"
                row = _row(m) | {
                    "paper_emd_ms": paper[f"{key}_ms"],
                    "paper_emd_sd_ms": paper[f"{key}_sd_ms"],
                }
                out.summary[f"{who}/{muscle}/{condition}"] = row
                if condition == "single":  # Table I's first column also as the plain row
                    out.summary[f"{who}/{muscle}"] = dict(row)
            out.summary[f"{who}/{muscle}/single-{ALSO_AT:g}Hz"] = _row(
                metrics[trial_name(who, muscle, "single", ALSO_AT)]
            )
    for condition, key in zip(CONDITIONS, ("emd_{}", "emd_co_{}"), strict=True):
        out.comparisons.append(
            Comparison(
                f"EMD, {condition}, {FREQUENCY:g} Hz (paper 000 Table I: mean +/- SD over three "
                "trials)",
                "EMD (ms)",
                common.table_i_rows(
                    who_all,
                    lambda who, mu, condition=condition: metrics[
                        trial_name(who, mu, condition, FREQUENCY)
                    ]["emd_mean_ms"],
                    f"{key}_ms",
                    f"{key}_sd_ms",
                ),
            )
        )
    return out


def _row(m: dict) -> dict[str, float]:
    """A summary row: the measured EMD (mean and SD over the trials: Table I's columns), the
    configured pure delay and the bias-model check (rows ``S1/biceps/single`` and the same as
    ``S1/biceps``: single muscle, Table I's first column; ``S1/biceps/co-activation``;
    ``S1/biceps/single-35Hz``)."""
    return {
        "measured_emd_ms": m["emd_mean_ms"],
        "measured_emd_sd_ms": m["emd_sd_ms"],
        "configured_emd_ms": m["configured_emd_ms"],
        "bias_mean_ms": m["bias_mean_ms"],
        "emd_corrected_mean_ms": m["emd_corrected_mean_ms"],
        "model_residual_max_ms": m["model_residual_max_ms"],
    }


def _ms(mean: float, sd: float) -> str:
    return f"{mean:.0f} +/- {sd:.0f}"


def table_i(metrics: dict, who_all, frequency: float) -> str:
    rows = []
    for who in who_all:
        paper = common.table_i(who)
        for muscle in common.CHANNELS:
            s, co = (metrics[trial_name(who, muscle, c, frequency)] for c in CONDITIONS)
            rows.append(
                (
                    who,
                    muscle,
                    f"{s['configured_emd_ms']:.0f}",
                    _ms(s["emd_mean_ms"], s["emd_sd_ms"]),
                    _ms(paper[f"emd_{muscle}_ms"], paper[f"emd_{muscle}_sd_ms"]),
                    _ms(co["emd_mean_ms"], co["emd_sd_ms"]),
                    _ms(paper[f"emd_co_{muscle}_ms"], paper[f"emd_co_{muscle}_sd_ms"]),
                    f"{s['emd_corrected_mean_ms']:.1f} / {co['emd_corrected_mean_ms']:.1f}",
                )
            )
    return print_table(
        f"\narm-emd-identification: EMD (ms) at {frequency:g} Hz, 80 % of saturation, 3 s on / >= "
        "2 s off "
        f"(until still), {TRIALS} trials of {STEPS_PER_TRIAL} steps, first confirmed encoder count "
        "(simulated: "
        f"mean +/- SD over the {TRIALS} trial means, the trials being consecutive groups of steps "
        "of one "
        "simulation), beside paper 000 Table I (mean +/- SD over its three trials)",
        (
            "participant",
            "muscle",
            "configured",
            "single (sim)",
            "single (paper)",
            "co-activated (sim)",
            "co-activated (paper)",
            "bias-model check single / co",
        ),
        rows,
    )


def bias_table(metrics: dict, who_all, frequency: float) -> str:
    rows = []
    for who in who_all:
        for muscle in common.CHANNELS:
            for c in CONDITIONS:
                m = metrics[trial_name(who, muscle, c, frequency)]
                for k in range(1, STEPS + 1):
                    rows.append(
                        (
                            f"{who} {muscle}" if k == 1 and c == CONDITIONS[0] else "",
                            c if k == 1 else "",
                            k,
                            m[f"emd_{k}_ms"],
                            m[f"bias_{k}_ms"],
                            m[f"latency_{k}_ms"],
                            m[f"lag_{k}_ms"],
                            m[f"delta_{k}_counts"],
                            m[f"t_move_delta_{k}_ms"],
                            m[f"t_move_count_{k}_ms"],
                            m[f"emd_{k}_ms"] - m[f"expected_{k}_ms"],
                        )
                    )
    return print_table(
        f"\nbias per step at {frequency:g} Hz (ms): measured - configured = L (first-pulse wait) + "
        "lag "
        "(step loop) + t_move(delta) (activation rise and inertia until the angle crosses the next "
        "count, delta counts away); t_move(1 count) bounds it",
        (
            "",
            "condition",
            "step",
            "measured",
            "bias",
            "L",
            "lag",
            "delta (counts)",
            "t_move(delta)",
            "t_move(1 count)",
            "residual",
        ),
        rows,
    )


def short_table(metrics: dict, who_all, frequency: float) -> str:
    rows = []
    for who in who_all:
        for muscle in common.CHANNELS:
            s = metrics[trial_name(who, muscle, CONDITIONS[0], frequency)]
            rows.append(
                (
                    who,
                    muscle,
                    s["configured_emd_ms"],
                    _ms(s["emd_mean_ms"], s["emd_sd_ms"]),
                    s["bias_mean_ms"],
                    s["latency_mean_ms"],
                    s["emd_corrected_mean_ms"],
                    s["model_residual_max_ms"],
                )
            )
    return print_table(
        f"\nthe single-muscle protocol at {frequency:g} Hz (ms): first-pulse waits L < "
        f"{1e3 / frequency:.1f} ms",
        (
            "participant",
            "muscle",
            "configured",
            "measured",
            "bias",
            "mean L",
            "bias-model check",
            "max |residual|",
        ),
        rows,
    )


SCENARIO = Scenario(
    "arm-emd-identification",
    "EMD of biceps and triceps from 80 % saturation steps, alone and co-activated",
    "paper 000 Table I, Fig. 3",
    ("open-loop",),
    "open-loop",
    plan,
    report,
    participants=common.PARTICIPANTS,
    regression=({"controller": "open-loop", "participants": ("S1",)},),
)
