"""Executors: run independent jobs serially, on a pool of processes, or on a Ray cluster.

An executor maps a module-level function over picklable items and returns the results in order:
``executor.map(fn, items, progress=None, on_result=None, on_error=None)``; ``on_result(i, result)``
sees each result as it arrives (so a caller keeps what finished if the run is interrupted). Trials
are pure functions of their specs (:mod:`fesmj.experiment.trial`), so every backend gives the same
results, bit for bit (tested).

* :class:`SerialExecutor`: in this process (the only choice with a live Rerun viewer).
* :class:`ProcessExecutor`: ``workers`` processes (:mod:`fesmj.experiment.pool`), forked from this
  one after it has imported fesmj's components and run the first trial's first 0.1 s
  (:func:`fesmj.experiment.trial.prepare`: the compiled loop loaded), so a worker imports and
  loads nothing itself (in a process that has started Ray: a fork server, :func:`start_method`);
  alive for the whole map; items go out in chunks, results come back one by one.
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

A job that raises, or whose worker process dies, goes to ``on_error(i, exc)`` when the caller gives
one (the map goes on; ``on_error`` may raise to stop it; a dead worker is
:class:`~fesmj.errors.WorkerLostError`); without it the first failure stops the map and is raised.
A local Ray instance listens on the loopback only (:func:`loopback_ray`).
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import signal
import sys
import tempfile
import time
import traceback
from collections.abc import Callable, Sequence
from typing import Any

from fesmj import interrupts
from fesmj.errors import ParameterError, WorkerLostError
from fesmj.experiment.pool import GRACE, WAIT, Pool, picklable

log = logging.getLogger("fesmj")

BACKENDS = ("serial", "process", "ray")

Progress = Callable[[int, int], None] | None
OnResult = Callable[[int, Any], None] | None
OnError = Callable[[int, BaseException], None] | None


class SerialExecutor:
    name = "serial"
    workers = 1

    def map(
        self,
        fn: Callable[[Any], Any],
        items: Sequence[Any],
        progress: Progress = None,
        on_result: OnResult = None,
        on_error: OnError = None,
    ) -> list[Any]:
        out: list[Any] = [None] * len(items)
        for i, item in enumerate(items):
            interrupts.check()
            try:
                out[i] = fn(item)
            except Exception as exc:
                if (stop := interrupts.interrupt_of(exc)) is not None:
                    raise stop from exc  # an interruption Python wrapped: not a failed item
                if on_error is None:
                    raise
                on_error(i, exc)
            else:
                if on_result is not None:
                    on_result(i, out[i])
            if progress is not None:
                progress(i + 1, len(items))
        return out


def start_method() -> str:
    """How the process executor starts its workers: ``fork`` (each inherits this process's imports
    and its warm compiled loop, :func:`fesmj.experiment.trial.prepare`, and a script needs no
    ``if __name__ == "__main__":``), unless this process is the driver of a Ray instance: Ray's gRPC
    threads do not survive a fork (a forked worker died with SIGSEGV in gRPC's thread pool), so then
    ``forkserver`` (workers forked from a clean server process; they load the compiled loop once
    each, and a script must guard its top level with ``if __name__ == "__main__":``)."""
    ray = sys.modules.get("ray")
    initialized = getattr(ray, "is_initialized", None)
    return "forkserver" if callable(initialized) and initialized() else "fork"


class ProcessExecutor:
    """Worker processes (:mod:`fesmj.experiment.pool`; started by :func:`start_method`). Beyond
    ``per_worker`` items per worker, the items go out in chunks (strided: :func:`chunks`), one chunk
    at a time to whichever worker is idle; every worker sends each result back as soon as it has
    it, so the driver sees results one by one, and a worker finishing a trial takes the next from
    its chunk without waiting for the driver (with one task per trial it waits for the driver to
    hand it the next, a few ms on a loaded machine). A worker that dies fails the item it was
    running, not the map (with ``on_error``)."""

    name = "process"
    per_worker = 4

    def __init__(self, workers: int | None = None, jobs: int | None = None):
        self.workers = _workers(workers, jobs)

    def map(self, fn, items, progress=None, on_result=None, on_error=None):
        if len(items) <= 1 or self.workers == 1:
            return SerialExecutor().map(fn, items, progress, on_result, on_error)
        method = start_method()
        if method == "fork":
            from fesmj.experiment.registry import preload
            from fesmj.experiment.trial import prepare

            # the registry's modules, imported once here, are inherited by every forked worker,
            # and so is the compiled loop of the first trial's structure
            preload()
            prepare(items)
        workers = min(self.workers, len(items))
        out: list[Any] = [None] * len(items)
        done = 0

        def reply(i: int, result: Any) -> None:
            nonlocal done
            out[i] = result
            done += 1
            if on_result is not None:
                on_result(i, result)
            if progress is not None:
                progress(done, len(items))

        def failed(i: int, exc: BaseException) -> None:
            nonlocal done
            if on_error is None:
                raise exc
            done += 1
            on_error(i, exc)
            if progress is not None:
                progress(done, len(items))

        pool = Pool(fn, multiprocessing.get_context(method), workers)
        pool.map(items, chunks(len(items), workers, self.per_worker), reply, failed)
        return out


def fesmj_environment() -> dict[str, str]:
    """fesmj's environment variables (``FESMJ_LOOP``, ``FESMJ_COMPILED_CACHE``, ...) as they are
    now."""
    return {k: v for k, v in os.environ.items() if k.startswith("FESMJ_")}


def _ray_chunk(fn, folder: str, c: int, items: Sequence[Any], env: dict[str, str]):
    """``fn(item)`` for each of ``items`` in one Ray task that yields each result as it is done
    (``("ok", result)``, or ``("error", exception, traceback text)`` for an item that raised; a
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
            try:
                yield ("ok", guarded(item))
            except Exception as exc:  # this item failed: the chunk goes on
                yield ("error", picklable(exc), traceback.format_exc())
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


LOOPBACK = "127.0.0.1"
#: Ray's switch for a node that stays on this machine (its name is about Windows and macOS, where
#: it is off by default): off, every process of a local instance (GCS, raylet, object manager,
#: workers, runtime-env agent) listens on the loopback address, not on every interface.
RAY_LOCAL_ONLY = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"


@contextlib.contextmanager
def loopback_ray():
    """Within it, a local Ray instance started by ``ray.init`` binds every server to 127.0.0.1
    (Ray has no authentication: anyone who reaches a port of it runs code as this user). Ray reads
    :data:`RAY_LOCAL_ONLY` when it is first imported, so the value it read is set too while the
    block runs (``ray._private.ray_constants.ENABLE_RAY_CLUSTER``), then both are restored, so a
    later ``--address`` connection from this process is not bound to the loopback."""
    import ray._private.ray_constants as constants

    before_env, before_flag = os.environ.get(RAY_LOCAL_ONLY), constants.ENABLE_RAY_CLUSTER
    os.environ[RAY_LOCAL_ONLY] = "0"  # inherited by the processes ray.init starts
    constants.ENABLE_RAY_CLUSTER = False
    try:
        yield
    finally:
        constants.ENABLE_RAY_CLUSTER = before_flag
        if before_env is None:
            os.environ.pop(RAY_LOCAL_ONLY, None)
        else:
            os.environ[RAY_LOCAL_ONLY] = before_env


class RayExecutor:
    name = "ray"
    per_cpu = 4  #: tasks per CPU of the cluster when there are more items (see :func:`chunks`)

    def __init__(
        self, workers: int | None = None, address: str | None = None, jobs: int | None = None
    ):
        try:
            import ray
        except ImportError:
            raise ParameterError(
                "executor", "ray", "installed Ray: pip install 'fesmj[ray]'"
            ) from None
        self.ray, self.address = ray, address
        self.workers = _workers(workers, jobs)
        self.started = not ray.is_initialized()
        if self.started:
            if address:
                ray.init(address=address, include_dashboard=False, log_to_driver=False)
            else:
                with loopback_ray():
                    ray.init(
                        num_cpus=self.workers,
                        include_dashboard=False,
                        log_to_driver=False,
                        _node_ip_address=LOOPBACK,
                    )
            interrupts.reclaim()

    def cpus(self) -> int:
        """CPUs of the instance or cluster (``workers`` for a local instance this executor
        started)."""
        try:
            return max(1, int(self.ray.cluster_resources().get("CPU", self.workers)))
        except Exception:  # an old or partial Ray: fall back on the requested workers
            return self.workers

    def map(self, fn, items, progress=None, on_result=None, on_error=None):
        if not items:
            return []
        with tempfile.TemporaryDirectory(prefix="fesmj-ray-") as folder:
            run = _RayMap(self.ray, fn, items, folder, on_result, on_error, progress)
            try:
                for part in chunks(len(items), self.cpus(), self.per_cpu):
                    run.submit(part)
                run.wait()
            except BaseException:
                self._stop(run.unfinished(), folder)
                raise
            return run.out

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


class _RayMap:
    """One :meth:`RayExecutor.map`: its chunks as streaming tasks (:func:`_ray_chunk`), their
    results as they come. A task whose worker process died fails the item it was running
    (:class:`~fesmj.errors.WorkerLostError`) and the rest of its chunk goes out as a new task."""

    def __init__(self, ray, fn, items, folder, on_result, on_error, progress):
        self.ray, self.fn, self.items, self.folder = ray, fn, items, folder
        self.on_result, self.on_error, self.progress = on_result, on_error, progress
        self.task = ray.remote(num_cpus=1, max_retries=0, num_returns="streaming")(_ray_chunk)
        self.env = fesmj_environment()  # e.g. FESMJ_LOOP (--loop), as now, on every node's workers
        self.plan: list[list[int]] = []
        self.given: list[int] = []  # results received per chunk
        self.chunk_of: dict[Any, int] = {}
        self.pending: list[Any] = []
        self.out: list[Any] = [None] * len(items)
        self.done = 0

    def submit(self, part: list[int]) -> None:
        c = len(self.plan)
        self.plan.append(part)
        self.given.append(0)
        gen = self.task.remote(self.fn, self.folder, c, [self.items[i] for i in part], self.env)
        self.chunk_of[gen] = c
        self.pending.append(gen)

    def unfinished(self) -> list[int]:
        return [c for c, part in enumerate(self.plan) if self.given[c] < len(part)]

    def wait(self) -> None:
        while self.pending:
            interrupts.check()
            # a signal inside Ray's C++ wait came out as SystemExit(1): raise it here instead
            with interrupts.deferred():
                ready, self.pending = self.ray.wait(self.pending, num_returns=1, timeout=WAIT)
            for gen in ready:
                self._next(gen)

    def _next(self, gen) -> None:
        c = self.chunk_of[gen]
        i = self.plan[c][self.given[c]] if self.given[c] < len(self.plan[c]) else -1
        try:
            reply = self.ray.get(next(gen))
        except StopIteration:
            return
        except self.ray.exceptions.RayError as exc:  # its worker process died
            rest = self.plan[c][self.given[c] + 1 :]
            self.given[c] = len(self.plan[c])
            self._count()
            self._failed(i, WorkerLostError(self._pid(c), f"lost ({type(exc).__name__})"))
            if rest:
                self.submit(rest)
            return
        self.pending.append(gen)
        self.given[c] += 1
        self._count()
        if reply[0] == "ok":
            self.out[i] = reply[1]
            if self.on_result is not None:
                self.on_result(i, reply[1])
        else:
            reply[1].add_note(f"in a Ray worker:\n{reply[2]}")
            self._failed(i, reply[1])

    def _count(self) -> None:
        self.done += 1
        if self.progress is not None:
            self.progress(self.done, len(self.items))

    def _failed(self, i: int, exc: BaseException) -> None:
        if self.on_error is None:
            raise exc
        self.on_error(i, exc)

    def _pid(self, c: int) -> int | None:
        try:
            with open(os.path.join(self.folder, f"{c}.pid")) as f:
                return int(f.read())
        except (OSError, ValueError):
            return None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except OSError:
        return False
    return True


#: At most this many workers per core (``--workers`` above it is capped, with a warning: a typo such
#: as ``--workers 100000`` would otherwise fork a process per job and thrash the machine).
WORKERS_PER_CORE = 4


def _workers(workers: int | None, jobs: int | None = None) -> int:
    """The number of workers: ``workers`` (None: ``$FESMJ_WORKERS`` or the cores), capped at
    :data:`WORKERS_PER_CORE` times the cores and at ``jobs`` (when given), saying so when it
    changes what was asked beyond the cores."""
    cores = os.cpu_count() or 1
    if workers is None:
        return max(1, min(cores, int(os.environ.get("FESMJ_WORKERS", cores)), jobs or cores))
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ParameterError("workers", workers, "an integer >= 1")
    most = WORKERS_PER_CORE * cores
    if workers > most:
        log.warning(
            "--workers %d is more than %d per core on this machine of %d cores: using %d",
            workers,
            WORKERS_PER_CORE,
            cores,
            most,
        )
        workers = most
    if jobs is not None and 0 < jobs < workers:
        if workers > cores:  # (fewer workers than cores need no word: they were never started)
            log.warning(
                "--workers %d is more than the %d jobs to run: using %d", workers, jobs, jobs
            )
        workers = jobs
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


def make_executor(
    kind: str = "process",
    workers: int | None = None,
    address: str | None = None,
    jobs: int | None = None,
):
    """The executor named ``kind`` (one of :data:`BACKENDS`); ``jobs``, when known, caps the
    workers (:func:`_workers`)."""
    if kind == "serial":
        return SerialExecutor()
    if kind == "process":
        return ProcessExecutor(workers, jobs)
    if kind == "ray":
        return RayExecutor(workers, address, jobs)
    raise ParameterError("executor", kind, " | ".join(BACKENDS))
