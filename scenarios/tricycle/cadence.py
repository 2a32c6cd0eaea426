"""tricycle-cadence: paper 003 (Cousin, Rouse, Dixon 2021) Protocols A and B on the split-crank FES
tricycle, participants P1-P4, Table I.

    fesmj run tricycle-cadence [--participant P1 ...] [--rerun ...]

Each participant rides Protocol A (the cadence controllers, eq 8, and the adaptive admittance motor
controller, eqs 10-16) and Protocol B (the same with Gamma = 0), 180 s each: a 20-s motor-only
ramp to 50 RPM, then the controllers switch on (set-up: ``scenarios/tricycle/common.py``).
Table I's statistics are over 20-180 s: per side the cadence, the admitted cadence error xi', the
motor current u_e and the interaction torque tau, mean and SD over the samples, and the average
admitted cadence; the reduction of the SD of xi' from B to A (the mean of the two sides'
reductions, as the paper's 75 / 19 / 47 / 50 %). The paper's Table I rows are the participant
files' ``[paper.table_I.A|B]``; its Mean rows (over P1-P4) are :data:`PAPER_MEAN` here.

Summary rows: ``<participant>/<protocol>`` with the trial's metrics (``cadence_mean_rpm``,
``cadence_sd_rpm``, ``admitted_cadence_error_mean_rpm``, ``admitted_cadence_error_sd_rpm`` (means of
both sides), ``motor_current_mean_A_left``, ``motor_current_mean_A_right``, the per-side values and
the stimulation), the reduction ``admitted_cadence_error_sd_reduction_pct`` in the A row, and
``A`` / ``B``: the means over the participants run.
"""

from __future__ import annotations

from fesmj.experiment.evaluate_protocols import Metric, Protocol, mean_of
from fesmj.experiment.metrics import mean_sd
from fesmj.experiment.report import Comparison, Report, print_table
from fesmj.experiment.scenario import RunOptions, Scenario
from fesmj.experiment.trial import TrialSpec
from fesmj.scenarios.tricycle import common

PROTOCOLS = ("A", "B")
#: Paper 003 Table I, rows "Mean" (over P1-P4, Protocol C excluded): (mean, SD) per column.
PAPER_MEAN = {
    "A": {
        "cadence_rpm_left": (49.20, 1.79),
        "cadence_rpm_right": (49.13, 1.93),
        "admitted_cadence_rpm": (49.03, 0.70),
        "admitted_cadence_error_rpm_left": (-0.16, 1.78),
        "admitted_cadence_error_rpm_right": (-0.10, 1.77),
        "motor_current_A_left": (-2.15, 4.15),
        "motor_current_A_right": (2.15, 4.70),
        "interaction_torque_Nm_left": (0.11, 3.05),
        "interaction_torque_Nm_right": (0.02, 3.46),
    },
    "B": {
        "cadence_rpm_left": (48.62, 4.05),
        "cadence_rpm_right": (48.55, 4.16),
        "admitted_cadence_rpm": (48.53, 0.78),
        "admitted_cadence_error_rpm_left": (-0.09, 4.19),
        "admitted_cadence_error_rpm_right": (0.04, 3.91),
        "motor_current_A_left": (-2.29, 4.27),
        "motor_current_A_right": (2.41, 4.87),
        "interaction_torque_Nm_left": (-0.01, 3.03),
        "interaction_torque_Nm_right": (-0.18, 3.46),
    },
}
#: Table I's columns: (header, paper key, simulated mean metric, simulated SD metric).
COLUMNS = (
    ("cadence L (RPM)", "cadence_rpm_left", "cadence_mean_rpm_left", "cadence_sd_rpm_left"),
    ("cadence R (RPM)", "cadence_rpm_right", "cadence_mean_rpm_right", "cadence_sd_rpm_right"),
    (
        "admitted (RPM)",
        "admitted_cadence_rpm",
        "admitted_cadence_mean_rpm",
        "admitted_cadence_sd_rpm",
    ),
    (
        "xi' L (RPM)",
        "admitted_cadence_error_rpm_left",
        "admitted_cadence_error_mean_rpm_left",
        "admitted_cadence_error_sd_rpm_left",
    ),
    (
        "xi' R (RPM)",
        "admitted_cadence_error_rpm_right",
        "admitted_cadence_error_mean_rpm_right",
        "admitted_cadence_error_sd_rpm_right",
    ),
    ("u_e L (A)", "motor_current_A_left", "motor_current_mean_A_left", "motor_current_sd_A_left"),
    (
        "u_e R (A)",
        "motor_current_A_right",
        "motor_current_mean_A_right",
        "motor_current_sd_A_right",
    ),
    (
        "tau L (N m)",
        "interaction_torque_Nm_left",
        "interaction_torque_mean_Nm_left",
        "interaction_torque_sd_Nm_left",
    ),
    (
        "tau R (N m)",
        "interaction_torque_Nm_right",
        "interaction_torque_mean_Nm_right",
        "interaction_torque_sd_Nm_right",
    ),
)


