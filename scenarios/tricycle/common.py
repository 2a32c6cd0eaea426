"""The split-crank FES tricycle protocol of paper 003 (Cousin, Rouse, Dixon 2021), shared by its
scenarios (``tricycle-cadence``: Protocols A and B; ``tricycle-volition``: Protocol C).

Rig and riders: ``models/split_crank_tricycle`` (its README has every value and its source), virtual
riders P1-P4 (Sec. V-B) whose published values (condition, stimulated muscles, comfort limits,
tau_d, the Table I rows) are each participant file's ``[paper.methods]`` and
``[paper.table_I.<protocol>]`` and whose controller gains are its ``[gains.cadence]`` /
``[gains.adaptive-admittance]`` / ``[gains.rider]``.

Protocol (Sec. V-B): 180 s; the first 20 s (``T_ON``) a smooth motor-only ramp to 50 RPM, then the
cadence controllers (eq 8, one per side, :class:`~fesmj.controllers.cadence.Cadence`) stimulate
and the admittance motor controller (eqs 10-16, :class:`~fesmj.controllers.adaptive_admittance.
AdaptiveAdmittance`) starts its filters and adaptation. Protocol B: Gamma = 0.

Stimulation (Sec. V-A): RehaStim 1, 60 Hz, pulse width modulated (20-500 us in 1 us steps), fixed
amplitudes 90 / 80 / 70 mA on quadriceps / hamstrings / gluteals, one channel per muscle, each
with the participant's comfort limit; the windows of eq (4) from the rig's transfer ratios at
q_stim = q + 0.1 q' (:class:`fesmj.scenarios.tricycle.crank_windows.CrankWindows`).

Sensing: each crank's encoder (``ENCODER_COUNTS`` counts per revolution; the paper gives none) and
its velocity differentiated from it (``fesmj.parts.sensors.EncoderVelocity``, two 10-ms stages); the
power meters' interaction torque (the ``z`` component of ``power_meter_<side>``: the rider's
torque on the crank, positive forward), fed to eq (10) as its average over the last crank
revolution (``TORQUE_CELLS``: SRM meters report torque per revolution; fed the instantaneous torque,
whose time average the leg's weight biases by 0.4-1.3 N m through the speed fluctuation, P1's
admitted cadence settles at 46.5 / 40.5 RPM in A / B: models/split_crank_tricycle/README.md).
Table I's tau columns are what the meter reports (:func:`torque_per_revolution`); the
instantaneous torque's mean and SD are kept beside them (``interaction_torque_instant_*``).

Control: every ``CONTROL_PERIOD`` (2 ms, 500 Hz; the paper gives no rate); physics 1 ms.

Initial estimates theta_hat(0) (the paper gives none): the rig's rigid-body dynamics fitted to the
regressor (:func:`~fesmj.controllers.adaptive_admittance.nominal_theta`), the same in A and B:
without it the robust terms alone (k5 <= 10) cannot carry the unbalanced leg (its weight's torque
swings +-15 N m at the crank) and Protocol B stalls (README, "Why theta_hat(0) is not 0").
"""

from __future__ import annotations

import functools
import math
from typing import Any

import mujoco
import numpy as np

from fesmj.controllers.adaptive_admittance import PAPER_GAMMA, nominal_theta
from fesmj.controllers.cadence import RPM
from fesmj.models import scene_path
from fesmj.participant import Participant, load_participant

RIG = "split_crank_tricycle"
PARTICIPANTS = ("P1", "P2", "P3", "P4")
SIDES = ("left", "right")
MUSCLES = ("quadriceps", "hamstrings", "gluteals")
AMPLITUDE_MA = {"quadriceps": 90.0, "hamstrings": 80.0, "gluteals": 70.0}  #: Sec. V-A
FREQUENCY = 60.0  #: Hz, Sec. V-A
DEVICE_RANGE, RESOLUTION = (20.0, 500.0), 1.0  #: us, RehaStim pulse widths
DURATION, T_ON, CADENCE_RPM = 180.0, 20.0, 50.0  #: Sec. V-B
#: q_d re-anchored at the switch-on (the controllers' ``align``): after the motor-only ramp every
#: crank lags the ramp's angle by about 2 rad (the motor's eq 15 with beta 0.15 1/s corrects
#: position slowly), and with that error eq (8) asked 400-600 us at once: every rider at the
#: comfort limit in the first second, P4 included, whom the paper never saw reach his. Paper 003
#: records the errors from the switch-on and has the stimulation build up with them ("did not
#: require error accumulation to ramp up" of Protocol C only). What it changed:
#: models/split_crank_tricycle/README.md, "Stimulation at the comfort limit".
ALIGN = True
ENCODER_COUNTS = 10000  #: counts per revolution (not in the paper)
VELOCITY_FILTER_TAU = 0.010  #: s, each of the two stages
CONTROL_PERIOD = 0.002  #: s
TORQUE_CELLS = 72  #: the meters' torque per revolution, in 5-deg cells
PROTOCOLS = ("A", "B", "C")
TITLE = "split-crank FES tricycle"
#: Bounds of the projection of eq (16) (theta units: kg m^2, N m, N m s/rad): physical limits of
#: one side's inertia, weight torque and friction, wide around the nominal model.
THETA_MIN = (0.0, -0.5, -0.5, -30.0, -30.0, -30.0, -30.0, 0.0)
THETA_MAX = (1.0, 0.5, 0.5, 30.0, 30.0, 30.0, 30.0, 3.0)


