"""What an agent step costs: fesmj's environments beside the bare physics they contain, in one
process, interleaved rounds, medians.

    python benchmarks/bench_envs.py [--seconds 2] [--rounds 3] [--sizes 1 2 8 64]
        [--myosuite PATH_TO_VENV | --no-myosuite] [--cpu]

Task ``fesmj/LegTracking-v0`` (leg extension machine, participant subject1-rl, 1 ms physics),
actions from a fixed pseudo-random sequence. Rows:
  bare mj_step (numba)        a numba loop of MuJoCo's C ``mj_step`` on the trial's compiled model:
                              the physics limit
  fesmj loop, one call        ``Simulation.step(n)`` once (the FES pipeline, compiled, recorded)
  env, period P               ``FesEnv.step`` with the agent every P (1 ms: the paper's controller
                              rate, one physics step per agent step; 10 and 25 ms: 10 and 25):
                              one compiled block call per agent step, the parts' arrays kept
  vector N, P, batch          :class:`fesmj.envs.FesVectorEnv` over N simulations (N legs in
                              turn), agent every P: one compiled call for all N per agent step
                              (:class:`fesmj.engine.batch.Batch`)
  vector N, P, per env        the same with ``batched=False``: each environment's own step (N
                              compiled calls, or N Python-loop steps at 1 ms)
  MyoSuite                    ``myoElbowPose1D6MRandom-v0`` in its own virtual environment (MyoSuite
                              pins other versions of MuJoCo and Gymnasium): created with ``pip
                              install myosuite`` at ``--myosuite`` (default
                              ``~/.cache/fesmj/myosuite-venv``) unless ``--no-myosuite``; its env
                              step is ``frame_skip`` physics steps of its model
Columns: env steps/s, physics steps/s, and us per physics step relative to the bare loop ("x bare":
the median of each round's ratio to that round's bare loop;
the issue's target: an agent step at most 1.2x the bare physics it contains). ``--cpu`` times in
this thread's CPU time (``time.thread_time``) instead of wall time: on a shared machine the other
processes' load then slows no timing, only the caches they share.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
from bench_loop import numba_step_loop

import fesmj.envs as fe

TASK = "fesmj/LegTracking-v0"
WHO = "subject1-rl"
#: The clock of every timing (``--cpu``: ``time.thread_time``).
clock = time.perf_counter


def bare_numba(model: mujoco.MjModel, n: int) -> float:
    loop = numba_step_loop()
    d = mujoco.MjData(model)
    loop(model._address, d._address, 1)
    t0 = clock()
    loop(model._address, d._address, n)
    return clock() - t0


def one_call(env: fe.FesEnv, n: int) -> float:
    env.reset()
    env.agent.command([40.0])
    t0 = clock()
    env.sim.step(n)
    return clock() - t0


def env_steps(env, steps: int, actions: np.ndarray) -> float:
    env.reset()
    t0 = clock()
    for k in range(steps):
        env.step(actions[k % len(actions)])
    return clock() - t0


def myosuite(venv: Path, seconds: float, clock: str) -> tuple[float, float] | str:
    """(env steps/s, physics steps/s) of MyoSuite's elbow environment, timed with ``time.<clock>``
    (the clock of the other rows), or why not measured."""
    python = venv / "bin" / "python"
    if not python.exists():
        made = subprocess.run([sys.executable, "-m", "venv", str(venv)], capture_output=True)
        pip = subprocess.run(
            [str(python), "-m", "pip", "install", "-q", "myosuite"], capture_output=True, text=True
        )
        if made.returncode or pip.returncode:
            return f"pip install myosuite failed: {(pip.stderr or '').strip().splitlines()[-1:]}"
    code = f"""
import json, time, gymnasium as gym, myosuite
env = gym.make("myoElbowPose1D6MRandom-v0"); env.reset(seed=0)
skip = env.unwrapped.frame_skip; n = 0; t0 = time.{clock}()
while time.{clock}() - t0 < {seconds}:
    _, _, te, tr, _ = env.step(env.action_space.sample()); n += 1
    if te or tr: env.reset()
