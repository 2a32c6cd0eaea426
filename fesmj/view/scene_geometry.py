"""The 3D scene's geometry as Rerun chunks: the MuJoCo model's geoms batched by body and shape,
built once per model and process and re-sent to every recording as ready chunks.

Rerun 0.41 costs about 0.1-0.25 ms per chunk written and 0.03-0.05 ms per ``log`` call, whatever
their size; a rig's 20-40 geoms as one entity each cost more than the whole 10 s of signals. So:

* the geoms of one moving body and one shape type are one entity ``world/<body>/<shape>``
  (``boxes``, ``ellipsoids``, ``capsules``, ``cylinders``), each geom an instance with its own
  centre and rotation in the body's frame (Rerun's per-instance poses of ``Boxes3D``,
  ``Capsules3D``, ...); a mesh is its own entity ``world/<body>/<geom>`` (``Mesh3D`` has no
  per-instance poses);
* every geom welded to the world is placed in the world frame (MuJoCo's ``geom_xpos`` and
  ``geom_xmat`` after ``mj_kinematics``) under :data:`FIXED`, one entity per shape type, so the
  welded bodies need no transform of their own;
* the shapes are logged at time 0 of the ``time`` timeline, not as static data: a geom whose
  colour changes during the trial (:meth:`fesmj.view.rerun_sink.RerunSink.geom_changed`) is
  re-logged later on the same timeline, which Rerun's static data would shadow ("Static data"
  concepts page of the Rerun documentation);
* :func:`scene_of` keeps the chunks of the last few models (keyed by the model's bytes,
  ``mj_saveModel``), so the next trial of the same rig sends them with one ``send_chunks`` call.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from dataclasses import dataclass

import mujoco
import numpy as np
import rerun as rr
from rerun.chunk import Chunk

from fesmj.view.rerun_scene import body_moves
from fesmj.view.scene_columns import TENDONS, archetype_chunk

FIXED = "world/fixed_geometry"
"""The entity under which every geom welded to the world is drawn, in world coordinates."""
_T = mujoco.mjtGeom
_MESH = int(_T.mjGEOM_MESH)
KINDS = {
    int(_T.mjGEOM_BOX): "boxes",
    int(_T.mjGEOM_PLANE): "boxes",
    int(_T.mjGEOM_SPHERE): "ellipsoids",
    int(_T.mjGEOM_ELLIPSOID): "ellipsoids",
    int(_T.mjGEOM_CAPSULE): "capsules",
    int(_T.mjGEOM_CYLINDER): "cylinders",
}
"""MuJoCo geom type -> the Rerun shape batch it is drawn in (a mesh: an entity of its own)."""
PLANE_HALF_SIZE = 5.0
"""m, half the side of a plane drawn for an infinite MuJoCo plane (size 0)."""
PLANE_THICKNESS = 0.001
"""m, half the thickness of the thin box drawn for a plane, below its surface."""
TENDON_RADIUS = 0.004
"""m, the thinnest a tendon is drawn (MuJoCo's ``tendon_width`` when larger)."""
_CACHED_MODELS = 8


def geom_color(m: mujoco.MjModel, g: int) -> np.ndarray | None:
    """Geom ``g``'s RGBA as uint8 (its material's when the geom keeps MuJoCo's default grey), or
    None for a geom not drawn (group above 2, as MuJoCo's viewer hides by default, or
    transparent)."""
    rgba = m.geom_rgba[g].copy()
    mat = m.geom_matid[g]
    if mat >= 0 and np.allclose(rgba, [0.5, 0.5, 0.5, 1.0]):
        rgba = m.mat_rgba[mat].copy()
    if m.geom_group[g] > 2 or rgba[3] <= 0.0:
        return None
    return (np.clip(rgba, 0, 1) * 255).astype(np.uint8)


def geom_entity(m: mujoco.MjModel, g: int, moving: frozenset[int]) -> str | None:
    """The entity geom ``g`` is drawn in (its body's or :data:`FIXED`, then its shape batch or its
    own name for a mesh), or None for a type Rerun does not draw here (height fields, SDFs)."""
    kind, b = int(m.geom_type[g]), int(m.geom_bodyid[g])
    if kind not in KINDS and kind != _MESH:
        return None
    parent = f"world/{m.body(b).name}" if b in moving else FIXED
    if kind == _MESH:
        return f"{parent}/{m.geom(g).name or f'geom_{g}'}"
    return f"{parent}/{KINDS[kind]}"


def geom_batches(m: mujoco.MjModel, moving: frozenset[int]) -> dict[str, list[int]]:
    """Entity -> the geoms drawn in it (:func:`geom_entity`), in model order."""
    batches: dict[str, list[int]] = {}
    for g in range(m.ngeom):
        entity = geom_entity(m, g, moving)
        if entity is not None:
            batches.setdefault(entity, []).append(g)
    return batches


def _poses(
    m: mujoco.MjModel, data: mujoco.MjData, geoms: list[int], moving: frozenset[int]
) -> tuple[np.ndarray, np.ndarray]:
    """Positions ``(k, 3)`` and quaternions ``(k, 4)`` (w, x, y, z) of ``geoms``: in their body's
    frame for a moving body, else in the world frame (``data`` after ``mj_kinematics``)."""
    pos, quat = np.empty((len(geoms), 3)), np.empty((len(geoms), 4))
    for i, g in enumerate(geoms):
        if int(m.geom_bodyid[g]) in moving:
            pos[i], quat[i] = m.geom_pos[g], m.geom_quat[g]
        else:
            pos[i] = data.geom_xpos[g]
            mujoco.mju_mat2Quat(quat[i], data.geom_xmat[g])
    return pos, quat


def _along_z(quat: np.ndarray, dz: np.ndarray) -> np.ndarray:
    """The vectors ``(0, 0, dz)`` of each geom's frame rotated by its quaternion (w, x, y, z)."""
    out = np.empty((len(quat), 3))
    for i in range(len(quat)):
        mujoco.mju_rotVecQuat(out[i], np.array([0.0, 0.0, dz[i]]), quat[i])
    return out


def batch_archetypes(
    m: mujoco.MjModel, data: mujoco.MjData, geoms: list[int], moving: frozenset[int]
) -> list:
    """The Rerun archetypes drawing the visible ``geoms`` of one entity (:func:`geom_batches`,
    all one shape type) as they are in ``m`` now; ``[rr.Clear]`` when none is visible."""
    colors = {g: c for g in geoms if (c := geom_color(m, g)) is not None}
    shown = [g for g in geoms if g in colors]
    if not shown:
        return [rr.Clear(recursive=False)]
    pos, quat = _poses(m, data, shown, moving)
    xyzw, color = quat[:, [1, 2, 3, 0]], np.array([colors[g] for g in shown])
    size, kind = m.geom_size[shown], int(m.geom_type[shown[0]])
    if kind == _MESH:
        g = shown[0]
        mid = m.geom_dataid[g]
        va, vn = m.mesh_vertadr[mid], m.mesh_vertnum[mid]
        fa, fn = m.mesh_faceadr[mid], m.mesh_facenum[mid]
        return [
            rr.Transform3D(translation=pos[0], quaternion=rr.Quaternion(xyzw=xyzw[0])),
            rr.Mesh3D(
                vertex_positions=m.mesh_vert[va : va + vn],
                triangle_indices=m.mesh_face[fa : fa + fn],
                albedo_factor=color[0],
            ),
        ]
    if KINDS[kind] == "boxes":
        plane = m.geom_type[shown] == int(_T.mjGEOM_PLANE)
        half = size.copy()
        for axis in (0, 1):
            half[plane, axis] = np.where(size[plane, axis] > 0, size[plane, axis], PLANE_HALF_SIZE)
        half[plane, 2] = PLANE_THICKNESS
        centers = pos + _along_z(quat, np.where(plane, -PLANE_THICKNESS, 0.0))
        return [
            rr.Boxes3D(
                half_sizes=half, centers=centers, quaternions=xyzw, colors=color, fill_mode="solid"
            )
        ]
    if KINDS[kind] == "ellipsoids":
        sphere = m.geom_type[shown] == int(_T.mjGEOM_SPHERE)
        half = np.where(sphere[:, None], size[:, :1], size)
        return [
            rr.Ellipsoids3D(
                half_sizes=half, centers=pos, quaternions=xyzw, colors=color, fill_mode="solid"
            )
        ]
    if KINDS[kind] == "capsules":  # Rerun's capsule runs from its origin along +z
        return [
            rr.Capsules3D(
                lengths=2 * size[:, 1],
                radii=size[:, 0],
                translations=pos - _along_z(quat, size[:, 1]),
                quaternions=xyzw,
                colors=color,
            )
        ]
    return [  # cylinders, centred on their origin like MuJoCo's
        rr.Cylinders3D(
            lengths=2 * size[:, 1],
            radii=size[:, 0],
            centers=pos,
            quaternions=xyzw,
            colors=color,
            fill_mode="solid",
        )
    ]


def model_key(m: mujoco.MjModel) -> bytes:
    """A digest of everything in ``m`` (its ``mj_saveModel`` bytes): models that draw the same."""
    buffer = np.empty(mujoco.mj_sizeModel(m), dtype=np.uint8)
    mujoco.mj_saveModel(m, None, buffer)
    return hashlib.blake2b(buffer.tobytes(), digest_size=16).digest()


@dataclass(frozen=True)
class Scene:
    """What a recording of a model draws, all derived from the model alone (``key``,
    :func:`model_key`): the moving bodies
    (a joint on their path to the world), the geom batches (:func:`geom_batches`), the tendons
    drawn (more than one wrap point) with the names of the actuators pulling on each, and the
    ready chunks of the scene at its start (:func:`scene_of`)."""

    key: bytes
    moving: frozenset[int]
    batches: dict[str, list[int]]
    tendons: list[int]
    pullers: dict[int, list[str]]
    chunks: list[Chunk]


_cache: OrderedDict[bytes, Scene] = OrderedDict()


def scene_of(m: mujoco.MjModel) -> Scene:
    """The :class:`Scene` of ``m``, its chunks: z up, every visible geom (:func:`geom_batches`, at
    time 0) and the tendons' static radii; built once per model (:func:`model_key`) and kept for
    the next recordings of the last few models."""
    key = model_key(m)
    if key in _cache:
        _cache.move_to_end(key)
        return _cache[key]
    moving = frozenset(b for b in range(1, m.nbody) if body_moves(m, b))
    tendons = [t for t in range(m.ntendon) if m.tendon_num[t] > 1]
    pullers = {
        t: [
            m.actuator(a).name
            for a in range(m.nu)
            if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_TENDON and m.actuator_trnid[a, 0] == t
        ]
        for t in tendons
    }
    data = mujoco.MjData(m)
    mujoco.mj_kinematics(m, data)
    chunks = [archetype_chunk("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP)]
    at_zero = [rr.TimeColumn("time", duration=[0.0])]
    batches = geom_batches(m, moving)
    for entity, geoms in batches.items():
        parts = batch_archetypes(m, data, geoms, moving)
        if not isinstance(parts[0], rr.Clear):  # nothing to clear in a new recording
            chunks.append(archetype_chunk(entity, *parts, indexes=at_zero))
    if tendons:
        radii = [max(float(m.tendon_width[t]), TENDON_RADIUS) for t in tendons]
        chunks.append(archetype_chunk(TENDONS, rr.LineStrips3D.from_fields(radii=radii)))
    _cache[key] = Scene(key, moving, batches, tendons, pullers, chunks)
    while len(_cache) > _CACHED_MODELS:
        _cache.popitem(last=False)
    return _cache[key]