def participant(name: str) -> Participant:
    return load_participant(RIG, name)


def methods(name: str) -> dict[str, Any]:
    """Sec. V-B about participant ``name`` (its file's ``[paper.methods]``)."""
    return dict(participant(name).paper["methods"])


def paper_row(name: str, protocol: str) -> dict[str, float]:
    """Paper 003 Table I row of participant ``name`` under ``protocol``
    (``[paper.table_I.<protocol>]``)."""
    return dict(participant(name).paper["table_I"][protocol])


def channels(name: str) -> list[str]:
    """The stimulated muscles (one channel each), left first: all three groups on both legs, or the
    quadriceps only (P1)."""
    return [f"{m}_{x}" for x in SIDES for m in MUSCLES if m in methods(name)["stimulated_muscles"]]


def stimulator(name: str) -> dict[str, Any]:
    """The RehaStim as :class:`~fesmj.parts.stimulator.Stimulator` keywords, with the comfort limits
    rho."""
    info, chans = methods(name), channels(name)
    return {
        "modulation": "pulse_width",
        "frequency": FREQUENCY,
        "channels": chans,
        "device_range": list(DEVICE_RANGE),
        "resolution": RESOLUTION,
        "comfort_limit": [float(info[f"comfort_limit_{c}_us"]) for c in chans],
        "fixed_amplitude": [AMPLITUDE_MA[c.rsplit("_", 1)[0]] for c in chans],
    }


def measurements() -> dict[str, Any]:
    out = {}
    for x in SIDES:
        out[f"crank_{x}_angle"] = {"type": "encoder", "counts_per_rev": ENCODER_COUNTS}
    for x in SIDES:
        out[f"crank_{x}_velocity"] = {
            "type": "encoder_velocity",
            "source": f"crank_{x}_angle",
            "tau": VELOCITY_FILTER_TAU,
        }
    return out


def reference(side: str = "left", ramp: float = T_ON) -> dict[str, Any]:
    """The desired crank angle of ``side``: the ramp to 50 RPM over ``ramp`` s from its ``home``
    angle (left 0, right pi)."""
    return {
        "type": "cadence-ramp",
        "cadence_rpm": CADENCE_RPM,
        "ramp": ramp,
        "start": 0.0 if side == "left" else math.pi,
    }


@functools.cache
def theta0() -> tuple[float, ...]:
    """theta_hat(0): the rig's rigid-body model (both sides have the same, by symmetry)."""
    return tuple(
        round(v, 6) for v in nominal_theta(mujoco.MjModel.from_xml_path(str(scene_path(RIG))))[0]
    )


def cadence_gains(name: str) -> dict[str, float]:
    """Eq (8)'s gains for participant ``name`` with rho the highest comfort limit of its channels
    (the stimulator holds each channel to its own)."""
    g = participant(name).gains_for("cadence")
    return {**g, "rho": max(stimulator(name)["comfort_limit"])}


def controllers(name: str, protocol: str, t_on: float = T_ON) -> list[dict[str, Any]]:
    """The controllers of one trial as components: two cadence controllers, the admittance motor
    controller (Gamma = 0 for Protocol B) and, for a participant with ``[gains.rider]``, the rider's
    own torques (tremor; volition in Protocol C). ``t_on``: the ramp's length and when the
    controllers switch on (20 s; shorter in tests)."""
    p, cad = participant(name), cadence_gains(name)
    out = [
        {
            "name": f"cadence-{x}",
            "type": "cadence",
            "reference": reference(x, t_on),
            **cad,
            "t_on": t_on,
            "align": ALIGN,
            "channel": f"u_h_{x}",
            "angle_sensor": f"crank_{x}_angle",
            "velocity_sensor": f"crank_{x}_velocity",
        }
        for x in SIDES
    ]
    motor = dict(p.gains_for("adaptive-admittance"))
    out.append(
        {
            "name": "adaptive-admittance",
            "type": "adaptive-admittance",
            "reference": reference("left", t_on),
            "tau_d": float(methods(name)["tau_d_Nm"]),
            **motor,
            "cadence": cad,
            "t_on": t_on,
            "align": ALIGN,
            "gamma": [0.0] * 8 if protocol == "B" else list(PAPER_GAMMA),
            "theta0": list(theta0()),
            "theta_min": list(THETA_MIN),
            "theta_max": list(THETA_MAX),
            "torque_cells": TORQUE_CELLS,
        }
    )
    if "rider" in p.gains:
        rider = dict(p.gains_for("rider"))
        volition = rider.pop("volition", None)
        spec = {"name": "rider", "type": "rider", **rider, "t_on": t_on}
        if protocol == "C":
            spec.update(reference=reference("right", t_on), volition=volition, displayed="right")
        out.append(spec)
    return out


