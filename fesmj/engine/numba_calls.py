"""numba's side of the compiled loop (:mod:`fesmj.engine.compiled`): kernels compiled with the
helpers they call, ``math.fsum`` taught to numba, MuJoCo's C functions called from numba code
(:func:`mujoco_call`) and the generated block loaded from its cache file (:func:`load_block`).
numba and llvmlite are imported on first use, not with this module's import.
"""

from __future__ import annotations

import importlib.util
import math
import types
from typing import Any

import numpy as np

_JITTED: dict[Any, Any] = {}
_BLOCKS: dict[Any, Any] = {}  # source hash -> compiled block function (this process)


def jit(fn):
    """``numba.njit`` of a kernel, the plain functions it calls registered with ``register_jitable``
    (kernels and modules unchanged). Not cached on their own (numba would check only each kernel's
    own file, not its helpers' in other modules): the block's cache holds their machine code."""
    if fn not in _JITTED:
        import numba

        _install_fsum()
        _register_helpers(fn, set())
        _JITTED[fn] = numba.njit(fn)
    return _JITTED[fn]


def njit_cached(fn):
    """``numba.njit(cache=True)`` of ``fn``, the plain functions it calls registered with
    ``register_jitable`` as for :func:`jit` (a module-level function whose helpers do not change
    within a fesmj version: numba's disk cache checks ``fn``'s own file only)."""
    import numba

    _install_fsum()
    _register_helpers(fn, set())
    return numba.njit(cache=True)(fn)


def _register_helpers(fn, seen: set) -> None:
    from numba.extending import register_jitable

    for name in fn.__code__.co_names:
        obj = fn.__globals__.get(name)
        if isinstance(obj, types.FunctionType) and obj is not fn and obj not in seen:
            seen.add(obj)
            _register_helpers(obj, seen)
            if obj not in _JITTED.setdefault("helpers", set()):
                register_jitable(obj)
                _JITTED["helpers"].add(obj)


def exact_sum(a) -> float:
    """The correctly rounded sum of the finite floats ``a``: CPython's ``math.fsum`` algorithm
    (Shewchuk's partials with its half-even correction), so numba code gets the same number."""
    partials = np.empty(len(a) + 1)
    n = 0
    for v in a:
        x, i = v, 0
        for j in range(n):
            y = partials[j]
            if abs(x) < abs(y):
                x, y = y, x
            hi = x + y
            lo = y - (hi - x)
            if lo != 0.0:
                partials[i] = lo
                i += 1
            x = hi
        n = i
        if x != 0.0:
            partials[n] = x
            n += 1
    if n == 0:
        return 0.0
    n -= 1
    hi, lo = partials[n], 0.0
    while n > 0:
        x = hi
        n -= 1
        y = partials[n]
        hi = x + y
        lo = y - (hi - x)
        if lo != 0.0:
            break
    if n > 0 and ((lo < 0.0 and partials[n - 1] < 0.0) or (lo > 0.0 and partials[n - 1] > 0.0)):
        y = lo * 2.0
        x = hi + y
        if y == x - hi:
            hi = x
    return hi


def _install_fsum() -> None:
    """Teach numba ``math.fsum`` of a float64 array (kernels re-sum ring buffers exactly with
    it)."""
    if "fsum" in _JITTED:
        return
    from numba import types as nt
    from numba.extending import overload, register_jitable

    exact = register_jitable(exact_sum)

    @overload(math.fsum)
    def _fsum(a):
        if isinstance(a, nt.Array):
            return lambda a: exact(a)

    _JITTED["fsum"] = _fsum


def _load_libmujoco() -> None:
    """Load ``libmujoco`` (the shared library of the ``mujoco`` package) into LLVM's symbol table,
    once per process, so machine code calling its C functions links (and loads from numba's
    cache)."""
    if "libmujoco" not in _JITTED:
        import glob
        import os

        import llvmlite.binding as llvm
        import mujoco

        folder = os.path.dirname(mujoco.__file__)
        llvm.load_library_permanently(sorted(glob.glob(os.path.join(folder, "libmujoco.so*")))[0])
        _JITTED["libmujoco"] = True


def mujoco_call(name: str):
    """A numba intrinsic ``name(model_address, data_address)`` that calls MuJoCo's C function
    ``void name(const mjModel* m, mjData* d)`` directly (``mj_step``, ``mj_step1``,
    ``mj_kinematics``, ``mj_tendon``, ...: any function of MuJoCo's API with that signature,
    https://mujoco.readthedocs.io/en/stable/APIreference/APIfunctions.html). Pass
    ``model._address`` and ``data._address`` of the ``mujoco.MjModel`` / ``mujoco.MjData``; the
    objects must outlive the call. Usable in ``numba.njit(cache=True)`` functions: the call is an
    LLVM declaration of the C symbol, resolved against ``libmujoco`` (loaded here) when the
    machine code is linked or loaded. One intrinsic per name and process."""
    key = ("call", name)
    if key not in _JITTED:
        from llvmlite import ir
        from numba import types as nt
        from numba.core import cgutils
        from numba.extending import intrinsic

        _load_libmujoco()

        @intrinsic
        def call(typingctx, m, d):
            def codegen(context, builder, signature, args):
                ptr = ir.IntType(8).as_pointer()
                fn = cgutils.get_or_insert_function(
                    builder.module, ir.FunctionType(ir.VoidType(), [ptr, ptr]), name
                )
                builder.call(fn, [builder.inttoptr(args[0], ptr), builder.inttoptr(args[1], ptr)])
                return context.get_dummy_value()

            return nt.void(nt.int64, nt.int64), codegen

        _JITTED[key] = call
    return _JITTED[key]


def mujoco_calls():
    """``(mj_step1, mj_step2, mj_step)`` for numba code (:func:`mujoco_call`)."""
    return tuple(mujoco_call(n) for n in ("mj_step1", "mj_step2", "mj_step"))


def load_block(source: str, digest: str):
    """Write ``source`` to the cache folder (atomically, once) and return its compiled ``block``."""
    if digest in _BLOCKS:
        return _BLOCKS[digest]
    import os
    from pathlib import Path

    folder = Path(
        os.environ.get("FESMJ_COMPILED_CACHE") or Path.home() / ".cache" / "fesmj" / "compiled"
    )
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"block_{digest}.py"
    if not path.exists() or path.read_text() != source:
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        tmp.write_text(source)
        os.replace(tmp, path)
    import sys

    from fesmj import interrupts

    # A signal raised inside an extension module's initialisation (numba, llvmlite) leaves the
    # interpreter broken ("ImportError: initialization failed", then a fatal error at exit): the
    # imports finish first and a signal takes effect when they have (interrupts.deferred).
    with interrupts.deferred():
        mujoco_calls()
        spec = importlib.util.spec_from_file_location(f"fesmj_block_{digest}", path)
        assert spec is not None and spec.loader is not None  # a .py file path always has both
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module  # numba's cache finds the module by name when it loads
        spec.loader.exec_module(module)
    _BLOCKS[digest] = module.block
    _BLOCKS[digest, "batch"] = module
    return module.block


def load_batch(source: str, digest: str):
    """The module of the block (:func:`load_block`), for its ``batch``, ``batch_args`` and
    ``batch_set`` functions."""
    load_block(source, digest)
    return _BLOCKS[digest, "batch"]