def trial_name(who: str, protocol: str) -> str:
    return f"{who}-{protocol}"


def spec(who: str, protocol: str, duration: float, seed: int = 0) -> TrialSpec:
    return TrialSpec(
        **common.trial(SCENARIO.name, trial_name(who, protocol), who, protocol, duration, seed)
    )


def plan(options: RunOptions) -> list[TrialSpec]:
    duration = SCENARIO.duration(options)
    return [
        spec(who, protocol, duration, options.seed)
        for who in SCENARIO.participant_names(options)
        for protocol in PROTOCOLS
    ]


def sd_reduction(a: dict, b: dict) -> float:
    """Reduction of the SD of xi' from B to A (%), the mean of the two sides' reductions."""
    return 50.0 * sum(
        1.0 - a[f"admitted_cadence_error_sd_rpm_{x}"] / b[f"admitted_cadence_error_sd_rpm_{x}"]
        for x in common.SIDES
    )


def cell(mean: float, sd: float) -> str:
    return f"{mean:.2f} +/- {sd:.2f}"


def table_rows(metrics: dict, who_all, protocols, name=trial_name) -> list[list[str]]:
    """Table I: per participant and protocol a simulated row and the paper's row."""
    rows = []
    for who in who_all:
        for protocol in protocols:
            m, paper = metrics[name(who, protocol)], common.paper_row(who, protocol)
            rows.append([who, protocol, "simulated"] + [cell(m[a], m[s]) for _, _, a, s in COLUMNS])
            rows.append(
                ["", "", "paper 003"] + [cell(paper[k], paper[_sd(k)]) for _, k, _, _ in COLUMNS]
            )
    return rows


def _sd(key: str) -> str:
    for unit in ("_rpm", "_A", "_Nm"):
        if unit in key:
            return key.replace(unit, f"_sd{unit}", 1)
    raise KeyError(key)


def report(metrics: dict[str, dict], options: RunOptions) -> Report:
    who_all = SCENARIO.participant_names(options)
    header = ["participant", "protocol", ""] + [c[0] for c in COLUMNS]
    rows = table_rows(metrics, who_all, PROTOCOLS)
    for protocol in PROTOCOLS:
        means = [
            mean_sd([metrics[trial_name(w, protocol)][a] for w in who_all])[0]
            for _, _, a, _ in COLUMNS
        ]
        sds = [
            mean_sd([metrics[trial_name(w, protocol)][s] for w in who_all])[0]
            for _, _, _, s in COLUMNS
        ]
        rows.append(
            ["mean", protocol, "simulated"] + [cell(a, s) for a, s in zip(means, sds, strict=True)]
        )
        rows.append(
            ["", "", "paper 003"] + [cell(*PAPER_MEAN[protocol][k]) for _, k, _, _ in COLUMNS]
        )
    out = Report(
        tables=[
            print_table(
                "\ntricycle-cadence: paper 003 Table I, mean +/- SD over "
                f"20-{SCENARIO.duration(options):g} s "
                "(simulated: over the samples of one trial; mean row: means of the participants' "
                "means and SDs)",
                header,
                rows,
                labels=3,  # participant, protocol, simulated | paper: repeated in each block
            )
        ]
    )
    reductions = []
    for who in who_all:
        a, b = metrics[trial_name(who, "A")], metrics[trial_name(who, "B")]
        r = sd_reduction(a, b)
        reductions.append(
            [
                who,
                f"{r:.0f}",
                f"{common.methods(who)['sd_reduction_pct']:.0f}",
                cell(a["cadence_mean_rpm"], a["cadence_sd_rpm"]),
                cell(b["cadence_mean_rpm"], b["cadence_sd_rpm"]),
            ]
        )
        for protocol in PROTOCOLS:
            out.summary[f"{who}/{protocol}"] = dict(metrics[trial_name(who, protocol)])
        out.summary[f"{who}/A"]["admitted_cadence_error_sd_reduction_pct"] = r
    out.tables.append(
        print_table(
            "\nreduction of the SD of xi' from B to A (%, mean of both sides) and the cadence "
            "(mean of both sides, RPM)",
            ["participant", "simulated", "paper 003", "cadence A", "cadence B"],
            reductions,
        )
    )
    keys = sorted(metrics[trial_name(who_all[0], "A")])
    for protocol in PROTOCOLS:
        out.summary[protocol] = {
            k: mean_sd([metrics[trial_name(w, protocol)][k] for w in who_all])[0] for k in keys
        }
    out.comparisons = comparisons(metrics, who_all)
    return out