dt = time.{clock}() - t0
print(json.dumps([n / dt, n * skip / dt]))
"""
    out = subprocess.run([str(python), "-c", code], capture_output=True, text=True)
    if out.returncode:
        return f"MyoSuite did not run: {(out.stderr or '').strip().splitlines()[-1:]}"
    return tuple(json.loads(out.stdout.strip().splitlines()[-1]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=2.0, help="simulated seconds per timing")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 2, 8, 64])
    ap.add_argument("--myosuite", type=Path, default=Path.home() / ".cache/fesmj/myosuite-venv")
    ap.add_argument("--no-myosuite", action="store_true")
    ap.add_argument("--cpu", action="store_true", help="time in thread CPU time, not wall time")
    args = ap.parse_args()
    global clock
    clock = time.thread_time if args.cpu else time.perf_counter
    n = round(args.seconds / 0.001)
    actions = np.random.default_rng(0).uniform(0.2, 0.8, (997, 1))
    periods = (0.001, 0.01, 0.025)
    singles = {
        p: fe.FesEnv(TASK, participant=WHO, duration=args.seconds, control_period=p)
        for p in periods
    }
    legs = ["subject1-rl", "subject1-ll", "subject2-rl", "subject2-ll"]
    vectors = {
        (size, p, batched): fe.FesVectorEnv(
            TASK,
            [legs[i % len(legs)] for i in range(size)],
            duration=args.seconds,
            control_period=p,
            batched=batched,
        )
        for size in args.sizes
        for p in periods
        for batched in (True, False)
    }
    model = singles[0.01].sim.model
    rows: dict[str, list[tuple[float, float]]] = {}  # name -> [(env steps/s, physics steps/s)]

    def add(name: str, env_steps_done: int, physics: int, seconds: float) -> None:
        rows.setdefault(name, []).append((env_steps_done / seconds, physics / seconds))

    for env in singles.values():  # compile / load the blocks before the clock
        env_steps(env, 3, actions)
    for _ in range(args.rounds):
        add("bare mj_step (numba)", 0, n, bare_numba(model, n))
        add("fesmj loop, one call", 0, n, one_call(singles[0.01], n))
        for p, env in singles.items():
            steps = round(args.seconds / p)
            add(f"env, period {p * 1e3:g} ms", steps, n, env_steps(env, steps, actions))
        for (size, p, batched), vec in vectors.items():
            steps = round(args.seconds / p)
            batch = np.repeat(actions[:, None, :], size, axis=1)
            vec.reset()
            t0 = clock()
            for k in range(steps):
                vec.step(batch[k % len(batch)])
            how = "batch" if batched else "per env"
            add(f"vector {size}, {p * 1e3:g} ms, {how}", steps * size, n * size, clock() - t0)
    bare = [r[1] for r in rows["bare mj_step (numba)"]]
    how = "thread CPU time" if args.cpu else "wall time"
    print(
        f"\n{TASK} on {WHO}, {args.seconds:g} s per timing ({how}), median of {args.rounds} rounds"
    )
    print(f"{'':34s} {'env steps/s':>12s} {'physics steps/s':>16s} {'x bare':>8s}")
    for name, values in rows.items():
        e = statistics.median(v[0] for v in values)
        ph = statistics.median(v[1] for v in values)
        # each round's ratio to that round's bare loop (a busy machine slows both alike)
        ratio = statistics.median(b / v[1] for b, v in zip(bare, values, strict=True))
        steps = f"{e:12.0f}" if e else f"{'-':>12s}"  # the loops have no agent steps
        print(f"{name:34s} {steps} {ph:16.0f} {ratio:8.2f}")
    if args.no_myosuite:
        print("MyoSuite: skipped (--no-myosuite)")
        return
    result = myosuite(args.myosuite, args.seconds, clock.__name__)
    if isinstance(result, str):
        print(f"MyoSuite myoElbowPose1D6MRandom-v0: not measured: {result}")
    else:
        print(f"{'MyoSuite myoElbowPose1D6MRandom-v0':34s} {result[0]:12.0f} {result[1]:16.0f}")


if __name__ == "__main__":
    main()
