"""The 3D scene's streamed columns: every moving body's pose on one entity and every tendon's path
on another, whatever the rig (Rerun 0.41 costs about 0.1-0.25 ms per entity chunk written, on the
tricycle's 10 bodies and 6 tendons more than all its signals' rows).

Poses use Rerun's transform frames: each row of :data:`BODY_POSES` is one body at one frame time,
its ``child_frame`` the frame ``tf#/world/<body>`` that Rerun gives the entity ``world/<body>``, so
the body's geoms (``world/<body>/<geom>``) move with it; the parent is the entity's own parent
frame, ``tf#/world`` (Rerun's "Transforms & Transform Frames" concepts page).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import cast

import numpy as np
import pyarrow as pa
import rerun as rr
from rerun.chunk import Chunk

BODY_POSES = "world/body_poses"
"""The entity holding every moving body's pose: one row per frame and body."""
TENDONS = "world/tendons"
"""The entity holding every tendon's path: one line strip per tendon in each frame."""

# Rerun component descriptors and Arrow types of the streamed columns (Rerun 0.41)
SCALARS = rr.Scalars.descriptor_scalars()
_TRANSLATION, _QUATERNION = (
    rr.Transform3D.descriptor_translation(),
    rr.Transform3D.descriptor_quaternion(),
)
_CHILD_FRAME = rr.Transform3D.descriptor_child_frame()
_STRIP, _COLOR = rr.LineStrips3D.descriptor_strips(), rr.LineStrips3D.descriptor_colors()
_VEC3 = rr.components.Translation3DBatch._ARROW_DATATYPE
_QUAT = rr.components.RotationQuatBatch._ARROW_DATATYPE
_STRIPS = rr.components.LineStrip3DBatch._ARROW_DATATYPE


class Arrow:
    """A ready Arrow array as a Rerun component batch (what :class:`rerun.ComponentColumn`
    takes)."""

    def __init__(self, array: pa.Array):
        self.array = array

    def as_arrow_array(self) -> pa.Array:
        return self.array


def archetype_chunk(entity: str, *archetypes, indexes: Sequence = ()) -> Chunk:
    """One chunk of one row on ``entity`` holding every component of ``archetypes`` (what
    ``rec.log(entity, *archetypes)`` sends, built once to be re-sent with ``send_chunks``): static
    without ``indexes``, else at their one time (``[rr.TimeColumn("time", duration=[0.0])]``:
    time 0)."""
    columns = [
        batch.partition([len(batch.as_arrow_array())])
        for archetype in archetypes
        for batch in archetype.as_component_batches()
    ]
    return Chunk.from_columns(entity, indexes, columns)


class FirstRow:
    """A component column holding one component batch on the first of ``rows`` rows and nothing
    (null, not an empty batch) on the others: an entity's style sent in the chunk of its first
    values instead of a chunk of its own (what :class:`rerun.ComponentColumn` takes)."""

    def __init__(self, batch, rows: int):
        values = batch.as_arrow_array()
        self.descriptor = batch.component_descriptor()
        offsets = np.full(rows + 1, len(values), dtype=np.int32)
        offsets[0] = 0
        self.array = pa.ListArray.from_arrays(
            pa.array(offsets), values, mask=pa.array(np.arange(rows) > 0)
        )

    def component_descriptor(self):
        return self.descriptor

    def as_arrow_array(self) -> pa.Array:
        return self.array


def first_row(archetype, rows: int) -> list[rr.ComponentColumn]:
    """Every component of ``archetype`` (a ``SeriesLines``) as a :class:`FirstRow` column of
    ``rows`` rows (typed as the ``ComponentColumn`` whose two methods it has, for
    ``send_columns``)."""
    return cast(
        list[rr.ComponentColumn],
        [FirstRow(batch, rows) for batch in archetype.as_component_batches()],
    )


def fixed(values: np.ndarray, size: int, type_: pa.DataType) -> pa.Array:
    """``(n, size)`` floats as an Arrow fixed-size-list array of float32 (points, quaternions)."""
    flat = np.ascontiguousarray(values, dtype=np.float32).reshape(-1)
    return pa.FixedSizeListArray.from_arrays(pa.array(flat), type=type_)


