"""The tricycle's Table I metrics read the rig's signals, not the built-in controllers' internals:
the same numbers as before for the paper's controllers (the columns they read now equal the
controllers' own signals bit for bit), and no KeyError for controllers named and built otherwise."""

from __future__ import annotations

import math

import numpy as np

from fesmj import Controller, Simulation, Stimulator, load_participant
from fesmj.controllers.cadence import RPM
from fesmj.experiment.registry import build
from fesmj.experiment.trial import TrialSpec, build_simulation
from fesmj.scenarios.tricycle import common


def test_the_rig_signals_equal_the_built_in_controllers_own():
    spec = TrialSpec(**common.trial("test", "p3", "P3", "A", duration=1.5, t_on=0.5))
    sim = build_simulation(spec)
    record = sim.run(spec.duration)
    c = "controller/adaptive-admittance/"
    for x in common.SIDES:
        assert np.array_equal(record[f"pattern/u_h_{x}"], record[f"controller/cadence-{x}/u_h"])
        assert np.array_equal(record[f"motor/motor_{x}/command"], record[f"{c}u_e_{x}"])
        assert np.array_equal(
            record[f"sensor/crank_{x}_velocity"] / RPM, record[f"{c}cadence_rpm_{x}"]
        )
        rho = sim.stack.controllers[sim.stack.names.index(f"cadence-{x}")].rho
        assert rho == max(sim.stimulator.comfort_limits)
    metrics = common.table_i_metrics(record, sim, 0.5)
    w = record.time >= 0.5 - 1e-9
    assert metrics["admitted_cadence_error_sd_rpm_left"] == float(
        np.std(record[f"{c}xi_dot_rpm_left"][w])
    )


class Push(Controller):
    """One side's constant pulse width (us) and nothing else: a controller named otherwise."""

    units = "us"

    def __init__(self, side: str, width: float):
        self.name, self.outputs, self.width = f"push-{side}", (f"u_h_{side}",), width

    def law(self, t, readings):
        return [self.width]


def test_a_controller_named_otherwise_gets_the_metrics_from_the_rig():
    sim = Simulation(
        common.RIG,
        load_participant(common.RIG, "P1"),
        Stimulator(**common.stimulator("P1")),
        [Push("left", 200.0), Push("right", 60.0)],
        pattern=build({"type": "crank-windows"}),
        measurements={k: build(v) for k, v in common.measurements().items()},
        control_period=common.CONTROL_PERIOD,
        loop="python",
    )
    record = sim.run(1.0)
    metrics = common.table_i_metrics(record, sim, 0.2)
    assert metrics["stimulation_mean_us_first_40s_left"] == 200.0  # u_h as sent, before the windows
    assert metrics["stimulation_saturated_fraction_left"] == 1.0  # 200 us >= P1's 130-us limit
    assert metrics["stimulation_saturated_fraction_right"] == 0.0
    assert metrics["motor_current_mean_A_left"] == 0.0  # no motor controller
    assert math.isnan(metrics["admitted_cadence_error_mean_rpm"])  # no admittance controller
    assert math.isfinite(metrics["cadence_mean_rpm_left"])
