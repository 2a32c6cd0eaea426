"""A saved file's blueprint re-sent as ready chunks: one rig's layout taken apart once per
process, then only its legends and error axes per trial.

Sending a blueprint the usual way (``rec.send_blueprint(rrb.Blueprint(...))``) costs Rerun 0.41
one Python ``log`` call per view, view contents and view property (44 for the leg's 12 views,
about 2-5 ms on the project's 2-core machine). Every trial of one rig lays out the same views;
only the legends' corners and the error plots' y ranges follow the data
(:meth:`fesmj.view.rerun_sink.RerunSink.layout`). So :class:`BlueprintParts` logs a rig's first
blueprint into a stand-in stream, keeps every part as a ready chunk on the ``blueprint`` timeline
Rerun's blueprint stream logs at (sequence 0), and :meth:`BlueprintParts.ready` gives the next
trial's layout as those chunks, its legends (a chunk per view and corner, kept) and its
``ScalarAxis`` ranges (logged). Rerun's own ``send_blueprint`` still makes the blueprint stream
and sends it with the file; :class:`ReadyBlueprint` only replaces what it logs into it.
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Any

import rerun as rr
import rerun.blueprint as rrb
from rerun.chunk import Chunk

from fesmj.view.scene_columns import archetype_chunk

BLUEPRINT_TIME = [rr.TimeColumn("blueprint", sequence=[0])]
"""Where Rerun's blueprint stream logs a blueprint (``create_in_memory_blueprint``)."""
VARIABLE = ("PlotLegend", "ScalarAxis")
"""The view properties that follow a trial's data."""
_KEPT = 8
_parts: OrderedDict[Any, BlueprintParts] = OrderedDict()


class _Capture:
    """Stands in for Rerun's blueprint stream: keeps what a blueprint logs, in order."""

    def __init__(self) -> None:
        self.logged: list[tuple[str, Any]] = []

    def set_time(self, *args: Any, **kwargs: Any) -> None:
        pass

    def log(self, path: str, entity: Any, **kwargs: Any) -> None:
        self.logged.append((path, entity))


class ReadyBlueprint(rrb.Blueprint):
    """A blueprint (for ``send_blueprint``) that sends ready ``chunks`` and logs ``logged``
    (path, archetype) pairs into Rerun's blueprint stream."""

    def __init__(self, chunks: list[Chunk], logged: list[tuple[str, Any]]):
        self.chunks, self.logged = chunks, logged

    def to_blueprint(self) -> ReadyBlueprint:
        return self

    def _log_to_stream(self, stream) -> None:  # what Rerun's send_blueprint calls
        stream.send_chunks(self.chunks)
        for path, entity in self.logged:
            stream.log(path, entity)


def _views(part) -> list[rrb.View]:
    """The views of a blueprint or container, depth first in their order."""
    if isinstance(part, rrb.View):
        return [part]
    inner = part.root_container if isinstance(part, rrb.Blueprint) else part
    return [v for sub in inner.contents for v in _views(sub)]


class BlueprintParts:
    """One layout taken apart (see the module): every logged part as a chunk, but the views'
    :data:`VARIABLE` properties, which :meth:`ready` takes from each trial's blueprint."""

    def __init__(self, template: rrb.Blueprint):
        capture = _Capture()
        template._log_to_stream(capture)  # type: ignore[arg-type]
        self.paths = [v.blueprint_path() for v in _views(template)]
        variable = {f"{p}/{prop}" for p in self.paths for prop in VARIABLE}
        self.fixed = [
            archetype_chunk(path, entity, indexes=BLUEPRINT_TIME)
            for path, entity in capture.logged
            if path not in variable
        ]
        self._legends: dict[tuple, Chunk] = {}

    def ready(self, layout: rrb.Blueprint) -> ReadyBlueprint:
        """``layout`` (a blueprint of the same views as the template) as ready parts: the kept
        chunks, its legends (one chunk per view and legend, kept) and its y axes (logged)."""
        chunks, logged = list(self.fixed), []
        for path, view in zip(self.paths, _views(layout), strict=True):
            legend = view.properties.get("PlotLegend")
            if legend is not None:
                key = (path,) + tuple(
                    tuple(b.as_arrow_array().to_pylist()) for b in legend.as_component_batches()
                )
                if key not in self._legends:
                    self._legends[key] = archetype_chunk(
                        f"{path}/PlotLegend", legend, indexes=BLUEPRINT_TIME
                    )
                chunks.append(self._legends[key])
            axis = view.properties.get("ScalarAxis")
            if axis is not None:
                logged.append((f"{path}/ScalarAxis", axis))
        return ReadyBlueprint(chunks, logged)


def ready_blueprint(model_key: bytes, layout: rrb.Blueprint) -> ReadyBlueprint:
    """``layout`` as ready parts of the layouts with the same views (the same model, by
    ``model_key``, for the 3D view's camera; per view its kind, title, origin and which properties
    it has), taken apart the first time."""
    views = tuple(
        (type(v).__name__, v.name, v.origin, tuple(sorted(v.properties))) for v in _views(layout)
    )
    key = (model_key, views)
    parts = _parts.get(key)
    if parts is None:
        parts = _parts[key] = BlueprintParts(layout)
        while len(_parts) > _KEPT:
            _parts.popitem(last=False)
    _parts.move_to_end(key)
    return parts.ready(layout)