def activation_rgba(act: np.ndarray) -> np.ndarray:
    """Tendon colour for activation ``act`` in [0, 1]: dark red at rest to bright red, RGBA
    uint32."""
    rest = 60.0 * (1.0 - act) + 40.0
    return np.column_stack([80.0 + 175.0 * act, rest, rest, np.full(len(act), 255.0)]).astype(
        np.uint32
    )


def body_frames(names: list[str]) -> pa.Array:
    """The transform frames of the bodies ``names``: ``tf#/world/<body>``."""
    return pa.array([f"tf#/world/{n}" for n in names], type=pa.string())


def pose_columns(
    times: np.ndarray, xpos: np.ndarray, xquat: np.ndarray, bodies: list[int], frames: pa.Array
) -> dict:
    """``send_columns`` arguments for the poses of ``bodies`` (indices into MuJoCo's ``xpos``
    ``(n, nbody, 3)`` and ``xquat`` (w, x, y, z) of ``n`` frames at ``times``): a row per frame and
    body, time-ordered, naming the body's frame (``frames``, one per body)."""
    n, count = len(times), len(bodies)
    unit = np.arange(n * count + 1, dtype=np.int32)
    translation = xpos[:, bodies].reshape(-1, 3)
    quaternion = xquat[:, bodies][:, :, [1, 2, 3, 0]].reshape(-1, 4)  # wxyz -> xyzw
    child = frames.take(pa.array(np.tile(np.arange(count), n)))
    return {
        "indexes": [rr.TimeColumn("time", duration=np.repeat(times, count))],
        "columns": [
            rr.ComponentColumn(_TRANSLATION, Arrow(fixed(translation, 3, _VEC3)), offsets=unit),
            rr.ComponentColumn(_QUATERNION, Arrow(fixed(quaternion, 4, _QUAT)), offsets=unit),
            rr.ComponentColumn(_CHILD_FRAME, Arrow(child), offsets=unit),
        ],
    }


def tendon_columns(
    times: np.ndarray,
    wrap: np.ndarray,
    adr: np.ndarray,
    num: np.ndarray,
    tendons: list[int],
    rgba: np.ndarray,
) -> dict:
    """``send_columns`` arguments for the paths of ``tendons`` in ``n`` frames at ``times``: per
    frame one strip per tendon, MuJoCo's wrap points ``wrap`` (``(n, nwrap, 3)``) from ``adr``,
    ``num`` of them (``(n, ntendon)``), coloured ``rgba`` (``(n, tendons, 4)`` uint32)."""
    n, count = len(times), len(tendons)
    points = wrap.reshape(n, -1, 3)
    first, lengths = adr[:, tendons], num[:, tendons]
    ends = np.zeros(n * count + 1, dtype=np.int64)
    np.cumsum(lengths.reshape(-1), out=ends[1:])
    # the wrap points of strip i are rows start_i .. start_i + length_i of the (n * nwrap) points:
    # one gather, whether the tendons' wrap counts change between frames or not
    starts = (np.arange(n)[:, None] * points.shape[1] + first).reshape(-1)
    take = np.arange(ends[-1]) + np.repeat(starts - ends[:-1], lengths.reshape(-1))
    path = points.reshape(-1, 3)[take]
    ends = ends.astype(np.int32)
    strips = pa.ListArray.from_arrays(pa.array(ends), fixed(path, 3, _VEC3), type=_STRIPS)
    rgba = rgba.reshape(-1, 4)
    packed = (rgba[:, 0] << 24) | (rgba[:, 1] << 16) | (rgba[:, 2] << 8) | rgba[:, 3]
    per_frame = np.arange(0, (n + 1) * count, count, dtype=np.int32)
    return {
        "indexes": [rr.TimeColumn("time", duration=times)],
        "columns": [
            rr.ComponentColumn(_STRIP, Arrow(strips), offsets=per_frame),
            rr.ComponentColumn(
                _COLOR, Arrow(pa.array(packed, type=pa.uint32())), offsets=per_frame
            ),
        ],
    }
