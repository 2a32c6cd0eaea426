"""Notices once per run: each distinct fesmj log message shown once within a run or a fit.

A scenario's trials (60 for ``leg-fatigue-30s``) and a fit's evaluations run the same kind of
trial many times, and a trial's warnings (which step loop runs, a suspicious input) would repeat
with every one. :func:`quiet_repeats` filters the ``fesmj`` logger for as long as it is held, in
this process and in the worker processes the executors fork from it (each worker keeps its own
memory of what it has shown: a message appears at most once per process)."""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterator


class Once(logging.Filter):
    """Lets each distinct log message through once."""

    def __init__(self) -> None:
        super().__init__()
        self.seen: set[str] = set()

    def filter(self, record: logging.LogRecord) -> bool:
        message = record.getMessage()
        if message in self.seen:
            return False
        self.seen.add(message)
        return True


@contextlib.contextmanager
def quiet_repeats() -> Iterator[Once]:
    """Within it, each distinct ``fesmj`` log message is shown once; the filter is removed
    after."""
    logger, once = logging.getLogger("fesmj"), Once()
    logger.addFilter(once)
    try:
        yield once
    finally:
        logger.removeFilter(once)
