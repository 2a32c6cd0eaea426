"""The real-time runner's Rerun view: every recorded column of a tick (sensors, controller
signals, commands asked and sent, lateness) as a time series, live in a spawned viewer or saved to
an ``.rrd`` file, sent in batches (``rr.send_columns``) every :data:`SEND_EVERY` s of wall time by
a thread of its own, so that the control loop only appends its row to a list."""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import rerun as rr

from fesmj.errors import ParameterError
from fesmj.view.viewer import display_problem

SEND_EVERY = 0.1  # s
MODES = ("save", "spawn")


class RealtimeView:
    """``mode`` ``"save"`` (to ``path``) or ``"spawn"`` (a viewer, when a display is usable; else
    saved to ``path``, saying why); ``names``: the record's columns, ``time`` first."""

    def __init__(
        self, mode: str, path: str | Path, names: Sequence[str], app_id: str = "fesmj-lab"
    ):
        if mode not in MODES:
            raise ParameterError("rerun mode", mode, " | ".join(MODES))
        self.names, self.path = list(names), Path(path)
        self.rec = rr.RecordingStream(app_id)
        why = display_problem() if mode == "spawn" else None
        if mode == "spawn" and why is None:
            self.rec.spawn()
        else:
            if why:
                print(f"rerun spawn: {why}; saving the recording to {self.path} instead")
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.rec.save(self.path)
        for name in self.names[1:]:  # the streams' set-up, before the control loop starts
            self.rec.log(name, rr.SeriesLines(names=[name.rsplit("/", 1)[-1]]), static=True)
        self._rows: list[Sequence[float]] = []
        self._running = True
        self._thread = threading.Thread(target=self._send_loop, name="rerun-view", daemon=True)
        self._thread.start()

    def add(self, row: Sequence[float]) -> None:
        """One tick's row (sent by the view's thread)."""
        self._rows.append(row)

    def _send_loop(self) -> None:
        while self._running:
            time.sleep(SEND_EVERY)
            self.flush()

    def flush(self) -> None:
        rows, self._rows = self._rows, []
        if not rows:
            return
        block = np.array(rows, dtype=float)
        times = [rr.TimeColumn("time", duration=block[:, 0])]
        for i, name in enumerate(self.names[1:], start=1):
            self.rec.send_columns(
                name, indexes=times, columns=rr.Scalars.columns(scalars=block[:, i])
            )

    def close(self) -> None:
        self._running = False
        self._thread.join()
        self.flush()
        self.rec.flush()
        self.rec.disconnect()
