"""``fesmj view RECORD_FOLDER``: a saved trial's record as a full-rate Rerun recording.

The ``.rrd`` a run saves holds the signals' min/max envelope (:mod:`fesmj.view.envelope`) and the
3D scene at 60 Hz; the trial's ``record.parquet`` holds every physics step. This command builds
``RECORD_FOLDER/full-rate.rrd`` from the record, every signal at every step in the same plot
groups (the plots only: the record has no geometry), written under a temporary name and renamed
when complete, and rebuilt only when the record is newer than it. Then it opens it: in a native
viewer (``--rerun spawn``, the default), in the web viewer (``--rerun web``, served on the
loopback address unless ``--bind`` says otherwise, until Ctrl-C), or not at all (``--save``).
Both viewers are :mod:`fesmj.view.viewer`'s, with its rules (free ports of its own, nothing beyond
127.0.0.1 unless asked, a missing display said and the file kept).
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb
from rerun.chunk import RrdReader

from fesmj.engine.output_files import create_new, publish, remove, unique_name
from fesmj.engine.record import TrialRecord
from fesmj.view.plot_extents import PlotExtents, error_range
from fesmj.view.plot_groups import (
    level_counts,
    level_entities,
    levels_of,
    log_levels,
    series_style,
    signal_groups,
)
from fesmj.view.rerun_scene import blueprint
from fesmj.view.scene_columns import Arrow as _Arrow
from fesmj.view.viewer import (
    BIND_HELP,
    FLUSH_TIMEOUT,
    display_problem,
    native_viewer,
    parse_bind,
    rerun_executable,
    serve_until_interrupted,
    web_viewer,
)

CACHE_NAME = "full-rate.rrd"  #: the full-rate recording's name in the record's folder
MODES = ("spawn", "web", "save")

_SCALARS = rr.Scalars.descriptor_scalars()


def add_parser(sub) -> None:
    """The ``view`` subcommand of ``fesmj`` (``sub``: the parser's subparsers)."""
    view = sub.add_parser(
        "view",
        help="open a saved trial record at full rate in the Rerun viewer",
        description=__doc__.split("\n\n")[1],
    )
    view.add_argument(
        "record",
        metavar="RECORD_FOLDER",
        help="a trial's folder, e.g. out/leg-tracking/rise-subject3-rl (record.parquet, .json)",
    )
    view.add_argument(
        "--rerun",
        choices=MODES,
        default="spawn",
        metavar="MODE",
        help="spawn (a native viewer, the default), web (serve the web viewer), save (only write "
        f"RECORD_FOLDER/{CACHE_NAME})",
    )
    view.add_argument(
        "--save",
        dest="rerun",
        action="store_const",
        const="save",
        help=f"only write RECORD_FOLDER/{CACHE_NAME} (as --rerun save)",
    )
    view.add_argument("--bind", default="127.0.0.1", metavar="ADDR[:PORT]", help=BIND_HELP)
    view.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Build (or reuse) the full-rate recording of ``args.record`` and open it as ``args.rerun``
    says; a folder without a whole record is a :class:`~fesmj.errors.RecordError`."""
    parse_bind(args.bind)  # a bad address is an error before anything is built
    folder = Path(args.record)
    record = TrialRecord.load(folder)
    path, built = full_rate_rrd(folder, record)
    print(
        f"full-rate recording: {path} ({'built' if built else 'up to date'}, "
        f"{path.stat().st_size / 1e6:.1f} MB)",
        file=sys.stderr,
    )
    if args.rerun == "save":
        return 0
    layout = _layout(record)
    if args.rerun == "spawn":
        problem = display_problem()
        if problem is None:
            try:
                viewer = native_viewer(args.bind).start()
            except RuntimeError as exc:
                problem = str(exc)
        if problem is not None:
            print(
                f"rerun spawn: {problem}; open the recording with: {rerun_executable()} {path}",
                file=sys.stderr,
            )
            return 0
        _stream(path, record, lambda rec: rec.set_sinks(rr.GrpcSink(viewer.grpc_url)), layout)
        return 0
    _stream(path, record, lambda rec: web_viewer(args.bind).connect(rec, layout), layout)
    serve_until_interrupted()
    return 0


def full_rate_rrd(folder: Path, record: TrialRecord | None = None) -> tuple[Path, bool]:
    """``(folder/full-rate.rrd, whether it was built now)``: built from the record in ``folder``
    unless it is there already and newer than the record's ``.parquet`` and ``.json``."""
    record = record or TrialRecord.load(folder)
    path = folder / CACHE_NAME
    sources = [folder / "record.parquet", folder / "record.json"]
    fresh = path.is_file() and not path.is_symlink()
    if fresh and path.stat().st_mtime >= max(p.stat().st_mtime for p in sources):
        return path, False
    write_full_rate(record, path)
    return path, True


def _recording(record: TrialRecord) -> rr.RecordingStream:
    meta = record.meta
    scenario, trial = meta.get("scenario", "record"), meta.get("trial", "trial")
    return rr.RecordingStream(f"fesmj-{scenario}", recording_id=f"{scenario}-{trial}-full-rate")


def _groups(
    record: TrialRecord,
) -> tuple[list[str], dict[str, list[int]], dict[str, str], np.ndarray]:
    names = list(record.columns)
    groups, units, scale = signal_groups(
        names, record.meta.get("plot_groups") or {}, record.meta.get("units") or {}
    )
    return names, groups, units, scale


def _layout(record: TrialRecord) -> rrb.Blueprint:
    """The blueprint of ``record``'s full-rate file: every error plot's y range and every legend's
    corner from the whole record (:class:`fesmj.view.plot_extents.PlotExtents`)."""
    names, groups, units, scale = _groups(record)
    drawn = PlotExtents()
    for g, cols in groups.items():
        drawn.add(g, record.time, np.column_stack([record[names[i]] * scale[i] for i in cols]))
    extents = {g: e for g in groups if "error" in g and (e := drawn.extent(g)) is not None}
    corners = {
        g: drawn.corner(
            g,
            error_range(*extents[g]) if g in extents else None,
            "RightBottom" if g == "tracking" else "RightTop",
        )
        for g in groups
    }
    title = f"{record.meta.get('scenario', '')} {record.meta.get('trial', '')} (full rate)"
    counts = level_counts(_levels(record))
    return blueprint(None, title.strip(), groups, units, extents, corners, names, counts)


def _levels(record: TrialRecord) -> list[tuple[str, float, str]]:
    """Where ``record``'s levels are drawn (:func:`fesmj.view.plot_groups.level_entities`), those
    it measured included."""
    names, groups, _units, scale = _groups(record)
    tags = (record.meta.get("spec") or {}).get("tags") or {}
    return level_entities(levels_of(tags, record.metrics), names, groups, scale)


def write_full_rate(record: TrialRecord, path: Path) -> None:
    """Every signal of ``record`` at every recorded step, one multi-series entity
    ``signals/<group>`` per plot group (the run's groups, units and colours), on the timeline
    ``time``, every error plot with a y range that includes zero and carries readable labels
    (:func:`fesmj.view.plot_extents.error_range`), every legend where the curves are not;
    written to a temporary file beside ``path``, renamed to ``path`` once flushed."""
    names, groups, units, scale = _groups(record)
    writing = unique_name(path)
    create_new(writing).close()
    rec = _recording(record)
    try:  # the layout from the whole record, in the blueprint the file starts with
        rec.save(writing, default_blueprint=_layout(record))
        for g, cols in groups.items():
            rec.log(f"signals/{g}", series_style([names[i] for i in cols], False), static=True)
        for block in record.batches():
            times = [rr.TimeColumn("time", duration=block[:, 0])]
            for g, cols in groups.items():
                values = block[:, cols] * scale[cols]
                offsets = np.arange(0, (len(block) + 1) * len(cols), len(cols), dtype=np.int32)
                column = rr.ComponentColumn(
                    _SCALARS, _Arrow(pa.array(values.reshape(-1))), offsets=offsets
                )
                rec.send_columns(f"signals/{g}", indexes=times, columns=[column])
        if len(record.time):
            log_levels(rec, _levels(record), float(record.time[0]), float(record.time[-1]))
        rec.flush(timeout_sec=FLUSH_TIMEOUT)
        rec.disconnect()
        publish(writing, path)
    finally:
        remove(writing)


def _stream(path: Path, record: TrialRecord, connect, layout: rrb.Blueprint) -> None:
    """Send the recording at ``path`` to the viewer ``connect(rec)`` connects a new stream to,
    with ``layout`` as its blueprint."""
    rec = _recording(record)
    connect(rec)
    rec.send_blueprint(layout, make_active=True, make_default=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rec.send_chunks(RrdReader(str(path)).stream())
    rec.flush(timeout_sec=FLUSH_TIMEOUT)
