"""How the compiled loop should call its parts' kernels: generated straight-line source (what
fesmj does) against a hand-written block that dispatches each part by an integer kind code, and
against numba first-class functions, side by side in one process on the same kernels.

    python benchmarks/bench_dispatch.py [--steps 2000000] [--rounds 5]

What is timed: the per-step muscle and passive-moment section of a real trial's block (every
muscle's force-length and force-velocity factors, each pool's delay, activation, fatigue and
``pool_force``, every passive joint moment), built from the leg-tracking and tricycle-cadence
trials' own parts and parameters, run for ``--steps`` steps in one numba function per variant:

  generated     one call per part written out in the function's source (fesmj's compiled block)
  kind codes    one loop over the parts, an ``if code == ...`` branch per built-in kernel
  first-class   one loop over a tuple of jitted adapters of one signature (numba FunctionType)

Every variant runs the same floating-point operations in the same order on its own copy of the
state, and the states they end in are checked equal bit for bit. It also reports, in a fresh
process each, whether numba's disk cache (``cache=True``) keeps each variant's machine code.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time

import numpy as np

KINDS = ("force_length", "force_velocity", "delay", "activation", "fatigue", "force", "passive")


def program(scenario: str):
    """The parts of ``scenario``'s first trial as (kind, kernel, p, s) in step order, plus the
    actuator lengths, velocities and joint positions, velocities they read (a mid-trial state)."""
    from fesmj.experiment.registry import resolve
    from fesmj.experiment.scenario import RunOptions
    from fesmj.experiment.trial import build_simulation
    from fesmj.parts.muscle.force import pool_force

    sim = build_simulation(resolve("scenario", scenario).plan(RunOptions(duration=2.0))[0])
    sim.run(1.0)
    parts = []
    for mu in sim.plan.muscles:
        aid = sim.model.actuator(mu.name).id
        parts.append(("force_length", type(mu.force_length).kernel, mu.force_length.p, [], aid))
        parts.append(
            ("force_velocity", type(mu.force_velocity).kernel, mu.force_velocity.p, [], aid)
        )
        for pool in mu.pools:
            parts.append(("delay", type(pool.delay).kernel, pool.delay.p, pool.delay.s, -1))
            parts.append(
                (
                    "activation",
                    type(pool.activation).kernel,
                    pool.activation.p,
                    pool.activation.s,
                    -1,
                )
            )
            parts.append(("fatigue", type(pool.fatigue).kernel, pool.fatigue.p, pool.fatigue.s, -1))
            parts.append(("force", pool_force, [pool.max_force], [], aid))
    for dof, qa, fn in sim.plan.passive:
        parts.append(("passive", type(fn).kernel, fn.p, [], dof * 1000 + qa))
    d = sim.data
    inputs = np.concatenate([d.actuator_length, d.actuator_velocity, d.qpos, d.qvel])
    sizes = (sim.model.nu, sim.model.nu, sim.model.nq, sim.model.nv)
    return parts, inputs, sizes


def arrays(parts):
    """P (parameters), S (state), CODE, and per part the offsets [p0, p1, s0, s1, arg]."""
    P, S, offsets, code = [], [], [], []
    for kind, _, p, s, arg in parts:
        offsets += [len(P), len(P) + len(p), len(S), len(S) + len(s), arg]
        P += list(p)
        S += list(s)
        code.append(KINDS.index(kind))
    return (
        np.array(P + [0.0]),
        np.array(S + [0.0]),
        np.array(code, dtype=np.int64),
        np.array(offsets, dtype=np.int64),
    )


STEP = {  # how each kind reads and writes the registers X = [fl, fv, u, x, phi, total, tau_sum]
    "force_length": "X[0] = {k}(P[O[{j}]:O[{j}+1]], IN[O[{j}+4]])",
    "force_velocity": "X[1] = {k}(P[O[{j}]:O[{j}+1]], IN[NU + O[{j}+4]])",
    "delay": "X[2] = {k}(P[O[{j}]:O[{j}+1]], S[O[{j}+2]:O[{j}+3]], 0.3)",
    "activation": "X[3] = {k}(P[O[{j}]:O[{j}+1]], S[O[{j}+2]:O[{j}+3]], X[2])",
    "fatigue": "X[4] = {k}(P[O[{j}]:O[{j}+1]], S[O[{j}+2]:O[{j}+3]], X[3])",
    "force": "X[5] += {k}(P[O[{j}]], X[4], X[0], X[1], X[3])",
    "passive": "X[6] += {k}(P[O[{j}]:O[{j}+1]], IN[2 * NU + O[{j}+4] % 1000], "
    "IN[2 * NU + NQ + O[{j}+4] // 1000])",
}


def dispatch_source(parts) -> str:
    kernels = {kind: f"K_{kind}" for kind, *_ in parts}
    branches = []
    for c, kind in enumerate(KINDS):
        if kind in kernels:
            step = STEP[kind].format(k=kernels[kind], j="j5")
            branches.append(
                f"            {'if' if not branches else 'elif'} c == {c}:\n                {step}"
            )
    return (
        "def run(P, S, O, IN, X, NU, NQ, n, CODE):\n    for _ in range(n):\n"
        "        for i in range(len(CODE)):\n            c = CODE[i]\n            j5 = 5 * i\n"
        + "\n".join(branches)
        + "\n"
    )


def module_source(parts, cache: bool) -> str:
    """One module holding the three variants, written as fesmj writes its blocks: the kernels
    imported and jitted at the top, each variant a module-level function (numba's disk cache needs
    a file to find a function by)."""
    head = ["import numba", "from fesmj.engine.compiled import jit"]
    names = {}
    for _kind, k, *_ in parts:
        if k not in names:
            names[k] = f"K{len(names)}"
            head.append(f"from {k.__module__} import {k.__name__} as _{names[k]}")
            head.append(f"{names[k]} = jit(_{names[k]})")
    for kind, k, *_ in parts:
        head.append(f"K_{kind} = {names[k]}")
    straight = generated_source_named(parts, names).replace("def run(", "def generated(")
    dispatched = dispatch_source(parts).replace("def run(", "def dispatched(")
    adapters = []
    for kind in dict.fromkeys(kind for kind, *_ in parts):
        body = STEP[kind].format(k=f"K_{kind}", j="j")
        head_line = f"def adapt_{kind}(P, S, O, IN, X, NU, NQ, j):"
        adapters.append(f"@numba.njit(SIG, cache={cache})\n{head_line}\n    {body}\n")
    sig = (
        "SIG = numba.types.void(numba.types.float64[::1], numba.types.float64[::1], "
        "numba.types.int64[::1], numba.types.float64[::1], numba.types.float64[::1], "
        "numba.types.int64, numba.types.int64, numba.types.int64)"
    )
    fns = "FNS = (" + ", ".join(f"adapt_{kind}" for kind, *_ in parts) + ",)"
    first = (
        "def first_class(P, S, O, IN, X, NU, NQ, n, FNS):\n    for _ in range(n):\n"
        "        for i in range(len(FNS)):\n            FNS[i](P, S, O, IN, X, NU, NQ, 5 * i)\n"
    )
    jit = f"@numba.njit(cache={cache})\n"
    return "\n".join(
        head + [sig, ""] + adapters + [fns, "", jit + straight, jit + dispatched, jit + first]
    )


def generated_source_named(parts, names) -> str:
    body = [STEP[kind].format(k=names[k], j=5 * i) for i, (kind, k, *_rest) in enumerate(parts)]
    lines = "\n".join(f"        {b}" for b in body)
    return f"def run(P, S, O, IN, X, NU, NQ, n):\n    for _ in range(n):\n{lines}\n"


def build(parts, folder: str, cache: bool = False, name: str = "dispatch_variants"):
    """The module of the three variants for ``parts``, written into ``folder`` as ``name`` and
    imported (a name not imported before in this process)."""
    import importlib

    with open(os.path.join(folder, f"{name}.py"), "w") as f:
        f.write(module_source(parts, cache))
    sys.path.insert(0, folder)
    try:
        return importlib.import_module(name)
    finally:
        sys.path.remove(folder)


def measure(scenario: str, steps: int, rounds: int) -> None:
    parts, inputs, (nu, nq, _, _) = program(scenario)
    P, S0, CODE, O = arrays(parts)  # noqa: E741 (the names of the compiled block's arrays)
    with tempfile.TemporaryDirectory() as folder:
        m = build(parts, folder, name=f"dispatch_variants_{scenario.replace('-', '_')}")
    calls = {
        "generated": lambda S, X, n: m.generated(P, S, O, inputs, X, nu, nq, n),
        "kind codes": lambda S, X, n: m.dispatched(P, S, O, inputs, X, nu, nq, n, CODE),
        "first-class": lambda S, X, n: m.first_class(P, S, O, inputs, X, nu, nq, n, m.FNS),
    }
    ends = {}
    for name, call in calls.items():  # compile, and check the variants compute the same
        S, X = S0.copy(), np.zeros(7)
        call(S, X, 1000)
        ends[name] = (S.tobytes(), X.tobytes())
    assert len(set(ends.values())) == 1, "the variants' states differ"
    times = {name: [] for name in calls}
    for _ in range(rounds):
        for name, call in calls.items():
            S, X = S0.copy(), np.zeros(7)
            t0 = time.perf_counter()
            call(S, X, steps)
            times[name].append((time.perf_counter() - t0) / steps * 1e9)
    base = statistics.median(times["generated"])
    kinds = sorted({k for k, *_ in parts})
    print(f"{scenario}: {len(parts)} parts per step ({', '.join(kinds)})")
    for name, ts in times.items():
        t = statistics.median(ts)
        print(f"  {name:12s} {t:7.1f} ns/step  {t / base:5.2f}x generated")


CACHE_PROBE = """
import sys, warnings
import numpy as np
sys.path.insert(0, {here!r})
import bench_dispatch as b
parts, inputs, (nu, nq, _, _) = b.program("leg-tracking")
P, S, CODE, O = b.arrays(parts)
warnings.simplefilter("ignore")
m = b.build(parts, {folder!r}, cache=True)
X = np.zeros(7)
m.generated(P, S.copy(), O, inputs, X, nu, nq, 1)
m.dispatched(P, S.copy(), O, inputs, X, nu, nq, 1, CODE)
m.first_class(P, S.copy(), O, inputs, X, nu, nq, 1, m.FNS)
for fn in (m.generated, m.dispatched, m.first_class):
    hits, misses = sum(fn.stats.cache_hits.values()), sum(fn.stats.cache_misses.values())
    print(f"{{fn.__name__}}: {{hits}} loaded from the cache, {{misses}} compiled")
"""


def cache_probe() -> None:
    """Whether a second fresh process loads each variant from numba's disk cache
    (``stats.cache_hits``) or compiles it again (``cache_misses``)."""
    here = os.path.dirname(os.path.abspath(__file__))
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as folder:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        code = textwrap.dedent(CACHE_PROBE.format(here=here, folder=folder))
        for run in ("first process", "second process"):
            out = subprocess.run(
                [sys.executable, "-c", code], capture_output=True, text=True, env=env
            )
            print(f"numba disk cache (cache=True), {run}:")
            print(textwrap.indent(out.stdout.strip() or out.stderr.strip()[-800:], "  "))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2_000_000)
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    for scenario in ("leg-tracking", "tricycle-cadence"):
        measure(scenario, args.steps, args.rounds)
    cache_probe()


if __name__ == "__main__":
    main()
