"""The process executor's workers: a pool that survives the death of one of them.

``concurrent.futures.ProcessPoolExecutor`` cannot: when one worker dies (``kill -9``, a crash in a
C extension, the kernel's out-of-memory killer) it marks every job broken and terminates the other
workers, so one lost trial took the whole run with it. Here every worker has its own pair of pipes
(no lock or queue shared between workers that a dying one could leave held) and the driver hands
out the chunks of items (:func:`fesmj.experiment.executors.chunks`) one at a time to whichever
worker is idle. A worker sends each result, or the exception a job raised, as soon as it has it; so
when a worker dies the driver knows exactly which item it was running (the first of its chunk
without a reply): that item fails with :class:`~fesmj.errors.WorkerLostError`, the rest of the
chunk goes back to the queue and a new worker is started for it. The other workers never notice.
A worker ended by SIGINT is the exception: SIGINT is a request to stop, and it reaches a worker
with its process group (Ctrl-C in a terminal), so the map is interrupted
(:func:`~fesmj.interrupts.stop_for`) even when the driver's own ``KeyboardInterrupt`` was lost
(Python drops one raised inside a finalizer or a weakref callback, and a test runner's Ctrl-C then
failed one test and went on with the next).

A failure (an item that raised, or a lost worker) goes to ``on_error(i, exc)`` when given, and the
map goes on; ``on_error`` may raise to stop it. Without ``on_error`` the first failure stops the map
and is raised, as before.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import signal
import time
import traceback
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from typing import Any

from fesmj import interrupts
from fesmj.errors import WorkerLostError

GRACE = 5.0  #: s a stopped worker gets to save its partial record before it is killed
WAIT = 0.25  #: s between the driver's checks for a signal while it waits for results


def _worker(fn: Callable[[Any], Any], tasks: Connection, results: Connection, parent: int) -> None:
    """A worker's loop: take a chunk of ``(i, item)``, send ``("ok", i, fn(item))`` or
    ``("error", i, exception, traceback text)`` for each (synchronous writes: a reply is in the pipe
    before the next item starts, so an interruption cannot lose it), then wait for the next chunk;
    ``None`` ends it. An interruption ends the worker at once (:class:`~fesmj.interrupts.Guarded`),
    after the running trial has saved its partial record."""
    interrupts.worker_init()
    interrupts.die_with_parent(parent=parent)

    def run(part: Sequence[tuple[int, Any]]) -> None:
        for i, item in part:
            try:
                reply: tuple = ("ok", i, fn(item))
            except Exception as exc:
                if (stop := interrupts.interrupt_of(exc)) is not None:
                    raise stop from exc  # an interruption Python wrapped: the worker stops
                reply = ("error", i, picklable(exc), traceback.format_exc())
            results.send(reply)

    guarded = interrupts.Guarded(run)
    while True:
        try:
            part = tasks.recv()
        except (EOFError, OSError):  # the driver is gone
            return
        if part is None:
            return
        guarded(part)


def picklable(exc: BaseException) -> BaseException:
    """``exc`` if it survives pickling whole, else a RuntimeError with its type and message."""
    try:
        pickle.loads(pickle.dumps(exc))
        return exc
    except Exception:
        return RuntimeError(f"{type(exc).__name__}: {exc}")


def how_it_ended(exitcode: int | None) -> str:
    """``"killed by SIGKILL"``, ``"exited with status 1"``, ... for a process's exit code."""
    if exitcode is None:
        return "ended"
    if exitcode < 0:
        with contextlib.suppress(ValueError):
            return f"killed by {signal.Signals(-exitcode).name}"
        return f"killed by signal {-exitcode}"
    if exitcode > 128:
        with contextlib.suppress(ValueError):
            return f"ended by {signal.Signals(exitcode - 128).name} (exit status {exitcode})"
    return f"exited with status {exitcode}"


@dataclass
class _Worker:
    process: Any  # a multiprocessing Process of the pool's context
    tasks: Connection  # driver -> worker
    results: Connection  # worker -> driver
    chunk: deque = field(default_factory=deque)  # indices sent and not answered yet, in order


