"""Executors: run independent jobs serially, on a pool of processes, or on a Ray cluster.

An executor maps a module-level function over picklable items and returns the results in order:
``executor.map(fn, items, progress=None, on_result=None)``; ``on_result(i, result)`` sees each
result as it arrives (so a caller keeps what finished if the run is interrupted). Trials are pure
functions of their specs (:mod:`fesmj.experiment.trial`), so every backend gives the same results,
bit for bit (tested).

* :class:`SerialExecutor`: in this process (the only choice with a live Rerun viewer).
* :class:`ProcessExecutor`: ``concurrent.futures.ProcessPoolExecutor`` with ``workers`` processes,
  forked from this one after it has imported fesmj's components and run the first trial's first
  0.1 s (:func:`fesmj.experiment.trial.prepare`: the compiled loop loaded), so a worker imports and
  loads nothing itself; alive for the whole map; items go out in chunks, results come back one by
  one.
* :class:`RayExecutor`: Ray tasks (``pip install fesmj[ray]``): ``ray.init()`` starts a local
  instance with ``workers`` CPUs unless ``address`` names a running cluster (``ray start --head``
  on one machine, ``ray start --address HEAD:6379`` on the others, then ``--address HEAD:6379`` or
  ``auto`` here). Beyond four items per CPU of the cluster the items go out in chunks (four
  streaming tasks per CPU, each yielding its results one by one: :func:`chunks`), so Ray's
  per-task cost is paid per chunk, not per trial (the gap between a worker's trials went from
  2.5-5 ms to 0.5-0.8 ms here).

Measured with ``benchmarks/bench_sweep.py`` (README, "Performance").

Interrupted (SIGINT, SIGTERM: :mod:`fesmj.interrupts`, or any exception), an executor stops: jobs
not started are cancelled, running ones are told to stop (they save partial records) and given
:data:`GRACE` seconds, then killed; no worker is left behind. The exception then propagates.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import signal
import tempfile
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any, cast

from fesmj import interrupts
from fesmj.errors import ParameterError

log = logging.getLogger("fesmj")

BACKENDS = ("serial", "process", "ray")
GRACE = 5.0  #: s a stopped worker gets to save its partial record before it is killed
WAIT = (
    0.25  #: s between the driver's checks for a signal or a failed job while it waits for results
)

Progress = Callable[[int, int], None] | None
OnResult = Callable[[int, Any], None] | None


class SerialExecutor:
    name = "serial"
    workers = 1

    def map(
        self,
        fn: Callable[[Any], Any],
        items: Sequence[Any],
        progress: Progress = None,
        on_result: OnResult = None,
    ) -> list[Any]:
        out = []
        for i, item in enumerate(items):
            interrupts.check()
            out.append(fn(item))
            if on_result is not None:
                on_result(i, out[-1])
            if progress is not None:
                progress(i + 1, len(items))
        return out


class ProcessExecutor:
    """Forked worker processes. Beyond ``per_worker`` items per worker, the items go out in chunks
    (``per_worker`` tasks per worker, strided: :func:`chunks`); every worker sends each result back
    through one pipe as soon as it has it, so the driver sees results one by one as before, and a
    worker finishing a trial takes the next from its chunk without waiting for the driver (with one
    task per trial it waits for the driver to hand it the next, a few ms on a loaded machine)."""

    name = "process"
    per_worker = 4

    def __init__(self, workers: int | None = None):
        self.workers = _workers(workers)

    def map(self, fn, items, progress=None, on_result=None):
        if len(items) <= 1 or self.workers == 1:
            return SerialExecutor().map(fn, items, progress, on_result)
        from fesmj.experiment.registry import preload
        from fesmj.experiment.trial import prepare

        # the registry's modules, imported once here, are inherited by every forked worker, and so
        # is the compiled loop of the first trial's structure
        preload()
        prepare(items)
        context = multiprocessing.get_context("fork")
        reader, writer = context.Pipe(duplex=False)
        lock = context.Lock()
        workers = min(self.workers, len(items))
        out: list[Any] = [None] * len(items)
        pool = ProcessPoolExecutor(
            workers, mp_context=context, initializer=_pool_init, initargs=(writer, lock)
        )
        futures = [
            pool.submit(_pool_chunk, fn, [(i, items[i]) for i in part])
            for part in chunks(len(items), workers, self.per_worker)
        ]
        pids = list(pool._processes)  # the pool's processes (no public accessor)
        interrupts.track(pids)
        try:
            done = 0
            while done < len(items):
                interrupts.check()
                for future in futures:  # a job that raised (or a worker that died) stops the map
                    if future.done() and not future.cancelled() and future.exception() is not None:
                        raise cast(BaseException, future.exception())  # not None: checked
                if not reader.poll(WAIT):
                    continue
                i, out[i] = reader.recv()
                done += 1
                if on_result is not None:
                    on_result(i, out[i])
                if progress is not None:
                    progress(done, len(items))
            for future in futures:
                future.result()
            pool.shutdown(wait=True)  # (10-20 ms; not waiting would leave the pool's thread running
        except BaseException:  # while a later map forks its workers)
            _stop_pool(pool)
            raise
        finally:
            interrupts.untrack(pids)
            reader.close()
            writer.close()
        return out


_RESULTS: tuple[Any, Any] | None = None  #: in a pool worker: the pipe's sending end and its lock


def _pool_init(writer, lock) -> None:
    global _RESULTS
    _RESULTS = (writer, lock)
    interrupts.worker_init()


def _pool_chunk(fn, part: Sequence[tuple[int, Any]]) -> None:
    """In a pool worker: ``fn(item)`` for each ``(i, item)`` of ``part``, each ``(i, result)`` sent
    to the driver when it is done (a synchronous write: it is in the pipe before the next trial
    starts, so an interruption cannot lose it). An interruption ends the worker
    (:class:`~fesmj.interrupts.Guarded`)."""
    assert _RESULTS is not None  # set by _pool_init, the initializer of every pool worker
    writer, lock = _RESULTS

    def run() -> None:
        for i, item in part:
            result = fn(item)
            with lock:
                writer.send((i, result))

    interrupts.Guarded(lambda _: run())(None)


def _stop_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel the jobs not started, SIGTERM every worker (each saves its partial record and exits),
    SIGKILL whatever is still alive after :data:`GRACE` seconds."""
    workers = list(pool._processes.values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in workers:
        if p.is_alive():
            assert p.pid is not None  # a started process has its pid
            os.kill(p.pid, signal.SIGTERM)
    deadline = time.monotonic() + GRACE
    for p in workers:
        p.join(max(0.0, deadline - time.monotonic()))
        if p.is_alive():
            p.kill()
            p.join()


def fesmj_environment() -> dict[str, str]:
    """fesmj's environment variables (``FESMJ_LOOP``, ``FESMJ_COMPILED_CACHE``, ...) as they are
    now."""
    return {k: v for k, v in os.environ.items() if k.startswith("FESMJ_")}


def _ray_chunk(fn, folder: str, c: int, items: Sequence[Any], env: dict[str, str]):
    """``fn(item)`` for each of ``items`` in one Ray task that yields each result as it is done (a
    streaming generator task: the driver sees every result at once, as with one task per item, but
    pays Ray's scheduling of a task once per chunk). It can be stopped like a process-pool worker:
    it writes its process id to ``folder/<c>.pid`` and, for the task's duration, lets SIGTERM and
    SIGINT raise :class:`~fesmj.interrupts.Interrupted` (the trial saves its partial record, the
    worker exits). The driver signals these processes itself, because Ray's own ``ray.cancel`` races
    with tasks that are finishing and can crash the driver (a known Ray check failure, "Tried to
    complete task that was not pending", seen here with Ray 2.61). ``env``: the driver's fesmj
    environment variables at the map, in force for the chunk (a worker process outlives maps with
    different ``--loop``)."""
    with open(os.path.join(folder, f"{c}.pid"), "w") as f:
        f.write(str(os.getpid()))
    try:
        previous = {s: signal.getsignal(s) for s in interrupts.SIGNALS}
        interrupts.worker_init()
    except ValueError:  # not the main thread: no handlers, the driver's shutdown stops it
        previous = {}
    before = fesmj_environment()
    for k in before:
        del os.environ[k]
    os.environ.update(env)
    try:
        guarded = interrupts.Guarded(fn)
        for item in items:
            yield guarded(item)
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
        for k in fesmj_environment():
            del os.environ[k]
        os.environ.update(before)


def chunks(n: int, cpus: int, per_cpu: int = 4) -> list[list[int]]:
    """Item indices of the tasks (Ray's, or the process pool's) for ``n`` items on ``cpus`` CPUs or
    workers: one item per task up to ``per_cpu`` tasks per CPU, beyond that ``per_cpu x cpus``
    tasks, each taking every ``per_cpu x cpus``-th item (strided, so a grid whose trials grow along
    one axis stays balanced)."""
    tasks = max(1, min(n, per_cpu * max(1, cpus)))
    return [list(range(c, n, tasks)) for c in range(tasks)]


class RayExecutor:
    name = "ray"
    per_cpu = 4  #: tasks per CPU of the cluster when there are more items (see :func:`chunks`)

    def __init__(self, workers: int | None = None, address: str | None = None):
        try:
            import ray
        except ImportError:
            raise ParameterError(
                "executor", "ray", "installed Ray: pip install 'fesmj[ray]'"
            ) from None
        self.ray, self.address = ray, address
        self.workers = _workers(workers)
        self.started = not ray.is_initialized()
        if self.started:
            kwargs: dict[str, Any] = {"address": address} if address else {"num_cpus": self.workers}
            ray.init(include_dashboard=False, log_to_driver=False, **kwargs)
            interrupts.reclaim()

    def cpus(self) -> int:
        """CPUs of the instance or cluster (``workers`` for a local instance this executor
        started)."""
        try:
            return max(1, int(self.ray.cluster_resources().get("CPU", self.workers)))
        except Exception:  # an old or partial Ray: fall back on the requested workers
            return self.workers

    def map(self, fn, items, progress=None, on_result=None):
        ray = self.ray
        if not items:
            return []
        with tempfile.TemporaryDirectory(prefix="fesmj-ray-") as folder:
            task = ray.remote(num_cpus=1, max_retries=0, num_returns="streaming")(_ray_chunk)
            plan = chunks(len(items), self.cpus(), self.per_cpu)
            env = (
                fesmj_environment()
            )  # e.g. FESMJ_LOOP (--loop), as it is now, on every node's workers
            gens = [
                task.remote(fn, folder, c, [items[i] for i in part], env)
                for c, part in enumerate(plan)
            ]
            chunk_of = {g: c for c, g in enumerate(gens)}
            given = [0] * len(plan)  # results received per chunk
            out: list[Any] = [None] * len(items)
            pending, done = list(gens), 0
            try:
                while pending:
                    interrupts.check()
                    with (
                        interrupts.deferred()
                    ):  # a signal inside Ray's C++ wait came out as SystemExit(1):
                        ready, pending = ray.wait(
                            pending, num_returns=1, timeout=WAIT
                        )  # raise it here
                    for gen in ready:
                        c = chunk_of[gen]
                        try:
                            ref = next(gen)
                        except StopIteration:
                            continue
                        pending.append(gen)
                        i = plan[c][given[c]]
                        out[i] = ray.get(ref)
                        given[c] += 1
                        done += 1
                        if on_result is not None:
                            on_result(i, out[i])
                        if progress is not None:
                            progress(done, len(items))
            except BaseException:
                self._stop([c for c in range(len(plan)) if given[c] < len(plan[c])], folder)
                raise
        return out

    def _stop(self, unfinished: list[int], folder: str) -> None:
        """SIGTERM to the processes running unfinished tasks on this machine (each saves its partial
        record and exits), up to :data:`GRACE` s for them, then shut a local instance down (tasks on
        other machines of a cluster end when the driver disconnects, without a partial record)."""
        pids = []
        for c in unfinished:
            try:
                with open(os.path.join(folder, f"{c}.pid")) as f:
                    pids.append(int(f.read()))
            except (OSError, ValueError):
                continue
        for pid in pids:
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGTERM)
        deadline = time.monotonic() + GRACE
        while any(_alive(p) for p in pids) and time.monotonic() < deadline:
            time.sleep(0.05)
        for pid in pids:
            if _alive(pid):
                with contextlib.suppress(OSError):
                    os.kill(pid, signal.SIGKILL)
        if self.started:
            try:
                self.ray.shutdown()
            except Exception as exc:  # e.g. a group signal already stopped Ray's own processes
                log.warning("ray.shutdown failed (%s: %s)", type(exc).__name__, exc)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except OSError:
        return False
    return True


