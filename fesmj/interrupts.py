"""Signals: SIGINT and SIGTERM end a run cleanly, whether they reach the main process alone
(``kill``, ``timeout``, a job scheduler such as SLURM before it kills a job) or the whole process
group (a terminal's Ctrl-C).

* In the main process, :func:`handled` turns the first SIGINT or SIGTERM into :class:`Interrupted`,
  raised where the main thread is (waiting for workers, or inside a serial trial). The scenario
  runner then stops the executor (its workers too), keeps and writes every finished trial and marks
  the run partial; the command line exits with 130 (SIGINT) or 143 (SIGTERM), without a traceback.
  A second signal during that shutdown ends the process at once (its workers are killed).
* In a worker process, :func:`worker_init` makes either signal raise :class:`Interrupted` in the
  running trial, which writes what it recorded as a partial record and lets the worker exit quietly.

:class:`Interrupted` is a ``SystemExit`` (exit status 128 + signal number), so code that catches
``Exception`` does not swallow it and an uncaught one ends a process quietly with that status.

A signal can land while Python runs a weakref callback or a ``__del__`` (the import system's module
locks have such callbacks), where a raised exception is only printed and then dropped. So the
interruption stays *undelivered* until :func:`interrupt_of` sees it, and :func:`check`, called at
every recorded block of a trial and between an executor's jobs, raises it again; within
:func:`handled` and in workers, Python's print of such a dropped :class:`Interrupted` is silenced.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager, suppress

SIGNALS = (signal.SIGINT, signal.SIGTERM)
SAME_EVENT = 1.0  #: s: a signal this soon after the first is the same event, not a second one


class Interrupted(SystemExit):
    """SIGINT or SIGTERM arrived: ``signum``, ``name`` ("SIGINT" / "SIGTERM"),
    ``code`` 130 / 143."""

    code: int  # always 128 + signum (SystemExit declares it str | int | None)

    def __init__(self, signum: int):
        self.signum = int(signum)
        self.name = signal.Signals(self.signum).name
        super().__init__(128 + self.signum)


def interrupt_of(exc: BaseException) -> Interrupted | None:
    """The interruption ``exc`` stands for (a ``KeyboardInterrupt`` is SIGINT), or None; an
    interruption seen here has been delivered (:func:`check` does not raise it again).

    Python wraps some exceptions in others: one raised while a class is created (in a descriptor's
    ``__set_name__``, as when a signal lands while matplotlib is first imported) becomes a
    ``RuntimeError`` whose ``__cause__`` is the original. So the chain of causes and contexts is
    searched: an error that an interruption caused is that interruption."""
    seen: set[int] = set()
    link: BaseException | None = exc
    stop = None
    while link is not None and id(link) not in seen and stop is None:
        seen.add(id(link))
        if isinstance(link, Interrupted):
            stop = link
        elif isinstance(link, KeyboardInterrupt):
            stop = Interrupted(signal.SIGINT)
        link = link.__cause__ or link.__context__
    if stop is not None:
        _HANDLER.undelivered = None
    return stop


def check() -> None:
    """Raise :class:`Interrupted` for a signal whose exception Python dropped (raised inside a
    weakref callback or a ``__del__``; see the module docstring), unless inside :func:`deferred`."""
    signum = _HANDLER.undelivered
    if signum is not None and not _HANDLER.depth:
        _HANDLER.undelivered = None
        raise Interrupted(signum)


def _quiet_unraisable(unraisable) -> None:
    """``sys.unraisablehook`` while signals are handled: a dropped :class:`Interrupted` is not
    printed (:func:`check` raises it again); anything else goes to Python's own hook."""
    if not isinstance(unraisable.exc_value, Interrupted):
        sys.__unraisablehook__(unraisable)


class _Handler:
    """A process's handler: the first signal raises :class:`Interrupted` (or, inside
    :func:`deferred`, when the block ends); in the main process a second signal kills the
    registered worker processes and exits at once."""

    def __init__(self) -> None:
        self.received: int | None = None
        self.children: set[int] = set()
        self.depth = 0  # > 0: inside deferred(): remember the signal, raise at its end
        self.pending: int | None = None
        self.undelivered: int | None = (
            None  # raised, not yet seen by interrupt_of (check raises it again)
        )
        self.main = True
        self.active = False  # handled() is in force
        self.at: float  # time.monotonic() of the last signal; set with ``received``

    def __call__(self, signum: int, frame) -> None:
        if self.received is not None and time.monotonic() - self.at < SAME_EVENT:
            return
        if self.main and self.received is not None:
            for pid in list(self.children):
                with suppress(OSError):
                    os.kill(pid, signal.SIGKILL)
            os._exit(128 + signum)
        self.received, self.at = signum, time.monotonic()
        if self.depth:
            self.pending = signum
            return
        self.undelivered = signum
        raise Interrupted(signum)


