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


def log_geom(
    rec: rr.RecordingStream,
    m: mujoco.MjModel,
    g: int,
    static: bool = False,
    time: float | None = None,
) -> None:
    """Log geom ``g`` of ``m`` under its body (a hidden or transparent geom is cleared), at ``time``
    if given."""
    body = m.body(int(m.geom_bodyid[g])).name if m.geom_bodyid[g] else "world_body"
    path = f"world/{body}/{m.geom(g).name or f'geom_{g}'}"
    if time is not None:
        rec.set_time("time", duration=time)
    rgba = m.geom_rgba[g].copy()
    mat = m.geom_matid[g]
    if mat >= 0 and np.allclose(rgba, [0.5, 0.5, 0.5, 1.0]):
        rgba = m.mat_rgba[mat].copy()
    if m.geom_group[g] > 2 or rgba[3] <= 0.0:
        rec.log(path, rr.Clear(recursive=False), static=static)
        return
    place = transform(m.geom_pos[g], m.geom_quat[g])
    shape = geom_shape(m, g, (np.clip(rgba, 0, 1) * 255).astype(np.uint8))
    if static:  # one log call, one chunk (Rerun's cost is per chunk)
        rec.log(path, place, *([shape] if shape is not None else []), static=True)
        return
    rec.log(path, place, static=True)
    if shape is not None:
        rec.log(path, shape)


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


def geom_shape(m: mujoco.MjModel, g: int, color: np.ndarray):
    """Geom ``g`` as a Rerun shape of colour ``color`` in its own frame, or None for a type not
    drawn."""
    t, size = m.geom_type[g], m.geom_size[g]
    T = mujoco.mjtGeom
    if t == T.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size], colors=[color], fill_mode="solid")
    if t == T.mjGEOM_PLANE:
        hx = size[0] if size[0] > 0 else 5.0
        hy = size[1] if size[1] > 0 else 5.0
        return rr.Boxes3D(
            half_sizes=[[hx, hy, 0.001]],
            centers=[[0, 0, -0.001]],
            colors=[color],
            fill_mode="solid",
        )
    if t == T.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], colors=[color], fill_mode="solid")
    if t == T.mjGEOM_ELLIPSOID:
        return rr.Ellipsoids3D(half_sizes=[size], colors=[color], fill_mode="solid")
    if t == T.mjGEOM_CAPSULE:
        return rr.Capsules3D(
            lengths=[2 * size[1]], radii=[size[0]], translations=[[0, 0, -size[1]]], colors=[color]
        )
    if t == T.mjGEOM_CYLINDER:
        return rr.Cylinders3D(
            lengths=[2 * size[1]], radii=[size[0]], colors=[color], fill_mode="solid"
        )
    if t == T.mjGEOM_MESH:
        mid = m.geom_dataid[g]
        va, vn = m.mesh_vertadr[mid], m.mesh_vertnum[mid]
        fa, fn = m.mesh_faceadr[mid], m.mesh_facenum[mid]
        return rr.Mesh3D(
            vertex_positions=m.mesh_vert[va : va + vn],
            triangle_indices=m.mesh_face[fa : fa + fn],
            albedo_factor=color,
        )
    return None
