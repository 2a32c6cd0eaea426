"""The static side of the Rerun view: the MuJoCo model's geometry as Rerun shapes, which bodies
move, the camera framing the model and the blueprint (the 3D rig beside the signals' plots).
:class:`~fesmj.view.rerun_sink.RerunSink` logs these once per trial and then streams the signals
and poses."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from fesmj.view.plot_groups import GROUPS, TITLES


def blueprint(
    m: mujoco.MjModel | None,
    title: str,
    groups: dict[str, list[int]],
    group_units: dict[str, str],
    extents: dict[str, tuple[float, float]] | None = None,
) -> rrb.Blueprint:
    """The 3D rig on the left, framed on the model (none for ``m`` None: a record's signals
    alone); on the right the tracking plot (q_d and the measured angles, deg) large, the error
    below it, every other group in one tab bar. ``extents`` (group -> lowest and highest value
    shown) gives every error plot a y range that includes zero (:func:`error_range`)."""
    order = [g for g in GROUPS if g in groups] + [g for g in groups if g not in GROUPS]
    extents = extents or {}

    def plot(g: str) -> rrb.TimeSeriesView:
        unit = group_units.get(g)
        name = TITLES.get(g, g.replace("_", " "))
        axis = (
            rrb.ScalarAxis(range=error_range(*extents[g]), zoom_lock=False)
            if "error" in g and g in extents
            else None
        )
        return rrb.TimeSeriesView(
            name=f"{name}{f' ({unit})' if unit else ''}",
            origin=f"signals/{g}",  # legends where the traces rarely are
            plot_legend=rrb.PlotLegend(corner="RightBottom" if g == "tracking" else "RightTop"),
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


def error_range(low: float, high: float) -> tuple[float, float]:
    """A y range for an error plot whose values lie in ``[low, high]``: zero (the target) included,
    each end rounded outwards to a round multiple (1, 1.5, 2, 2.5, 3, 4, 5, 6, 8 or 10) of the
    larger end's power of ten, so the axis carries several tick labels whatever the error's size
    (an error of -8..3 deg gets -10..4, a flat 0.3 deg error 0..0.4, 0..115 deg 0..150)."""
    top = max(abs(low), abs(high), 0.0)
    if not math.isfinite(top) or top <= 0.0:
        return (-1.0, 1.0)
    decade = 10.0 ** math.floor(math.log10(top))

    def outwards(x: float) -> float:
        if x <= 0.0:
            return 0.0
        return next(
            k * decade
            for k in (0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0)
            if k * decade >= x * 1.05
        )

    return (-outwards(-low), outwards(high))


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
    rec.log(path, transform(m.geom_pos[g], m.geom_quat[g]), static=True)
    shape = geom_shape(m, g, (np.clip(rgba, 0, 1) * 255).astype(np.uint8))
    if shape is not None:
        rec.log(path, shape, static=static)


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
