"""Which parts the compiled loop can run, and what its cache key covers.

A part runs compiled when it provides a kernel (the contract of :mod:`fesmj.kernel`): a built-in
stage, measurement or stimulator of fesmj, or any pattern or controller class that defines its own
``kernel`` at least as specifically as the method the Python loop would call (a subclass that
overrides ``apply`` or ``law`` without a kernel of its own runs the trial in the Python loop).
:func:`blocker` names the first part that keeps a simulation from the compiled loop.

numba's disk cache (``cache=True``) checks only a compiled function's own source file, not the
helpers it calls in other modules, so the generated block's name carries :func:`source_digest`
(fesmj's own files) and :func:`kernel_digest` (every kernel and every function it calls,
transitively, wherever they live): a changed helper compiles a new block instead of loading stale
machine code.
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import logging
from pathlib import Path

from fesmj.kernel import defined_at, provides_kernel
from fesmj.parts.controller import controller_has_kernel
from fesmj.parts.muscle.pool import Muscle, Pool
from fesmj.parts.muscle.stages import fitness_source, has_kernel
from fesmj.parts.sensors import measurement_has_kernel
from fesmj.parts.stimulator import Stimulator
from fesmj.parts.trajectories import Trajectory
from fesmj.rig.passive import passive_has_kernel


@functools.cache
def source_digest() -> str:
    """A hash of every source file of the fesmj package itself (its layers, not the controllers or
    scenarios, whose kernels :func:`kernel_digest` covers), once per process: the generated block
    calls the engine's helpers, so any change to them compiles new blocks."""
    digest = hashlib.sha256()
    root = Path(__file__).resolve().parent.parent
    for path in sorted(root.rglob("*.py")):
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _called_functions(fn) -> list:
    """The plain Python functions ``fn`` may call: every global name (or ``module.attr``) its code
    and its nested code objects load that resolves to a function (a numba dispatcher counts as its
    Python function)."""
    code_objects, names = [fn.__code__], []
    while code_objects:
        code = code_objects.pop()
        names += code.co_names
        code_objects += [c for c in code.co_consts if hasattr(c, "co_names")]
    found = []
    for name in dict.fromkeys(names):
        value = fn.__globals__.get(name)
        if inspect.ismodule(value):
            found += [
                getattr(value, attr)
                for attr in names
                if inspect.isfunction(getattr(value, attr, None))
            ]
            continue
        value = getattr(value, "py_func", value)
        if inspect.isfunction(value):
            found.append(value)
    return found


def kernel_digest(kernels) -> str:
    """A hash of the source of every kernel and of every function it calls, transitively (numba's
    disk cache checks only a compiled function's own file, so a changed helper in another module
    would otherwise load stale machine code). A function whose source cannot be read (a script run
    with ``python -c``, a notebook) counts by its byte code, builtins and compiled extensions by
    their names; fesmj's own files are in :func:`source_digest`."""
    seen: dict = {}
    todo = list(kernels)
    while todo:
        fn = todo.pop()
        if fn in seen:
            continue
        try:
            text = inspect.getsource(fn)
        except (OSError, TypeError):  # no file (python -c, a notebook): its byte code
            code = getattr(fn, "__code__", None)
            if code is None:
                seen[fn] = f"{fn.__module__}.{fn.__qualname__}"
                continue
            text = repr((code.co_code, code.co_consts, code.co_names))
        seen[fn] = f"{fn.__module__}.{fn.__qualname__}\n{text}"
        todo += _called_functions(fn)
    text = "".join(sorted(seen.values()))
    return hashlib.sha256(text.encode()).hexdigest()


def pattern_has_kernel(pattern) -> bool:
    """Whether a stimulation pattern runs compiled: a direct one (channels take their signals) that
    does not override ``apply``, or one whose class gives ``kernel`` and ``kernel_params`` at least
    as specifically as ``apply`` (:func:`fesmj.kernel.provides_kernel`)."""
    if pattern.direct and defined_at(pattern, "direct") <= defined_at(pattern, "apply"):
        return True
    return callable(getattr(pattern, "kernel_params", None)) and provides_kernel(pattern, "apply")


def reference_of(c) -> Trajectory | None | bool:
    """A controller's reference trajectory, None if it has none, False if it is something else."""
    ra = c.reference_at
    owner = getattr(ra, "__self__", None)
    if isinstance(owner, Trajectory):
        return owner if type(owner).__call__ is Trajectory.__call__ and owner._grid else False
    return None if owner is c and ra(0.0) is None else False