def trial(
    scenario: str,
    name: str,
    who: str,
    protocol: str,
    duration: float = DURATION,
    seed: int = 0,
    t_on: float = T_ON,
    **fields: Any,
) -> dict[str, Any]:
    """The keyword arguments of a :class:`~fesmj.experiment.trial.TrialSpec` for one protocol of one
    rider."""
    tags = {
        "participant": who,
        "protocol": protocol,
        "title": TITLE,
        "plots": PLOTS,
        "marks": [[t_on, "FES and admittance on"]],
    }
    return dict(
        name=name,
        scenario=scenario,
        rig=RIG,
        participant=who,
        duration=duration,
        stimulator=stimulator(who),
        controllers=controllers(who, protocol, t_on),
        measurements=measurements(),
        pattern={"type": "crank-windows", "threshold": 0.5, "advance": 0.1},
        control_period=CONTROL_PERIOD,
        seed=seed,
        metrics=[{"type": "tricycle_table_i", "start": t_on}],
        tags=tags,
        **fields,
    )


PLOTS = [
    {
        "title": "cadence",
        "unit": "RPM",
        "columns": [
            "controller/adaptive-admittance/cadence_rpm_left",
            "controller/adaptive-admittance/cadence_rpm_right",
            "controller/adaptive-admittance/admitted_cadence_rpm",
            "controller/adaptive-admittance/desired_cadence_rpm",
        ],
    },
    {
        "title": "admitted cadence error",
        "unit": "RPM",
        "columns": [
            "controller/adaptive-admittance/xi_dot_rpm_left",
            "controller/adaptive-admittance/xi_dot_rpm_right",
        ],
    },
    {
        "title": "motor current",
        "unit": "A",
        "columns": [
            "controller/adaptive-admittance/u_e_left",
            "controller/adaptive-admittance/u_e_right",
        ],
    },
    {
        "title": "interaction torque",
        "unit": "N m",
        "columns": ["sensor/power_meter_left/z", "sensor/power_meter_right/z"],
    },
    {
        "title": "stimulation",
        "unit": "us",
        "columns": ["pattern/u_h_left", "pattern/u_h_right"],
    },
]


# ---------------------------------------------------------------- Table I metrics


def _mean_sd(x: np.ndarray) -> tuple[float, float]:
    """Mean and SD of ``x``; NaN (null in metrics.json) for no values, e.g. no completed crank
    revolution in a trial shorter than one after the switch-on."""
    if np.size(x) == 0:
        return math.nan, math.nan
    return float(np.mean(x)), float(np.std(x))


def torque_per_revolution(time: np.ndarray, angle: np.ndarray, torque: np.ndarray) -> np.ndarray:
    """The interaction torque as an SRM power meter reports it: one value per completed crank
    revolution, the time average of the torque over that revolution (N m).

    SRM meters transmit the ANT+ bicycle-power profile's "crank torque frequency" page (0x20): the
    event count, time stamp and accumulated torque ticks are updated once per crank revolution, and
    the receiver's torque is the torque ticks of the last revolution over its period (ANT+ Device
    Profile Bicycle Power, D00001086, section on crank-torque-frequency sensors; the radio repeats
    the last revolution's values at about 4 Hz, so a sample of the stream holds no more than the
    revolutions do). Revolutions are counted from the first sample of ``angle`` (rad, the crank's
    angle, unwrapped); a partial last revolution is dropped."""
    turns = np.floor((angle - angle[0]) / (2.0 * math.pi)).astype(np.int64)
    starts = np.flatnonzero(np.diff(turns)) + 1
    if starts.size < 1:
        return np.empty(0)
    edges = np.concatenate(([0], starts))
    dt = np.diff(time, append=time[-1])
    sums = np.add.reduceat(torque * dt, edges)[:-1]
    periods = np.add.reduceat(dt, edges)[:-1]
    return sums / periods