@dataclass
class Pool:
    """``workers`` processes of ``context`` running ``fn`` (see the module docstring)."""

    fn: Callable[[Any], Any]
    context: Any
    workers: int
    running: dict[int, _Worker] = field(default_factory=dict)  # with work, by the reader's fileno
    started: list[_Worker] = field(default_factory=list)

    def _start(self) -> _Worker:
        # a forked worker's parent is this process; a forkserver's child's is the server (which
        # ends with this process)
        parent = os.getpid() if self.context.get_start_method() == "fork" else None
        tasks_r, tasks_w = self.context.Pipe(duplex=False)
        results_r, results_w = self.context.Pipe(duplex=False)
        process = self.context.Process(target=_worker, args=(self.fn, tasks_r, results_w, parent))
        process.start()
        tasks_r.close()
        results_w.close()
        worker = _Worker(process, tasks_w, results_r)
        self.running[results_r.fileno()] = worker
        self.started.append(worker)
        interrupts.track([process.pid])
        return worker

    def map(
        self,
        items: Sequence[Any],
        plan: list[list[int]],
        on_reply: Callable[[int, Any], None],
        on_error: Callable[[int, BaseException], None],
    ) -> None:
        """Run every item of ``plan``'s chunks; ``on_reply(i, result)`` and ``on_error(i, exc)`` as
        they come. Whatever leaves it (an interruption, ``on_error`` raising) stops the workers."""
        queue = deque(plan)
        try:
            for _ in range(min(self.workers, len(queue))):
                self._give(self._start(), queue, items)
            while self.running:
                interrupts.check()
                ready = wait(
                    [w.results for w in self.running.values()]
                    + [w.process.sentinel for w in self.running.values()],
                    WAIT,
                )
                for worker in list(self.running.values()):
                    if worker.process.sentinel in ready:
                        self._lost(worker, queue, items, on_reply, on_error)
                    elif worker.results in ready:
                        if not self._read(worker, on_reply, on_error):
                            worker.process.join(GRACE)  # it is going: its end is read next
                        elif not worker.chunk:
                            self._give(worker, queue, items)
        finally:
            self.stop()

    def _give(self, worker: _Worker, queue: deque, items: Sequence[Any]) -> None:
        """The next chunk to an idle worker, or the end of its work."""
        part = queue.popleft() if queue else None
        with contextlib.suppress(OSError):  # it died meanwhile: its sentinel says so next
            worker.tasks.send(None if part is None else [(i, items[i]) for i in part])
        if part is not None:
            worker.chunk.extend(part)
        else:
            self._retire(worker)

    def _read(self, worker: _Worker, on_reply, on_error) -> bool:
        """One reply of ``worker`` to ``on_reply`` or ``on_error``; False when the worker is gone
        (its sentinel says so next)."""
        try:
            reply = worker.results.recv()
        except (EOFError, OSError):
            return False
        if worker.chunk and worker.chunk[0] == reply[1]:
            worker.chunk.popleft()
        if reply[0] == "ok":
            on_reply(reply[1], reply[2])
        else:
            exc = reply[2]
            exc.add_note(f"in worker process {worker.process.pid}:\n{reply[3]}")
            on_error(reply[1], exc)
        return True

    def _lost(self, worker: _Worker, queue: deque, items, on_reply, on_error) -> None:
        """A worker ended: its replies still in the pipe first; then the item it was running fails
        and the rest of its chunk goes to a new worker."""
        while worker.chunk:
            try:
                if not worker.results.poll() or not self._read(worker, on_reply, on_error):
                    break
            except OSError:
                break
        worker.process.join()
        self._retire(worker)
        if worker.process.exitcode in (128 + signal.SIGINT, -signal.SIGINT):
            raise interrupts.stop_for(signal.SIGINT)
        if worker.chunk:
            lost = worker.chunk.popleft()
            if worker.chunk:
                queue.appendleft(list(worker.chunk))
            on_error(
                lost,
                WorkerLostError(worker.process.pid, how_it_ended(worker.process.exitcode)),
            )
            if queue and len(self.running) < self.workers:
                self._give(self._start(), queue, items)

    def _retire(self, worker: _Worker) -> None:
        self.running.pop(worker.results.fileno(), None)
        interrupts.untrack([worker.process.pid])

    def stop(self) -> None:
        """End every worker: SIGTERM to those still running a chunk (each saves its partial record
        and exits), SIGKILL to whatever is alive after :data:`GRACE` seconds; close the pipes."""
        for w in self.started:
            with contextlib.suppress(OSError):
                w.tasks.send(None)
            if w.chunk and w.process.is_alive():
                with contextlib.suppress(OSError):
                    os.kill(w.process.pid, signal.SIGTERM)
        deadline = time.monotonic() + GRACE
        for w in self.started:
            w.process.join(max(0.0, deadline - time.monotonic()))
            if w.process.is_alive():
                w.process.kill()
                w.process.join()
            self._retire(w)
            w.tasks.close()
            w.results.close()
        self.started.clear()
