"""The fit layer: calibrating a participant to target metrics or to a recorded trial (the fit,
its problems, its result, the files it writes with provenance) and tuning a controller's gains on
a scenario's trial. Imports the experiment layer and below.

The public names of calibration, importable from here: what is fitted (:class:`FitParameter`), to
what (:class:`MetricTarget`, :class:`RecordTarget`), the fit (:func:`calibrate`,
:func:`calibrate_scenario`, :func:`uncertainty`), its result and its files."""

from fesmj.errors import CalibrationError
from fesmj.fit.calibrate import (
    calibrate,
    calibrate_scenario,
    scenario_jobs,
    start_values,
    uncertainty,
)
from fesmj.fit.files import (
    derived_provenance,
    participant_file,
    print_result,
    value_comments,
    write_calibration,
    write_participant,
)
from fesmj.fit.problems import (
    MetricProblem,
    MetricTarget,
    RecordProblem,
    RecordTarget,
    load_record,
    metric_unit,
    replay_spec,
    replay_trains,
    stimulator_channels,
)
from fesmj.fit.result import CalibrationResult, FitParameter

__all__ = [
    "CalibrationError",
    "CalibrationResult",
    "FitParameter",
    "MetricProblem",
    "MetricTarget",
    "RecordProblem",
    "RecordTarget",
    "calibrate",
    "calibrate_scenario",
    "derived_provenance",
    "load_record",
    "metric_unit",
    "participant_file",
    "print_result",
    "replay_spec",
    "replay_trains",
    "scenario_jobs",
    "start_values",
    "stimulator_channels",
    "uncertainty",
    "value_comments",
    "write_calibration",
    "write_participant",
]
