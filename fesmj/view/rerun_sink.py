"""Rerun streaming: the 3D scene and every recorded signal, sent as columns.

A :class:`RerunSink` attached to a :class:`~fesmj.engine.simulation.Simulation` sends the model's
scene as ready chunks, built once per model and process (:mod:`fesmj.view.scene_geometry`: the
geoms batched per body and shape), buffers the recorded blocks and every ``send_every`` rows sends
the signals and the 3D scene in large chunks:

* the signals of one plot group as one multi-series entity ``signals/<group>`` (one
  ``send_columns`` call per group), as their min/max envelope at ``signal_rate`` buckets per
  simulated second (:mod:`fesmj.view.envelope`: by default 50 Hz, two rows per 20 ms bucket, every
  extreme kept) or, with ``signal_rate=0``, every physics step; each plot's series style on the
  first row of its first chunk;
* the 3D scene at ``pose_rate`` (60 Hz by default, a viewer's frame rate): one call for all the
  moving bodies' poses and one for all the tendons, for all the frames of the batch
  (:mod:`fesmj.view.scene_columns`). Poses are computed by the sink from the recorded joint
  positions (the model's whole ``qpos``) with MuJoCo's ``mj_kinematics`` and ``mj_tendon`` on its
  own ``MjData``, so the step loop does no extra work for the viewer.

The layout (blueprint) goes to a live viewer at the start; a saved file gets it when it closes,
built from what was sent (:class:`fesmj.view.plot_extents.PlotExtents`: the error plots' y ranges,
the legends' corners), the one blueprint in the file, which the viewer applies; sent as the rig's
first layout's ready parts (:mod:`fesmj.view.ready_blueprint`). A saved file's sink opens in a
thread of its own while the trial starts.

Cost, measured with Rerun 0.41 on the project's 2-core machine: about 0.1-0.25 ms per chunk
written (one per entity and send, the file's manifest included) and 0.03-0.3 ms per ``log``
call, whatever their size (so the sink logs almost nothing: it sends ready chunks and columns);
per row of an entity about 25 ns in the calling thread and 35 ns in Rerun's encoder threads,
plus about 12 ns per float (the ``.rrd`` file is LZ4-compressed). At full rate every plot group
costs a row per physics step (the tricycle's 132 signals in 16 groups about
2.5 us per step, as much as its physics); the envelope sends a tenth of the rows. The full-rate
truth is the trial's ``record.parquet``; ``fesmj view RECORD_FOLDER`` (:mod:`fesmj.view.command`)
makes a full-rate ``.rrd`` of it.
"""

from __future__ import annotations

import functools
import logging
import math
import sys
import threading
from collections.abc import Sequence
from pathlib import Path
from time import monotonic

import mujoco
import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb

from fesmj.engine.output_files import create_new, publish, remove, unique_name
from fesmj.errors import ParameterError
from fesmj.view.envelope import SIGNAL_RATE, bucket_rows, envelope
from fesmj.view.kinematics import frames
from fesmj.view.plot_extents import PlotExtents, error_range
from fesmj.view.plot_groups import (
    level_counts,
    level_entities,
    log_levels,
    series_style,
    signal_groups,
)
from fesmj.view.ready_blueprint import ready_blueprint
from fesmj.view.rerun_scene import blueprint
from fesmj.view.scene_columns import (
    BODY_POSES,
    SCALARS,
    TENDONS,
    Arrow,
    activation_rgba,
    body_frames,
    first_row,
    pose_columns,
    tendon_columns,
)
from fesmj.view.scene_geometry import batch_archetypes, geom_entity, scene_of
from fesmj.view.viewer import (
    FLUSH_TIMEOUT,
    display_problem,
    native_viewer,
    rerun_executable,
    web_viewer,
)

log = logging.getLogger("fesmj")

MODES = ("spawn", "save", "web")
LIVE_INTERVAL = 0.2
"""s of wall time at most between sends to a live viewer (``spawn``, ``web``)."""
SEND_FLOATS = 2_000_000
"""Recorded values buffered per send by default (16 MB of float64): a 10 s trial of any rig is one
send."""
MIN_SEND = 5000
"""Rows per send at least, by default."""


@functools.lru_cache(maxsize=256)
def kept_style(columns: tuple[str, ...], envelope: bool) -> rr.SeriesLines:
    """:func:`fesmj.view.plot_groups.series_style`, kept for the next trials with the same
    columns (building it costs about 0.1 ms per plot)."""
    return series_style(columns, envelope)