def _controller_signal(record, sim, signal: str) -> np.ndarray | None:
    """The column ``controller/<name>/<signal>`` of the first controller that records ``signal``
    (an admittance controller's admitted cadence), or None when none does."""
    for name, c in sim.stack.entries:
        if signal in c.signal_names:
            return record[f"controller/{name}/{signal}"]
    return None


def table_i_metrics(record, sim, start: float = T_ON) -> dict[str, float]:
    """Paper 003 Table I over t >= ``start`` (mean and SD over the samples), from the rig's signals
    whichever controllers ran: per side the cadence (RPM, the encoder estimate
    ``sensor/crank_<side>_velocity``), the motor current (A, signed as commanded,
    ``motor/motor_<side>/command``) and the interaction torque (N m,
    ``sensor/power_meter_<side>/z``) as the meter reports it (per revolution,
    :func:`torque_per_revolution`; ``interaction_torque_instant_*``: over the samples); the
    stimulation (:func:`stimulation_metrics`). The admitted cadence error xi' (RPM) and the
    average admitted cadence q_alpha' = q_d' + (q_a,L' + q_a,R') / 2 (RPM) are an admittance
    controller's own: read from the controller that records ``xi_dot_rpm_<side>`` /
    ``admitted_cadence_rpm``, NaN (null in metrics.json) when none does."""
    t = record.time
    w = t >= start - 1e-9
    out: dict[str, float] = {}
    for x in SIDES:
        cadence = record[f"sensor/crank_{x}_velocity"] / RPM
        out[f"cadence_mean_rpm_{x}"], out[f"cadence_sd_rpm_{x}"] = _mean_sd(cadence[w])
        xi_dot = _controller_signal(record, sim, f"xi_dot_rpm_{x}")
        (
            out[f"admitted_cadence_error_mean_rpm_{x}"],
            out[f"admitted_cadence_error_sd_rpm_{x}"],
        ) = _mean_sd(np.empty(0) if xi_dot is None else xi_dot[w])
        out[f"motor_current_mean_A_{x}"], out[f"motor_current_sd_A_{x}"] = _mean_sd(
            record[f"motor/motor_{x}/command"][w]
        )
        tau = record[f"sensor/power_meter_{x}/z"][w]
        reported = torque_per_revolution(t[w], record[f"joint/crank_{x}/angle"][w], tau)
        out[f"interaction_torque_mean_Nm_{x}"], out[f"interaction_torque_sd_Nm_{x}"] = _mean_sd(
            reported
        )
        (
            out[f"interaction_torque_instant_mean_Nm_{x}"],
            out[f"interaction_torque_instant_sd_Nm_{x}"],
        ) = _mean_sd(tau)
        omega = record[f"joint/crank_{x}/velocity"][w]
        out[f"interaction_torque_work_mean_Nm_{x}"] = float(np.mean(tau * omega) / np.mean(omega))
    for key in (
        "cadence_mean_rpm",
        "cadence_sd_rpm",
        "admitted_cadence_error_mean_rpm",
        "admitted_cadence_error_sd_rpm",
    ):
        out[key] = 0.5 * (out[f"{key}_left"] + out[f"{key}_right"])
    admitted = _controller_signal(record, sim, "admitted_cadence_rpm")
    out["admitted_cadence_mean_rpm"], out["admitted_cadence_sd_rpm"] = _mean_sd(
        np.empty(0) if admitted is None else admitted[w]
    )
    out.update(stimulation_metrics(record, sim, start))
    return out


def stimulation_metrics(record, sim, start: float) -> dict[str, float]:
    """Per side: the mean stimulation input u_h (the crank windows' ``pattern/u_h_<side>``,
    stimulator units: us) over the first and the last 40 s after ``start``, the fraction of the
    time it is at the comfort limit rho (the highest of the stimulator's channels, as
    :func:`cadence_gains` gives the cadence controllers), and the fitness of each muscle at the
    end."""
    t = record.time
    out: dict[str, float] = {}
    end = float(t[-1])
    first, last = (t >= start - 1e-9) & (t < start + 40.0), t >= end - 40.0
    rho = max(sim.stimulator.comfort_limits)
    for x in SIDES:
        u = record[f"pattern/u_h_{x}"]
        out[f"stimulation_mean_us_first_40s_{x}"] = float(np.mean(u[first]))
        out[f"stimulation_mean_us_last_40s_{x}"] = float(np.mean(u[last]))
        after = t >= start - 1e-9
        out[f"stimulation_saturated_fraction_{x}"] = float(np.mean(u[after] >= rho - 1e-9))
    for mu in sim.muscles:
        out[f"fitness_end_{mu.name}"] = float(record[f"muscle/{mu.name}/fatigue"][-1])
    return out
