"""Which record columns are plotted together, and in which unit: shared by the Rerun view
(:mod:`fesmj.view.rerun_sink`) and the figures (:mod:`fesmj.view.figures`)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import rerun as rr

from fesmj.errors import ParameterError
from fesmj.view.scene_columns import first_row

#: Plot groups: each is one Rerun entity ``signals/<group>`` whose series are record columns.
#: ``tracking`` (each joint tracker's q_d beside the angle it follows, or what a controller puts
#: there, e.g. the tricycle's cadences) and ``error`` come first and larger in the view and the
#: figures; the others share a tab bar.
GROUPS = (
    "tracking",
    "error",
    "stimulation",
    "gates",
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

#: Plot titles where the group's name alone does not say what is plotted.
TITLES = {"gates": "stimulation gates and inputs"}

#: Series colours, none repeated within a plot of up to 20 series: matplotlib's "tab10" then the
#: light halves of "tab20" (Vega / Tableau category palettes), as RGB.
PALETTE = (
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
    (174, 199, 232),
    (255, 187, 120),
    (152, 223, 138),
    (255, 152, 150),
    (197, 176, 213),
    (196, 156, 148),
    (247, 182, 210),
    (199, 199, 199),
    (219, 219, 141),
    (158, 218, 229),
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


def signal_groups(
    names: Sequence[str], controller_groups: dict[str, str], units: dict[str, str]
) -> tuple[dict[str, list[int]], dict[str, str], np.ndarray]:
    """The plot groups of record columns ``names`` (group -> column indices, in record order),
    each group's display unit ("" when its members differ) and every column's display factor.
    Two rules beyond :func:`signal_group`: in ``stimulation`` only the stimulator's commands and
    delivered values (``stim/``, in mA or us) stay, the 0-1 gates, windows and normalised inputs a
    pattern or a controller puts there go to ``gates``; a record without a ``tracking`` plot (an
    isometric trial: nothing follows a trajectory) shows its torque sensors there, the outcome it
    is about."""
    groups: dict[str, list[int]] = {}
    for i, col in enumerate(names):
        g = signal_group(col, controller_groups, units.get(col, ""))
        if g == "stimulation" and not col.startswith("stim/"):
            g = "gates"
        if g:
            groups.setdefault(g, []).append(i)
    if "tracking" not in groups:
        torques = [
            i
            for i in groups.get("sensors", [])
            if names[i].startswith("sensor/") and units.get(names[i]) == "N m"
        ]
        if torques:
            groups = {"tracking": torques, **groups}
            groups["sensors"] = [i for i in groups["sensors"] if i not in torques]
            if not groups["sensors"]:
                del groups["sensors"]
    group_units: dict[str, str] = {}
    for g, cols in groups.items():
        shown = {display_unit(units.get(names[i], ""))[0] for i in cols}
        group_units[g] = shown.pop() if len(shown) == 1 else ""
    scale = np.array([display_unit(units.get(c, ""))[1] for c in names])
    return groups, group_units, scale


def legend_label(column: str) -> str:
    """A legend label: the column without its kind (``controller/rise/q_d`` -> ``rise/q_d``)."""
    return column.split("/", 1)[1] if "/" in column else column


def series_style(columns: Sequence[str], envelope: bool) -> rr.SeriesLines:
    """The lines of one plot: legend labels and a colour of :data:`PALETTE` each. An ``envelope``
    of min/max rows (:mod:`fesmj.view.envelope`) is drawn with Rerun's aggregation off: its points
    are the extremes already, and the viewer's default when several points share a pixel
    (averaging them) would wash out the spikes the envelope keeps."""
    colors = [PALETTE[k % len(PALETTE)] for k in range(len(columns))]
    return rr.SeriesLines(
        names=[legend_label(c) for c in columns],
        colors=colors,
        aggregation_policy="Off" if envelope else None,
    )


LEVEL_COLOR = (90, 90, 90)  #: the grey of a level's line in the Rerun view


def levels_of(
    tags: Mapping[str, Any], metrics: Mapping[str, float] | None = None
) -> list[tuple[str, float, str]]:
    """The levels a trial's signals are judged against, as ``(column, value in the column's unit,
    label)``, from its ``tags["levels"]``: ``{label: [column, value]}`` for a level known before
    the trial (a desired torque), or ``{label: [column, metric, factor]}`` for one it measured
    (``factor`` times the metric: 80 % of the first contraction's torque), given its ``metrics``.
    A measured level without its metric (none given, missing, not finite) is left out; an entry
    of another shape is a :class:`~fesmj.errors.ParameterError`."""
    levels = []
    for label, entry in (tags.get("levels") or {}).items():
        if not _level_entry(entry):
            raise ParameterError(
                f'tags["levels"]["{label}"]',
                entry,
                "[column, value] or [column, metric, factor] (a column and a metric by name, "
                "a value and a factor as numbers)",
            )
        column, *rest = entry
        if len(rest) == 2:
            measured = (metrics or {}).get(rest[0])
            value = None if measured is None else float(rest[1]) * float(measured)
        else:
            value = float(rest[0])
        if value is not None and math.isfinite(value):
            levels.append((str(column), value, str(label)))
    return levels


def _level_entry(entry: Any) -> bool:
    number = (int, float)
    if not isinstance(entry, (list, tuple)) or not entry or not isinstance(entry[0], str):
        return False
    if len(entry) == 2:
        return isinstance(entry[1], number) and not isinstance(entry[1], bool)
    return (
        len(entry) == 3
        and isinstance(entry[1], str)
        and isinstance(entry[2], number)
        and not isinstance(entry[2], bool)
    )


def level_entities(
    levels: Sequence[tuple[str, float, str]],
    names: Sequence[str],
    groups: Mapping[str, Sequence[int]],
    scale: np.ndarray,
) -> list[tuple[str, float, str]]:
    """Where the Rerun view draws ``levels`` (:func:`levels_of`): ``(entity, value in display
    units, label)``, the entity ``signals/<group>/level_<k>`` under the plot of the level's column
    (a level of a column no plot shows is left out)."""
    group_of = {names[i]: g for g, cols in groups.items() for i in cols}
    out = []
    for k, (column, value, label) in enumerate(levels):
        if column in group_of:
            scaled = value * float(scale[list(names).index(column)])
            out.append((f"signals/{group_of[column]}/level_{k}", scaled, label))
    return out


def log_levels(rec: rr.RecordingStream, entities, t0: float, t1: float) -> None:
    """Each level of ``entities`` (:func:`level_entities`) as a grey line from ``t0`` to ``t1``
    (s) on the timeline ``time``, named in its plot's legend."""
    for entity, value, label in entities:
        style = rr.SeriesLines(names=[label], colors=[LEVEL_COLOR], widths=[1.0])
        rec.send_columns(  # the line's style on its first row: one chunk per level
            entity,
            indexes=[rr.TimeColumn("time", duration=[t0, t1])],
            columns=[*rr.Scalars.columns(scalars=[value, value]), *first_row(style, 2)],
        )


def level_counts(entities) -> dict[str, int]:
    """How many levels each plot group draws (group -> count), for its legend."""
    counts: dict[str, int] = {}
    for entity, _value, _label in entities:
        group = entity.split("/")[1]
        counts[group] = counts.get(group, 0) + 1
    return counts
