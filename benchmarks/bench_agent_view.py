"""What the agent's view signals cost an environment step: ``fesmj/LegTracking-v0`` with
``view_signals=True`` (the agent's stand-in records the replaced controller's q_d and error and its
commands, so an episode streams with ``fesmj run``'s view; what ``stream`` turns on) beside the
default without them, in one process, interleaved rounds, medians.

    python benchmarks/bench_agent_view.py [--seconds 2] [--rounds 5]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from fesmj.envs import FesEnv


def episode_seconds(env: FesEnv, actions: np.ndarray) -> float:
    env.reset()
    start = time.perf_counter()
    for a in actions:
        env.step(a)
    return time.perf_counter() - start


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=2.0, help="simulated seconds per timing")
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    for period in (0.001, 0.01):
        options = dict(participant="subject1-rl", duration=args.seconds, control_period=period)
        with_view = FesEnv("fesmj/LegTracking-v0", view_signals=True, **options)
        bare = FesEnv("fesmj/LegTracking-v0", **options)
        assert any(c.startswith("controller/agent/") for c in with_view.sim.recorder.names)
        assert not any(c.startswith("controller/agent/") for c in bare.sim.recorder.names)
        steps = round(args.seconds / period)
        actions = np.random.default_rng(0).uniform(0.0, 1.0, (steps, 1))
        times: dict[str, list[float]] = {"with view": [], "without": []}
        for _ in range(args.rounds):
            times["without"].append(episode_seconds(bare, actions))
            times["with view"].append(episode_seconds(with_view, actions))
        medians = {k: statistics.median(v) for k, v in times.items()}
        ratio = medians["with view"] / medians["without"]
        print(
            f"agent every {period * 1e3:g} ms: {steps / medians['without']:.0f} env steps/s "
            f"without the view signals, {steps / medians['with view']:.0f} with them "
            f"(x{ratio:.3f})"
        )


if __name__ == "__main__":
    main()