def _workers(workers: int | None) -> int:
    if workers is None:
        return max(
            1, min(os.cpu_count() or 1, int(os.environ.get("FESMJ_WORKERS", os.cpu_count() or 1)))
        )
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ParameterError("workers", workers, "an integer >= 1")
    return workers


@contextlib.contextmanager
def loop_environment(loop: str | None):
    """Within it, every :class:`Simulation` built without an explicit ``loop`` uses ``loop`` (None:
    unchanged), in this process and in the executors' workers (through ``FESMJ_LOOP``, which forked
    workers inherit and the Ray executor passes on); the previous value is restored after."""
    if loop is None:
        yield
        return
    from fesmj.engine.compiled import check_loop

    before = os.environ.get("FESMJ_LOOP")
    os.environ["FESMJ_LOOP"] = check_loop(loop)
    try:
        yield
    finally:
        if before is None:
            os.environ.pop("FESMJ_LOOP", None)
        else:
            os.environ["FESMJ_LOOP"] = before


def make_executor(kind: str = "process", workers: int | None = None, address: str | None = None):
    """The executor named ``kind`` (one of :data:`BACKENDS`)."""
    if kind == "serial":
        return SerialExecutor()
    if kind == "process":
        return ProcessExecutor(workers)
    if kind == "ray":
        return RayExecutor(workers, address)
    raise ParameterError("executor", kind, " | ".join(BACKENDS))
