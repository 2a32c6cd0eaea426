"""The static side of the Rerun view: the MuJoCo model's geometry as Rerun shapes, which bodies
move, the camera framing the model and the blueprint (the 3D rig beside the signals' plots).
:class:`~fesmj.view.rerun_sink.RerunSink` logs these once per trial and then streams the signals
and poses."""

from __future__ import annotations

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from fesmj.view.plot_extents import error_range
from fesmj.view.plot_groups import GROUPS, TITLES, legend_label


def blueprint(
    m: mujoco.MjModel | None,
    title: str,
    groups: dict[str, list[int]],
    group_units: dict[str, str],
    extents: dict[str, tuple[float, float]] | None = None,
    corners: dict[str, str] | None = None,
    names: list[str] | None = None,
    levels: dict[str, int] | None = None,
) -> rrb.Blueprint:
    """The 3D rig on the left, framed on the model (none for ``m`` None: a record's signals
    alone); on the right the tracking plot (q_d and the measured angles, deg) large, the error
    below it, every other group in one tab bar. ``extents`` (group -> lowest and highest value
    shown) gives every error plot a y range with readable labels that includes zero
    (:func:`~fesmj.view.plot_extents.error_range`); ``corners`` (group -> a ``Corner2D`` name)
    places legends, by default the tracking plot's at the bottom right and the others' at the top
    right. A plot of one series has no legend: its title names it (the series' legend label from
    ``names``, the columns, when it is not just the plot's name: ``tracking: load_cell (N m)``);
    ``levels`` (group -> how many level lines it draws beside its series,
    :func:`~fesmj.view.plot_groups.level_counts`) count as series of their plot."""
    order = [g for g in GROUPS if g in groups] + [g for g in groups if g not in GROUPS]
    extents, corners, levels = extents or {}, corners or {}, levels or {}

    def plot(g: str) -> rrb.TimeSeriesView:
        unit = group_units.get(g)
        name = TITLES.get(g, g.replace("_", " "))
        alone = len(groups[g]) + levels.get(g, 0) == 1
        if alone and names is not None:
            label = legend_label(names[groups[g][0]])
            if label.rsplit("/", 1)[-1] != g:
                name = f"{name}: {label}"
        axis = (
            rrb.ScalarAxis(range=error_range(*extents[g]), zoom_lock=False)
            if "error" in g and g in extents
            else None
        )
        corner = corners.get(g, "RightBottom" if g == "tracking" else "RightTop")
        legend = (
            rrb.PlotLegend(visible=False)
            if alone
            else rrb.PlotLegend(corner=rrb.components.Corner2D[corner])
        )
        return rrb.TimeSeriesView(
            name=f"{name}{f' ({unit})' if unit else ''}",
            origin=f"signals/{g}",
            plot_legend=legend,
            axis_y=axis,
        )

    top = [plot(g) for g in ("tracking", "error") if g in groups]
    rest = [plot(g) for g in order if g not in ("tracking", "error")]
    right = top + ([rrb.Tabs(*rest)] if rest else [])
    shares = {1: [1], 2: [3, 2], 3: [3, 2, 3]}.get(len(right), [1] * len(right))
    plots = rrb.Vertical(*right, row_shares=shares)
    if m is None:
        return rrb.Blueprint(plots, collapse_panels=True)
    scene = rrb.Spatial3DView(
        name=title,
        origin="world",
        eye_controls=eye(m),
        line_grid=rrb.LineGrid3D(visible=False),
    )
    return rrb.Blueprint(
        rrb.Horizontal(scene, plots, column_shares=[1, 1]),
        collapse_panels=True,
    )


def eye(m: mujoco.MjModel) -> rrb.EyeControls3D:
    """A camera on the model's centre from the front-left and a little above, at a distance that
    fits its extent (MuJoCo's ``stat.center`` and ``stat.extent``), z up."""
    center, extent = np.asarray(m.stat.center, dtype=float), float(m.stat.extent)
    direction = np.array([1.0, -1.6, 0.7])
    return rrb.EyeControls3D(
        position=center + 1.6 * extent * direction / np.linalg.norm(direction),
        look_target=center,
        eye_up=[0.0, 0.0, 1.0],
    )


def body_moves(m: mujoco.MjModel, b: int) -> bool:
    """Whether body ``b`` has a joint on its path to the world (is not welded to it)."""
    while b > 0:
        if m.body_jntnum[b] > 0 or m.body_mocapid[b] >= 0:
            return True
        b = m.body_parentid[b]
    return False


def transform(pos, quat_wxyz) -> rr.Transform3D:
    """A Rerun transform from a MuJoCo position and quaternion (MuJoCo's w, x, y, z order)."""
    w, x, y, z = quat_wxyz
    return rr.Transform3D(
        translation=np.asarray(pos, dtype=float), quaternion=rr.Quaternion(xyzw=[x, y, z, w])
    )
