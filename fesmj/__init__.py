"""fesmj: a MuJoCo-based virtual lab for functional electrical stimulation (FES) experiments.

    rig (MJCF) + virtual participant + stimulator + controllers + protocol
        -> trial record -> metrics

The public API, importable from here: one trial as objects (:class:`Simulation` of a :class:`Rig`,
muscles as motor-unit pools from a :class:`Participant`, a :class:`Stimulator`, a stack of
:class:`Controller`; a user's control law compiled: :func:`control_law`,
:class:`LawController`), trials as data (:class:`TrialSpec`, :func:`run_trial`, :class:`Chain`),
scenarios (:class:`Scenario`, :class:`RunOptions`, :func:`scenario`), the registry of named
components (:func:`register`), records (:class:`TrialRecord`) and the typed errors. The layers
behind them (``fesmj.rig``, ``fesmj.parts``, ``fesmj.engine``, ``fesmj.view``,
``fesmj.experiment``, ``fesmj.fit``) and how they fit: ``docs/architecture.md``.
"""

from fesmj.engine.checkpoint import Snapshot
from fesmj.engine.record import TrialRecord
from fesmj.engine.simulation import Simulation
from fesmj.errors import (
    CalibrationError,
    ComponentError,
    ControllerOutputError,
    FesmjError,
    ModelFileError,
    ParameterError,
    SimulationDivergedError,
    UnknownNameError,
)
from fesmj.experiment.registry import register
from fesmj.experiment.scenario import RunOptions, Scenario
from fesmj.experiment.trial import Chain, TrialResult, TrialSpec, run_trial
from fesmj.participant import Participant, list_participants, load_participant
from fesmj.parts.control_law import LawController, control_law
from fesmj.parts.controller import (
    Controller,
    ControlStack,
    JointTracker,
    KernelController,
    OpenLoop,
)
from fesmj.parts.events import Event, Settled
from fesmj.parts.stimulator import Stimulator
from fesmj.rig.rig import Rig

__version__ = "0.4.0"


def scenario(name: str) -> Scenario:
    """The scenario registered as ``name`` (``fesmj list`` shows them), e.g.
    ``scenario("leg-tracking")``."""
    from fesmj.experiment.registry import resolve

    return resolve("scenario", name)


__all__ = [
    "CalibrationError",
    "Chain",
    "ComponentError",
    "ControlStack",
    "Controller",
    "ControllerOutputError",
    "Event",
    "FesmjError",
    "JointTracker",
    "KernelController",
    "LawController",
    "ModelFileError",
    "OpenLoop",
    "ParameterError",
    "Participant",
    "Rig",
    "RunOptions",
    "Scenario",
    "Settled",
    "Simulation",
    "SimulationDivergedError",
    "Snapshot",
    "Stimulator",
    "TrialRecord",
    "TrialResult",
    "TrialSpec",
    "UnknownNameError",
    "list_participants",
    "load_participant",
    "register",
    "run_trial",
    "scenario",
    "control_law",
    "__version__",
]