def comparisons(metrics: dict, who_all) -> list[Comparison]:
    """Charts: the SD of xi' per participant and protocol, and the mean cadence, beside the
    paper's."""
    sd_rows, cad_rows = [], []
    for who in who_all:
        for protocol in PROTOCOLS:
            m, paper = metrics[trial_name(who, protocol)], common.paper_row(who, protocol)
            label = f"{who}/{protocol}"
            sd_rows.append(
                (
                    label,
                    m["admitted_cadence_error_sd_rpm"],
                    0.5
                    * (
                        paper["admitted_cadence_error_sd_rpm_left"]
                        + paper["admitted_cadence_error_sd_rpm_right"]
                    ),
                    None,
                )
            )
            cad_rows.append(
                (
                    label,
                    m["cadence_mean_rpm"],
                    0.5 * (paper["cadence_rpm_left"] + paper["cadence_rpm_right"]),
                    0.5 * (paper["cadence_sd_rpm_left"] + paper["cadence_sd_rpm_right"]),
                )
            )
    return [
        Comparison(
            "SD of the admitted cadence error (mean of both sides)",
            "admitted_cadence_error_sd_rpm",
            sd_rows,
        ),
        Comparison("cadence (mean of both sides)", "cadence_mean_rpm", cad_rows),
    ]


def evaluation_score(summary: dict, row: str) -> dict[str, float]:
    """``fesmj evaluate``'s numbers (the protocols' rows; one controller runs per run): the SD of
    the cadence and of the admitted cadence error xi' in Protocols A and B, the mean cadence in A
    (RPM)."""
    a, b = summary["A"], summary["B"]
    return {
        "cadence_sd_A_rpm": float(a["cadence_sd_rpm"]),
        "cadence_sd_B_rpm": float(b["cadence_sd_rpm"]),
        "admitted_cadence_error_sd_A_rpm": float(a["admitted_cadence_error_sd_rpm"]),
        "admitted_cadence_error_sd_B_rpm": float(b["admitted_cadence_error_sd_rpm"]),
        "cadence_mean_A_rpm": float(a["cadence_mean_rpm"]),
    }


def paper_both_sides(protocol: str, column: str, which: int) -> float:
    """Table I's mean over both sides of ``column`` (``which`` 0: the mean, 1: the SD)."""
    row = PAPER_MEAN[protocol]
    return mean_of([row[f"{column}_left"][which], row[f"{column}_right"][which]])


SCENARIO = Scenario(
    "tricycle-cadence",
    "split-crank FES tricycle: Protocols A and B, 180 s, P1-P4",
    "paper 003 Table I",
    ("adaptive-admittance",),
    "adaptive-admittance",
    plan,
    report,
    participants=common.PARTICIPANTS,
    default_duration=common.DURATION,
    regression=({"controller": "adaptive-admittance", "participants": ("P4",)},),
    evaluation=Protocol(
        "tricycle-cadence",
        "tricycle",
        "50 RPM after a 20 s motor ramp, Protocols A (adaptive admittance) and B, "
        "paper 003 Table I",
        ("adaptive-admittance",),
        {"adaptive-admittance": "cadence (paper 003 eq 8)"},
        (
            Metric("cadence_sd_A_rpm", "cadence SD, A (RPM)"),
            Metric("cadence_sd_B_rpm", "cadence SD, B (RPM)"),
            Metric("admitted_cadence_error_sd_A_rpm", "SD of xi', A (RPM)"),
            Metric("admitted_cadence_error_sd_B_rpm", "SD of xi', B (RPM)"),
            Metric("cadence_mean_A_rpm", "cadence mean, A (RPM; 50 asked)"),
        ),
        evaluation_score,
        {
            "adaptive-admittance": {
                "cadence_sd_A_rpm": paper_both_sides("A", "cadence_rpm", 1),
                "cadence_sd_B_rpm": paper_both_sides("B", "cadence_rpm", 1),
                "admitted_cadence_error_sd_A_rpm": paper_both_sides(
                    "A", "admitted_cadence_error_rpm", 1
                ),
                "admitted_cadence_error_sd_B_rpm": paper_both_sides(
                    "B", "admitted_cadence_error_rpm", 1
                ),
                "cadence_mean_A_rpm": paper_both_sides("A", "cadence_rpm", 0),
            }
        },
        "paper 003 Table I (mean of P1-P4, both sides)",
        run_as="adaptive-admittance",
        slots=("cadence-left", "cadence-right"),
        setup_keys=("channel", "angle_sensor", "velocity_sensor", "t_on", "rho", "align"),
        quick_duration=40.0,
    ),
)
