"""Which record columns are plotted together, and in which unit: shared by the Rerun view
(:mod:`fesmj.view.rerun_sink`) and the figures (:mod:`fesmj.view.figures`)."""

from __future__ import annotations

import math

#: Plot groups: each is one Rerun entity ``signals/<group>`` whose series are record columns.
#: ``tracking`` (each joint tracker's q_d beside the angle it follows, or what a controller puts
#: there, e.g. the tricycle's cadences) and ``error`` come first and larger in the view and the
#: figures; the others share a tab bar.
GROUPS = (
    "tracking",
    "error",
    "stimulation",
    "activation",
    "fatigue",
    "force",
    "velocity",
    "control",
    "motor",
    "contraction",
    "angle",
    "torque",
    "sensors",
)

#: How SI units are shown: angles in degrees (the records stay in rad).
DISPLAY = {"rad": ("deg", 180.0 / math.pi), "rad/s": ("deg/s", 180.0 / math.pi)}


def signal_group(
    column: str, controller_groups: dict[str, str] | None = None, unit: str = ""
) -> str:
    """The plot group (entity ``signals/<group>``) of a record column of SI ``unit``; "" for
    ``time``. ``controller_groups`` (:meth:`fesmj.parts.controller.ControlStack.plot_groups`, kept
    in a record's ``meta["plot_groups"]``) overrides: a controller's signals in the plot it names
    (an estimate next to the true muscle state it estimates), the angle a joint tracker follows
    beside its q_d."""
    if column == "time":
        return ""
    group = (controller_groups or {}).get(column)
    if group:
        return group
    if column.startswith("sensor/"):
        return "angle" if unit == "rad" else ("velocity" if unit == "rad/s" else "sensors")
    if column.startswith("stim/"):
        return "stimulation"
    if column.startswith("motor/"):
        return "motor"
    if column.startswith("muscle/"):
        signal = column.rsplit("/", 1)[1]
        return {
            "force": "force",
            "fatigue": "fatigue",
            "recruitment": "activation",
            "activation": "activation",
        }.get(signal, "contraction")
    if column.startswith("controller/"):
        if column.endswith("/q_d"):
            return "tracking"
        return "error" if column.endswith("/error") and unit == "rad" else "control"
    if column.startswith(
        "pattern/"
    ):  # e.g. the crank angle the windows are read at, beside the gates
        return "angle" if unit == "rad" else "stimulation"
    if column.endswith("_torque"):
        return "torque"
    return "velocity" if column.endswith("velocity") else "angle"


def display_unit(unit: str) -> tuple[str, float]:
    """(unit shown, factor from the SI value) for a column of SI ``unit``."""
    return DISPLAY.get(unit, (unit, 1.0))