def _overrides(obj, base: type, *methods: str) -> str | None:
    """The first of ``methods`` that ``obj`` (which must be a ``base``) overrides, ``"type"`` when
    it is no ``base`` at all, else None: the compiled loop runs ``base``'s behaviour, so a subclass
    changing what these methods do runs in the Python loop."""
    if not isinstance(obj, base):
        return "type"
    return next((m for m in methods if getattr(type(obj), m) is not getattr(base, m)), None)


def blocker(sim) -> str | None:
    """What keeps ``sim`` from the compiled loop (a part without a kernel), or None."""
    if _overrides(sim.stimulator, Stimulator, "due", "deliver", "bind", "reset"):
        return (
            f"the stimulator ({type(sim.stimulator).__name__}) changes the built-in one's pulses "
            "(due, deliver, bind or reset)"
        )
    pattern = sim.pattern
    if not pattern_has_kernel(pattern):
        return f"the pattern {type(sim.pattern).__name__} has no kernel"
    for name, c in sim.stack.entries:
        kind = type(c)
        if not controller_has_kernel(c):
            return f"controller '{name}' ({kind.__name__}) has no kernel"
        if reference_of(c) is False:
            return (
                f"controller '{name}' ({kind.__name__}) has a reference without a trajectory kernel"
            )
    for i, fn, _ in sim.plan.measurements:
        if not measurement_has_kernel(fn):
            return (
                f"the measurement model of sensor '{sim.rig.sensor_names[i]}' "
                f"({type(fn).__name__}) has no kernel"
            )
    for mu in sim.muscles:
        if _overrides(mu, Muscle, "bind", "stimulate", "reset", "configure"):
            return (
                f"muscle '{mu.name}' ({type(mu).__name__}) changes how a Muscle sums its pools "
                "(bind, stimulate, reset or configure)"
            )
        for stage in ("force_length", "force_velocity"):
            if not has_kernel(getattr(mu, stage)):
                return (
                    f"muscle '{mu.name}' {stage} "
                    f"({type(getattr(mu, stage)).__name__}) has no kernel"
                )
        for i, pool in enumerate(mu.pools):
            if _overrides(pool, Pool, "stimulate", "stage_calls", "bind", "reset"):
                return (
                    f"muscle '{mu.name}' pool {i} ({type(pool).__name__}) changes how a Pool runs "
                    "its stages (stimulate, stage_calls, bind or reset)"
                )
            for stage, part in pool.parts().items():
                if not has_kernel(part):
                    return (
                        f"muscle '{mu.name}' pool {i} {stage} ({type(part).__name__}) has no kernel"
                    )
            if getattr(pool.activation, "fatigue_coupled", False) and not fitness_source(pool):
                return (
                    f"muscle '{mu.name}' pool {i} activation ({type(pool.activation).__name__}) "
                    f"reads the fitness of a fatigue stage ({type(pool.fatigue).__name__}) that "
                    "keeps it outside its first state"
                )
    for (_, _, fn), name in zip(sim.plan.passive, sim.plan.passive_names, strict=True):
        if not passive_has_kernel(fn):
            return f"the passive moment of joint '{name}' ({type(fn).__name__}) has no kernel"
    return None


#: what the Python loop costs and how to avoid it, said with the first notice of a process
PYTHON_LOOP_COST = (
    "the Python loop takes about 3-4x as long as the compiled one (2.7-3.9x on the three rigs, "
    "README 'Performance'); to run it compiled give the part a kernel: a controller written with "
    "fesmj.control_law (docs/controllers.md), any other part by the contract of fesmj/kernel.py"
)
_NOTICED: set[str] = set()  # the reasons already said in this process (and its forked workers)
_PENDING: list[str] = []  # notices of a run with fesmj's log disabled (a pool's silent probe)


def notice_python_loop(sim, why: str) -> None:
    """Keep ``running the Python step loop: <why>`` in the trial's warnings (its record's
    ``meta``) and log it once per process, with :data:`PYTHON_LOOP_COST` the first time: a run
    of many trials, or a pool's workers forked from its driver, says it once. While fesmj's
    logger is disabled (the driver's probe trial before it forks its workers) the notice waits
    for :func:`say_pending_notices`."""
    message = f"running the Python step loop: {why}"
    if message not in sim.warnings:
        sim.warnings.append(message)
    if why not in _NOTICED:
        first = not _NOTICED
        _NOTICED.add(why)
        text = message + (f" ({PYTHON_LOOP_COST}; said once per run)" if first else "")
        logger = logging.getLogger("fesmj")
        if logger.disabled:
            _PENDING.append(text)
        else:
            logger.warning("%s", text)


def say_pending_notices() -> None:
    """Log the notices held while fesmj's logger was disabled (:func:`notice_python_loop`)."""
    logger = logging.getLogger("fesmj")
    while _PENDING and not logger.disabled:
        logger.warning("%s", _PENDING.pop(0))