class RerunSink:
    """Stream a simulation to Rerun.

    ``mode``: ``"spawn"`` a viewer (needs a usable display), ``"save"`` an ``.rrd`` file at
    ``path``, or ``"web"`` serve the web viewer (:class:`fesmj.view.viewer.WebViewer`, on ``bind``).
    ``fallback``: an ``.rrd`` path to save to instead when a viewer cannot open (no usable display,
    a server that does not start), saying why. ``pose_rate`` (Hz) is how often the 3D scene is
    updated; ``signal_rate`` (Hz) the envelope buckets of the plotted signals per simulated second
    (0: every physics step, full rate); ``title`` names the 3D view. ``send_every``: rows
    buffered per send, by default as many as hold :data:`SEND_FLOATS` values (every send costs
    Rerun a fixed encoding effort per entity, so fewer, larger sends cost less); a live viewer
    also gets a send every :data:`LIVE_INTERVAL`. ``levels``: ``(column, value in the column's
    unit, label)`` lines drawn in the plot of their column from the trial's start to its end (a
    desired torque; :func:`fesmj.view.plot_groups.levels_of`).
    """

    def __init__(
        self,
        mode: str,
        path: str | Path | None = None,
        *,
        app_id: str = "fesmj",
        pose_rate: float = 60.0,
        signal_rate: float = SIGNAL_RATE,
        title: str = "rig",
        recording_id: str | None = None,
        send_every: int | None = None,
        fallback: str | Path | None = None,
        bind: str = "127.0.0.1",
        levels: Sequence[tuple[str, float, str]] = (),
    ):
        if mode not in MODES:
            raise ParameterError("rerun mode", mode, " | ".join(MODES))
        if mode == "save" and not path:
            raise ParameterError("rerun path", path, "a file path ending in .rrd for mode 'save'")
        self.mode, self.path = mode, Path(path) if path else None
        self.fallback, self.bind = (Path(fallback) if fallback else None), bind
        self.app_id, self.pose_rate, self.title, self.recording_id = (
            app_id,
            pose_rate,
            title,
            recording_id,
        )
        self.url: str | None = None
        self.levels = list(levels)
        for level in self.levels:
            if not (
                isinstance(level, (list, tuple))
                and len(level) == 3
                and isinstance(level[0], str)
                and isinstance(level[1], (int, float))
                and not isinstance(level[1], bool)
                and math.isfinite(level[1])
                and isinstance(level[2], str)
            ):
                raise ParameterError(
                    "rerun levels", level, "(column, finite value in its unit, label) triples"
                )
        self._writing: Path | None = None  # the .rrd being written, renamed to path on release
        if send_every is not None and (
            isinstance(send_every, bool) or not isinstance(send_every, int) or send_every < 1
        ):
            raise ParameterError("rerun send_every", send_every, "a whole number of rows >= 1")
        for name, rate, allowed in (
            ("rerun pose_rate", pose_rate, "a rate in Hz > 0"),
            ("rerun signal_rate", signal_rate, "a rate in Hz >= 0 (0: every physics step)"),
        ):
            if (
                isinstance(rate, bool)
                or not isinstance(rate, int | float)
                or not rate >= (1e-9 if name.endswith("pose_rate") else 0.0)
                or rate == float("inf")
            ):
                raise ParameterError(name, rate, allowed)
        self.send_every, self.signal_rate = send_every, float(signal_rate)

    # ------------------------------------------------------------ set-up
    def start(self, sim) -> None:
        self.rec = rr.RecordingStream(self.app_id, recording_id=self.recording_id)
        self.model = sim.model
        self.scratch = mujoco.MjData(sim.model)
        self.names = sim.recorder.names
        self.qpos_columns = [self.names.index(f"joint/{n}") for n in sim.rig.qpos_names]
        self.pose_every = max(1, round(1.0 / (self.pose_rate * sim.timestep)))
        self.bucket = bucket_rows(self.signal_rate, sim.timestep)  # rows per envelope bucket
        rows = self.send_every or max(MIN_SEND, SEND_FLOATS // len(self.names))  # per trial
        self._send_rows = max(rows, self.bucket)
        self._rows_seen, self._pending_rows, self._last_send = 0, 0, monotonic()
        self._pending: list[np.ndarray] = []
        units = sim.column_units()
        self.groups, self.group_units, self.scale = signal_groups(
            self.names, sim.stack.plot_groups(), units
        )
        self.extents = PlotExtents()
        self._levels = level_entities(self.levels, self.names, self.groups, self.scale)
        self._last_time = 0.0
        # a saved file gets its layout when it closes, from what was drawn (the error plots' y
        # ranges, the legends' corners; Rerun applies a blueprint sent last); a viewer at once
        self._layout_at_close = self.mode == "save"
        self._log_scene(sim)
        self._open(None if self._layout_at_close else self.layout())
        if self._opening is None:  # a viewer: the scene now (a file gets it from its thread)
            self.rec.send_chunks(self.scene.chunks)
        self._group_columns = {g: np.array(cols) for g, cols in self.groups.items()}

    def layout(self) -> rrb.Blueprint:
        """The blueprint (:func:`fesmj.view.rerun_scene.blueprint`) with what was sent so far:
        every error plot's y range from its values, every legend in the corner its curves cross
        least (:class:`fesmj.view.plot_extents.PlotExtents`)."""
        extents = {
            g: e for g in self.groups if "error" in g and (e := self.extents.extent(g)) is not None
        }
        corners = {
            g: self.extents.corner(
                g,
                error_range(*extents[g]) if g in extents else None,
                "RightBottom" if g == "tracking" else "RightTop",
            )
            for g in self.groups
        }
        return blueprint(
            self.model,
            self.title,
            self.groups,
            self.group_units,
            extents,
            corners,
            self.names,
            level_counts(self._levels),
        )

    def _open(self, layout: rrb.Blueprint | None) -> None:
        """Connect the stream to its viewer or file. A spawned viewer also gets the recording saved
        to ``fallback`` (both sinks get every message), so a viewer that dies loses nothing; a
        viewer that cannot open makes the sink save to ``fallback`` instead, saying why."""
        self.viewer, self._writing = None, None
        try:
            if self.mode == "spawn":
                problem = display_problem()
                if problem:
                    raise RuntimeError(problem)
                self.viewer = native_viewer(self.bind).start()
                sinks: list[rr.GrpcSink | rr.FileSink] = [rr.GrpcSink(self.viewer.grpc_url)]
                if self.fallback is not None:
                    sinks.append(rr.FileSink(self._new_file(self.fallback)))
                    self.path = self.fallback
                self.rec.set_sinks(*sinks, default_blueprint=layout)
            elif self.mode == "web":
                self.url = web_viewer(self.bind).connect(self.rec, layout)
        except Exception as exc:
            if self.fallback is None:
                raise
            self._layout_at_close, layout = True, None
            print(
                f"rerun {self.mode}: {exc}; saving the recording to {self.fallback} instead "
                f"(open it with: {rerun_executable()} {self.fallback})",
                file=sys.stderr,
                flush=True,
            )
            self.mode, self.path, self.viewer = "save", self.fallback, None
        self._opening: threading.Thread | None = None
        self._open_error: BaseException | None = None
        if self.mode == "save":
            assert self.path is not None  # __init__ requires it for "save"; or it is the fallback
            file = self._new_file(self.path)
            self._opening = threading.Thread(target=self._save, args=(file, layout), daemon=True)
            self._opening.start()

    def _save(self, file: Path, layout: rrb.Blueprint | None) -> None:
        """Open the file sink and send the scene, in a thread of its own while the trial starts
        (Rerun's ``save`` takes 2-4 ms and releases the GIL); nothing else uses the stream until
        :meth:`_opened` has joined it."""
        try:
            self.rec.save(file, default_blueprint=layout)
            self.rec.send_chunks(self.scene.chunks)
        except BaseException as exc:  # raised by _opened, in the thread that uses the sink
            self._open_error = exc

    def _opened(self) -> None:
        """Wait for the file sink opened by :meth:`_save`; raise what stopped it."""
        if self._opening is not None:
            self._opening.join()
            self._opening = None
        if self._open_error is not None:
            raise RuntimeError(f"rerun could not open {self._writing}") from self._open_error

    def _new_file(self, path: Path) -> Path:
        """Where the ``.rrd`` for ``path`` is written while the trial runs: a file of this sink's
        own beside it (a unique name, created new: never through a symbolic link planted in the
        output folder), renamed to ``path`` when the sink closes (:meth:`release`)."""
        if self._writing is not None:  # a viewer that failed after its file was started
            remove(self._writing)
        path.parent.mkdir(parents=True, exist_ok=True)  # (a folder the user named may be a link)
        self._writing = unique_name(path)
        create_new(self._writing).close()
        return self._writing

    def release(self) -> None:
        """Stop writing the ``.rrd`` and give it its name (renamed over a link there, never
        through it); also for a sink dropped after a failure, so no temporary file stays. A saved
        file gets its layout first (:meth:`layout`)."""
        try:
            self._opened()
            if self._layout_at_close:
                self._layout_at_close = False
                layout = ready_blueprint(self.scene.key, self.layout())
                self.rec.send_blueprint(layout, make_active=True, make_default=True)
        finally:
            self.rec.disconnect()
            if self._open_error is not None and self._writing is not None:
                remove(self._writing)  # a file Rerun never opened holds nothing: no .rrd of it
                self._writing = None
        if self._writing is not None and self.path is not None:
            publish(self._writing, self.path)
            self._writing = None

    @property
    def saved(self) -> Path | None:
        """The ``.rrd`` file this sink writes (saving, or beside a spawned viewer), else None."""
        return self.path if self.mode in ("save", "spawn") else None

    def _log_scene(self, sim) -> None:
        """The scene of the model (:func:`fesmj.view.scene_geometry.scene_of`, built once per
        model): its ready chunks go in one ``send_chunks`` call when the stream is open."""
        m = self.model
        self.scene = scene_of(m)
        self._moving = sorted(self.scene.moving)
        mujoco.mj_kinematics(m, self.scratch)  # the welded geoms' world poses, for geom_changed
        self._tendons = self.scene.tendons
        # one colour per tendon follows the activation of the muscle pulling on it (the mean of its
        # pools' activations for a muscle of several pools)
        self._tendon_activation: dict[int, list[int]] = {}
        muscles = {mu.name for mu in sim.muscles}
        for t, pullers in self.scene.pullers.items():
            for name in (p for p in pullers if p in muscles):
                cols = [
                    i
                    for i, c in enumerate(self.names)
                    if c == f"muscle/{name}/activation"
                    or (c.startswith(f"muscle/{name}/") and c.endswith("/activation"))
                ]
                if cols:
                    self._tendon_activation[t] = cols
        # every moving body's pose on one entity (its rows name the body's frame, the frame its
        # geoms' entities are in) and every tendon as one strip of one entity: two chunks per
        # send whatever the rig (Rerun's cost is per entity chunk)
        self._body_frames = body_frames([m.body(b).name for b in self._moving])
        self._tendon_rest = activation_rgba(np.zeros(len(self._tendons)))
        # each plot's series style goes with its first values (:meth:`_send_signals`)
        self._styles = {
            g: kept_style(tuple(self.names[i] for i in cols), self.bucket > 2)
            for g, cols in self.groups.items()
        }

    def geom_changed(self, time: float, g: int) -> None:
        """Re-draw the batch of geom ``g`` (:func:`fesmj.view.scene_geometry.geom_batches`) as the
        model has it now, from ``time`` on."""
        moving = self.scene.moving
        entity = geom_entity(self.model, g, moving)
        if entity is None:
            return
        self._opened()
        self.rec.set_time("time", duration=time)
        self.rec.log(
            entity, *batch_archetypes(self.model, self.scratch, self.scene.batches[entity], moving)
        )

    # ------------------------------------------------------------ streaming
    def write(self, block: np.ndarray) -> None:
        self._pending.append(block)
        self._pending_rows += len(block)
        if self._pending_rows >= self._send_rows or (
            self.mode != "save" and monotonic() - self._last_send >= LIVE_INTERVAL
        ):
            self._send()

    def _send(self, final: bool = False) -> None:
        """Send the buffered rows: one ``send_columns`` call per plot group (the envelope of the
        whole buckets buffered, or every row at full rate; a partial bucket waits for its rest, but
        for the ``final`` send) and, for the rows at ``pose_rate``, one per moving body and one per
        tendon."""
        self._opened()
        self._last_send = monotonic()
        if not self._pending:
            return
        block = np.concatenate(self._pending) if len(self._pending) > 1 else self._pending[0]
        whole = len(block) if final else len(block) // self.bucket * self.bucket
        if whole == 0:
            self._pending, self._pending_rows = [block], len(block)
            return
        block, rest = block[:whole], block[whole:]
        self._last_time = float(block[-1, 0])
        self._pending, self._pending_rows = ([rest], len(rest)) if len(rest) else ([], 0)
        self._send_signals(block)
        # the 3D scene at pose_rate (the global row index decides which rows are frames)
        start = (-self._rows_seen) % self.pose_every
        self._rows_seen += len(block)
        rows = block[start :: self.pose_every]
        if len(rows):
            self._send_poses(rows)

    def _send_signals(self, block: np.ndarray) -> None:
        """One multi-series ``send_columns`` call per plot group: the rows' envelope over buckets of
        :attr:`bucket` rows (a last partial bucket as its own smaller bucket), in display units.
        The envelope, the display scale and the plots' extents are computed once for all the
        columns (a positive scale keeps each bucket's extremes and their order), then each group
        takes its columns."""
        whole = len(block) // self.bucket * self.bucket
        times, shown = envelope(block[:whole, 0], block[:whole], self.bucket)
        if whole < len(block):
            tail = envelope(block[whole:, 0], block[whole:], len(block) - whole)
            times, shown = np.concatenate([times, tail[0]]), np.concatenate([shown, tail[1]])
        shown = shown * self.scale  # a new array: at full rate ``shown`` is the block itself
        self.extents.add_groups(times, shown, self._group_columns)
        index = [rr.TimeColumn("time", duration=times)]
        for group, cols in self._group_columns.items():
            values = shown[:, cols]  # a contiguous (rows, signals) copy
            width = len(cols)
            offsets = np.arange(0, (len(values) + 1) * width, width, dtype=np.int32)
            column = rr.ComponentColumn(
                SCALARS, Arrow(pa.array(values.reshape(-1))), offsets=offsets
            )
            style = self._styles.pop(group, None)  # on the first row of the first send
            self.rec.send_columns(
                f"signals/{group}",
                indexes=index,
                columns=[column, *(first_row(style, len(times)) if style is not None else [])],
            )

    def _send_poses(self, rows: np.ndarray) -> None:
        """Body poses and tendon paths of the frames ``rows``: the recorded joint positions (the
        whole ``qpos``) through MuJoCo's forward kinematics and tendon pass on the sink's own
        ``MjData`` (:func:`fesmj.view.kinematics.frames`), then one ``send_columns`` call for all
        the bodies and one for all the tendons (:mod:`fesmj.view.scene_columns`)."""
        tendons = bool(self._tendons)
        xpos, xquat, wrap, adr, num = frames(
            self.model, self.scratch, rows[:, self.qpos_columns], tendons
        )
        if self._moving:
            self.rec.send_columns(
                BODY_POSES,
                **pose_columns(rows[:, 0], xpos, xquat, self._moving, self._body_frames),
            )
        if tendons:
            rgba = np.broadcast_to(self._tendon_rest, (len(rows), len(self._tendons), 4)).copy()
            for j, t in enumerate(self._tendons):
                cols = self._tendon_activation.get(t)
                if cols:  # the activation of the muscle pulling on the tendon
                    rgba[:, j] = activation_rgba(np.clip(rows[:, cols].mean(axis=1), 0.0, 1.0))
            self.rec.send_columns(
                TENDONS, **tendon_columns(rows[:, 0], wrap, adr, num, self._tendons, rgba)
            )

    def close(self) -> None:
        """Send what is buffered and flush, waiting at most
        :data:`~fesmj.view.viewer.FLUSH_TIMEOUT` s (a viewer that died must not hold the run: the
        error drops this sink, the record is saved)."""
        failure = None
        try:
            self._send(final=True)
            log_levels(self.rec, self._levels, 0.0, self._last_time)
            if self.mode != "save":  # a file is flushed by release's disconnect, a viewer may hang
                self.rec.flush(timeout_sec=FLUSH_TIMEOUT)
        except Exception as exc:  # a viewer gone: the file sink beside it still has everything
            failure = exc
        finally:
            if self.mode in ("save", "spawn"):
                self.release()
        why = (self.viewer.died() if self.viewer is not None else None) or (
            failure and f"{type(failure).__name__}: {failure}"
        )
        if why and self.mode == "spawn" and self.path is not None:
            print(
                f"rerun spawn: {why}; the recording is saved in {self.path} "
                f"(open it with: {rerun_executable()} {self.path})",
                file=sys.stderr,
                flush=True,
            )
        elif failure is not None:
            raise failure
