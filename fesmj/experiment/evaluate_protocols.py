"""The protocols ``fesmj evaluate`` scores a controller on: per rig, the papers' scenarios that can
run a user's controller, their built-in controllers, the metrics that rank them and the papers'
published values.

Which scenarios: those that build a controller from a reference and gains. The joint-tracking leg
scenarios of paper 002 (``leg-tracking``, ``leg-trajectories``, ``leg-step-load``) run any
registered controller by its own name (``open_to_registered``). Paper 000's arm scenarios and paper
003's tricycle build only their own controllers, so the user's controller takes a built-in one's
place (its *slot*): it is built as ``Class(reference, **setup, **params)`` with the slot's
reference and the set-up arguments of the slot's component its constructor names (the arm: Table
I's ``thresholds``, ``saturations`` (us) and the EMD ``tau`` (s); the tricycle: ``channel``
(``u_h_left`` / ``u_h_right``), ``angle_sensor``, ``velocity_sensor``, ``t_on`` (s), ``rho`` (the
comfort limit, us), ``align``), and it runs under the slot's name, so the scenario's report
finds it where it finds the built-in (the tricycle's metrics read the rig's signals). Paper 001's
fatigue scenarios (``leg-fatigue-30s``, ``leg-fatigue-2min``) are not here: their controllers are
built from the paper's identified estimates and their metrics rerun paper 001's fatigue estimator
on the controller's output, which a user's controller does not have.

Each :class:`Protocol` has its metrics (the first ranks: lower is better), a ``score`` that reads
a controller's numbers from the scenario's own ``summary`` rows, and the paper's values of the
controllers the paper reports.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

LEG_TRAJECTORIES = ("constant-6s", "constant-2s", "triple", "triple-high-range")
#: paper 002 Table III, RISE: RMS error (deg) per trajectory
LEG_TABLE_III_RMS = {
    "constant-6s": 2.88,
    "constant-2s": 4.11,
    "triple": 3.27,
    "triple-high-range": 5.46,
}


@dataclass(frozen=True)
class Metric:
    """A column: its ``key`` in ``evaluate.json`` (units in the name) and its ``label`` (units in
    brackets)."""

    key: str
    label: str


@dataclass(frozen=True)
class Rig:
    """What a controller on a rig drives: its ``outputs`` (stimulation channels or pattern
    inputs), the stimulator's ``units``, the ``signals`` the protocols' metrics read, a reference
    and set-up arguments to build a sample instance with."""

    name: str
    outputs: tuple[str, ...]
    units: str
    signals: tuple[str, ...]
    reference: Mapping[str, Any]
    setup: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Protocol:
    """One scenario as ``fesmj evaluate`` runs it (see the module docstring)."""

    scenario: str
    rig: str
    title: str
    builtins: tuple[str, ...]  #: the ``--controller`` values of the built-in controllers
    labels: Mapping[str, str]  #: builtin -> its row label
    metrics: tuple[Metric, ...]  #: the first ranks (lower is better)
    score: Callable[[Mapping[str, Any], str], dict[str, float]]
    paper: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    paper_source: str = ""
    run_as: str | None = None  #: the built-in whose slot a user's controller takes (None: own name)
    slots: tuple[str, ...] = ()  #: the component names it replaces
    setup_keys: tuple[str, ...] = ()  #: the slot's set-up arguments passed if the class names them
    quick_duration: float | None = None  #: ``--quick``'s duration (None: the scenario's default)
    note: str = ""  #: what a reader of the table needs to know (printed under its heading)

    @property
    def primary(self) -> Metric:
        return self.metrics[0]


def _mean(values) -> float:
    """The mean of ``values``; NaN if any is missing (None or NaN: a window the trial did not
    reach, a response that never settled)."""
    values = [math.nan if v is None else float(v) for v in values]
    return sum(values) / len(values) if values and all(map(math.isfinite, values)) else math.nan


def _picked(keys: tuple[str, ...]) -> Callable[[Mapping[str, Any], str], dict[str, float]]:
    def score(summary: Mapping[str, Any], row: str) -> dict[str, float]:
        return {k: float(summary[row][k]) for k in keys}

    return score


def _trajectories(summary: Mapping[str, Any], row: str) -> dict[str, float]:
    per = {t: float(summary[f"{row}/{t}"]["rms_error_deg"]) for t in LEG_TRAJECTORIES}
    out = {"rms_error_mean_of_4_deg": _mean(per.values())}
    out |= {f"rms_error_{t}_deg": v for t, v in per.items()}
    return out


def _step_load(summary: Mapping[str, Any], row: str) -> dict[str, float]:
    m = summary[row]
    return {
        "steady_state_error_set_points_deg": _mean(
            [m[f"steady_state_error_{w}_deg"] for w in ("high", "low", "final")]
        ),
        "steady_state_error_after_load_deg": float(m["steady_state_error_after_load_deg"]),
        "max_error_after_load_deg": float(m["max_error_after_load_deg"]),
        "settling_time_step_down_s": float(m["settling_time_step_down_s"]),
        "settling_time_step_up_s": float(m["settling_time_step_up_s"]),
    }


def _disturbance(summary: Mapping[str, Any], row: str) -> dict[str, float]:
    trials = ("none", "flexor", "extensor")
    return {
        "settling_time_after_disturbance_mean_s": _mean(
            [summary[f"{row}/{t}"]["settling_time_after_disturbance_s"] for t in trials[1:]]
        ),
        "step_settling_time_mean_s": _mean(
            [summary[f"{row}/{t}"]["settling_time_s"] for t in trials]
        ),
        "steady_state_error_deg": float(summary[f"{row}/none"]["steady_state_error_deg"]),
    }


def _tricycle(summary: Mapping[str, Any], row: str) -> dict[str, float]:
    a, b = summary["A"], summary["B"]
    return {
        "cadence_sd_A_rpm": float(a["cadence_sd_rpm"]),
        "cadence_sd_B_rpm": float(b["cadence_sd_rpm"]),
        "admitted_cadence_error_sd_A_rpm": float(a["admitted_cadence_error_sd_rpm"]),
        "admitted_cadence_error_sd_B_rpm": float(b["admitted_cadence_error_sd_rpm"]),
        "cadence_mean_A_rpm": float(a["cadence_mean_rpm"]),
    }


_TRACKING = ("rms_error_deg", "max_steady_state_error_deg", "steady_state_rms_error_deg")
_LEG_LABELS = {"rise": "RISE (paper 002)", "pd": "PD (paper 001's)"}
_ARM_LABELS = {"pd-dc": "PD-DC (paper 000)", "pd-a": "PD-A (paper 000)"}
_ARM_SETUP = ("thresholds", "saturations", "tau")
_TRICYCLE_SETUP = ("channel", "angle_sensor", "velocity_sensor", "t_on", "rho", "align")

PROTOCOLS: tuple[Protocol, ...] = (
    Protocol(
        "leg-tracking",
        "leg",
        "two-period trajectory (4 s + 6 s, 10-50 deg), paper 002 Table II",
        ("rise", "pd"),
        _LEG_LABELS,
        (
            Metric("rms_error_deg", "RMS error (deg)"),
            Metric("max_steady_state_error_deg", "max error, t > 4 s (deg)"),
            Metric("steady_state_rms_error_deg", "RMS error, t > 4 s (deg)"),
            Metric("stimulation_rms_mA", "stimulation RMS (mA)"),
        ),
        _picked((*_TRACKING, "stimulation_rms_mA")),
        {"rise": {"rms_error_deg": 2.75, "max_steady_state_error_deg": 6.32}},
        "paper 002 Table II (RISE, mean of 5 subjects' 10 legs)",
        quick_duration=8.0,
    ),
    Protocol(
        "leg-trajectories",
        "leg",
        "four trajectories (constant 6 s, 2 s, triple periodic, 65 deg range), paper 002 Table III",
        ("rise", "pd"),
        _LEG_LABELS,
        (
            Metric("rms_error_mean_of_4_deg", "RMS error, mean of the 4 (deg)"),
            *(Metric(f"rms_error_{t}_deg", f"RMS {t} (deg)") for t in LEG_TRAJECTORIES),
        ),
        _trajectories,
        {
            "rise": {
                "rms_error_mean_of_4_deg": _mean(LEG_TABLE_III_RMS.values()),
                **{f"rms_error_{t}_deg": v for t, v in LEG_TABLE_III_RMS.items()},
            }
        },
        "paper 002 Table III (RISE, one subject)",
        quick_duration=8.0,
    ),
    Protocol(
        "leg-step-load",
        "leg",
        "15 deg steps (35 -> 20 -> 35 deg), +4.5 kg once settled, paper 002 Fig. 7",
        ("rise", "pd"),
        _LEG_LABELS,
        (
            Metric("steady_state_error_set_points_deg", "steady-state abs. error, 35-20-35 (deg)"),
            Metric("steady_state_error_after_load_deg", "steady-state abs. error, +4.5 kg (deg)"),
            Metric("max_error_after_load_deg", "max abs. error after the load (deg)"),
            Metric("settling_time_step_down_s", "1-deg settling, step down (s)"),
            Metric("settling_time_step_up_s", "1-deg settling, step up (s)"),
        ),
        _step_load,
        {"rise": {"max_error_after_load_deg": 3.0}},
        "paper 002 Fig. 7 (RISE: max 3 deg after the load, steady state within 1 deg)",
        note="The load is added once the knee has settled (within 1.5 deg for 2 s): a controller "
        "that never settles has no after-load values; a mean over legs is missing when one leg's "
        "value is.",
    ),
    Protocol(
        "arm-tracking",
        "arm",
        "0-60 deg, 4 s period, 8 periods, paper 000 Table II",
        ("pd-dc", "pd-a"),
        _ARM_LABELS,
        (
            Metric("rms_error_deg", "RMSE (deg)"),
            Metric("steady_state_rms_error_deg", "SSE (deg)"),
            Metric("max_steady_state_error_deg", "max SSE (deg)"),
        ),
        _picked(_TRACKING),
        {
            "pd-dc": {
                "rms_error_deg": 8.11,
                "steady_state_rms_error_deg": 6.42,
                "max_steady_state_error_deg": 18.57,
            },
            "pd-a": {
                "rms_error_deg": 9.81,
                "steady_state_rms_error_deg": 8.63,
                "max_steady_state_error_deg": 26.0,
            },
        },
        "paper 000 Table II (average of S1-S4)",
        run_as="pd-dc",
        slots=("pd-dc",),
        setup_keys=_ARM_SETUP,
        quick_duration=16.0,
    ),
    Protocol(
        "arm-disturbance",
        "arm",
        "regulation at 60 deg, flexing and extending impulses at 10 and 20 s, paper 000 Table III",
        ("pd-dc", "pd-a"),
        _ARM_LABELS,
        (
            Metric("settling_time_after_disturbance_mean_s", "5 % settling after impulses (s)"),
            Metric("step_settling_time_mean_s", "5 % settling of the step (s)"),
            Metric("steady_state_error_deg", "steady-state error (deg)"),
        ),
        _disturbance,
        {
            "pd-dc": {
                "settling_time_after_disturbance_mean_s": (3.4 + 4.2) / 2,
                "step_settling_time_mean_s": (7.9 + 8.3 + 6.3) / 3,
            }
        },
        "paper 000 Table III (PD-DC)",
        run_as="pd-dc",
        slots=("pd-dc",),
        setup_keys=_ARM_SETUP,
    ),
    Protocol(
        "arm-fatigue",
        "arm",
        "the tracking task for 2 minutes, before and after 70 s, paper 000 Table IV",
        ("pd-dc", "pd-a"),
        _ARM_LABELS,
        (
            Metric("rms_error_deg", "RMSE, whole trial (deg)"),
            Metric("rmse_before_70s_deg", "RMSE, t < 70 s (deg)"),
            Metric("rmse_after_70s_deg", "RMSE, t > 70 s (deg)"),
        ),
        _picked(("rms_error_deg", "rmse_before_70s_deg", "rmse_after_70s_deg")),
        {
            "pd-dc": {
                "rms_error_deg": 15.34,
                "rmse_before_70s_deg": 6.68,
                "rmse_after_70s_deg": 27.4,
            }
        },
        "paper 000 Table IV (PD-DC, one participant)",
        run_as="pd-dc",
        slots=("pd-dc",),
        setup_keys=_ARM_SETUP,
        quick_duration=80.0,
    ),
    Protocol(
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
        _tricycle,
        {
            "adaptive-admittance": {
                "cadence_sd_A_rpm": (1.79 + 1.93) / 2,
                "cadence_sd_B_rpm": (4.05 + 4.16) / 2,
                "admitted_cadence_error_sd_A_rpm": (1.78 + 1.77) / 2,
                "admitted_cadence_error_sd_B_rpm": (4.19 + 3.91) / 2,
                "cadence_mean_A_rpm": (49.20 + 49.13) / 2,
            }
        },
        "paper 003 Table I (mean of P1-P4, both sides)",
        run_as="adaptive-admittance",
        slots=("cadence-left", "cadence-right"),
        setup_keys=_TRICYCLE_SETUP,
        quick_duration=40.0,
    ),
)

RIGS: dict[str, Rig] = {
    "leg": Rig(
        "leg",
        ("quadriceps",),
        "mA",
        ("error",),
        {"type": "sinusoid", "low": 0.1745, "high": 0.8727, "period": 4.0},
    ),
    "arm": Rig(
        "arm",
        ("biceps", "triceps"),
        "us",
        ("error", "u_biceps", "u_triceps"),
        {"type": "sinusoid", "low": 0.0, "high": 1.0472, "period": 4.0},
        {
            "thresholds": {"biceps": 160.0, "triceps": 170.0},
            "saturations": {"biceps": 420.0, "triceps": 450.0},
            "tau": 0.1,
        },
    ),
    "tricycle": Rig(
        "tricycle",
        ("u_h_left", "u_h_right"),
        "us",
        (),  # its metrics read the rig's signals (pattern/u_h_<side>, crank velocities, motors)
        {"type": "cadence-ramp", "cadence_rpm": 50.0, "ramp": 20.0, "start": 0.0},
        {
            "channel": "u_h_left",
            "angle_sensor": "crank_left_angle",
            "velocity_sensor": "crank_left_velocity",
            "t_on": 20.0,
            "rho": 400.0,
            "align": True,
        },
    ),
}


def protocols(rig: str, only: tuple[str, ...] = ()) -> list[Protocol]:
    """The protocols of ``rig`` (or the named ones among them)."""
    from fesmj.errors import ParameterError

    if rig not in RIGS:
        raise ParameterError("--rig", rig, " | ".join(RIGS))
    mine = [p for p in PROTOCOLS if p.rig == rig]
    unknown = [s for s in only if s not in {p.scenario for p in mine}]
    if unknown:
        raise ParameterError(
            "--protocol",
            unknown[0],
            f"a protocol of the {rig}: {', '.join(p.scenario for p in mine)}",
        )
    return [p for p in mine if not only or p.scenario in only]