_HANDLER = _Handler()


@contextmanager
def deferred() -> Iterator[None]:
    """A block a first signal does not interrupt (saving a record: a finished trial's files are
    completed, not lost); :class:`Interrupted` is raised when the block ends instead."""
    _HANDLER.depth += 1
    try:
        yield
    finally:
        _HANDLER.depth -= 1
        if not _HANDLER.depth and _HANDLER.pending is not None:
            signum, _HANDLER.pending = _HANDLER.pending, None
            _HANDLER.undelivered = signum
            raise Interrupted(signum)


@contextmanager
def handled() -> Iterator[None]:
    """Within the block, SIGINT and SIGTERM raise :class:`Interrupted` in the main thread (outside
    the main thread, where Python cannot install handlers, nothing changes)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.getsignal(s) for s in SIGNALS}
    previous_hook = sys.unraisablehook
    _HANDLER.received, _HANDLER.pending, _HANDLER.undelivered, _HANDLER.active = (
        None,
        None,
        None,
        True,
    )
    for s in SIGNALS:
        signal.signal(s, _HANDLER)
    sys.unraisablehook = _quiet_unraisable
    try:
        yield
    finally:
        _HANDLER.active = False
        sys.unraisablehook = previous_hook
        for s, h in previous.items():
            signal.signal(s, h)


def stop_for(signum: int) -> BaseException:
    """The exception that stops this process for ``signum`` seen indirectly (a worker of its
    process group ended by it): :class:`Interrupted` within :func:`handled`, else what Python's own
    handler raises for SIGINT (``KeyboardInterrupt``), or :class:`Interrupted`."""
    if _HANDLER.active or signum != signal.SIGINT:
        return Interrupted(signum)
    return KeyboardInterrupt()


def reclaim() -> None:
    """Reinstall the handlers inside :func:`handled` after a library replaced them (``ray.init``
    installs its own SIGTERM handler in the driver)."""
    if _HANDLER.active and threading.current_thread() is threading.main_thread():
        for s in SIGNALS:
            signal.signal(s, _HANDLER)


def track(pids) -> None:
    """Register worker processes for a second signal to kill."""
    _HANDLER.children.update(int(p) for p in pids)


def untrack(pids) -> None:
    _HANDLER.children.difference_update(int(p) for p in pids)


class Guarded:
    """``fn`` in a worker process: once an interruption has stopped it (its partial record saved),
    the worker exits at once instead of waiting for more work."""

    def __init__(self, fn):
        self.fn = fn

    def __call__(self, item):
        try:
            return self.fn(item)
        except Interrupted as stop:
            os._exit(stop.code)
        except Exception as exc:
            wrapped = interrupt_of(exc)  # an interruption Python wrapped in another error
            if wrapped is not None:
                os._exit(wrapped.code)
            raise


def worker_init() -> None:
    """Initializer of worker processes: SIGINT and SIGTERM raise :class:`Interrupted` in the running
    trial (which saves its partial record; a record being saved is completed first) and end the
    worker quietly."""
    _HANDLER.main, _HANDLER.received, _HANDLER.pending, _HANDLER.undelivered, _HANDLER.depth = (
        False,
        None,
        None,
        None,
        0,
    )
    _HANDLER.children.clear()
    sys.unraisablehook = _quiet_unraisable
    for s in SIGNALS:
        signal.signal(s, _HANDLER)


PR_SET_PDEATHSIG = 1  #: prctl(2) option: the signal this process gets when its parent ends


def die_with_parent(signum: int = signal.SIGTERM, parent: int | None = None) -> None:
    """Have the kernel send ``signum`` to this process when its parent ends, however it ends
    (SIGKILL included), so a worker or server fesmj started never outlives the run (Linux:
    ``prctl(PR_SET_PDEATHSIG)``; elsewhere nothing). ``parent``: the pid of the parent expected
    (a parent already gone before the call is caught too)."""
    parent_death_signal(signum, parent)()


def parent_death_signal(signum: int = signal.SIGTERM, parent: int | None = None):
    """:func:`die_with_parent` as a function for ``subprocess.Popen(preexec_fn=...)``, the C
    function looked up here, in the parent, so that the child between fork and exec only calls
    it."""
    prctl = None
    if sys.platform.startswith("linux"):
        import ctypes

        with suppress(OSError, AttributeError):
            prctl = ctypes.CDLL(None, use_errno=True).prctl

    def arm() -> None:
        if prctl is not None:
            prctl(PR_SET_PDEATHSIG, int(signum), 0, 0, 0)
        if parent is not None and os.getppid() != parent:
            os.kill(os.getpid(), signum)

    return arm
