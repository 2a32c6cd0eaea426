"""PPO learning paper 002's leg tracking task (``fesmj/LegTracking-v0``) on one virtual leg, with
its learning curve and the learned policy's RMS error beside PD and RISE on the same leg and on a
leg it was not trained on. Not run by the tests (it trains for minutes).

    pip install -e ".[rl]"          # Stable-Baselines3 (and PyTorch; a CPU wheel is enough)
    python examples/learn_leg_tracking.py [--minutes 15] [--train subject1-rl]
        [--held-out subject2-ll] [--period 0.01] [--out out/learn-leg-tracking]

The agent stimulates the quadriceps every ``--period`` s (the stimulation as a fraction of the
90 mA comfort limit; reward: :mod:`fesmj.envs.gym_env`) over the task's 30-s two-period trajectory.
Training stops after ``--minutes`` of wall-clock time. The RMS error of every row is over the whole
30 s, ``q_d(t)`` minus the encoder's knee angle in every recorded step, the same for the learned
policy and for the scenario's PD and RISE (their trials are ``fesmj run leg-tracking``'s). Writes
``learning_curve.png`` and ``results.json`` to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import replace
from pathlib import Path

import gymnasium
import numpy as np
import torch
from matplotlib.figure import Figure
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

import fesmj.envs  # noqa: F401  (registers the environments)
from fesmj.envs.tasks import scenario_spec, task
from fesmj.experiment.trial import run_trial

TASK = "fesmj/LegTracking-v0"


class WallClock(BaseCallback):
    """Stops training after ``seconds`` of wall-clock time."""

    def __init__(self, seconds: float):
        super().__init__()
        self.seconds, self.start = seconds, time.perf_counter()

    def _on_step(self) -> bool:
        return time.perf_counter() - self.start < self.seconds


def rms_deg(record, reference) -> float:
    """RMS of q_d(t) - measured knee angle over every recorded step (deg)."""
    q_d = reference.evaluate(np.asarray(record["time"]))[0]
    return math.degrees(float(np.sqrt(np.mean((q_d - record["sensor/knee_angle"]) ** 2))))


def evaluate(model, normaliser, participant: str, period: float) -> float:
    env = gymnasium.make(TASK, participant=participant, control_period=period)
    obs, _ = env.reset(seed=0)
    done = False
    while not done:
        action, _ = model.predict(normaliser.normalize_obs(obs[None, :]), deterministic=True)
        obs, _, terminated, truncated, _ = env.step(np.clip(action[0], 0.0, 1.0))
        done = terminated or truncated
    return rms_deg(env.unwrapped.record(), env.unwrapped.reference)


def baseline(controller: str, participant: str, reference) -> float:
    t = replace(task(TASK), controller=controller)
    spec = scenario_spec(t, participant, None, 0)
    return rms_deg(run_trial(replace(spec, metrics=())).record, reference)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=15.0)
    ap.add_argument("--train", default="subject1-rl")
    ap.add_argument("--held-out", default="subject2-ll")
    ap.add_argument("--period", type=float, default=0.01, help="agent period (s)")
    ap.add_argument("--out", type=Path, default=Path("out/learn-leg-tracking"))
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)
    train = DummyVecEnv(
        [lambda: Monitor(gymnasium.make(TASK, participant=args.train, control_period=args.period))]
    )
    normaliser = VecNormalize(train, norm_obs=True, norm_reward=True)
    model = PPO("MlpPolicy", normaliser, n_steps=1500, batch_size=100, seed=0, verbose=0)
    t0 = time.perf_counter()
    model.learn(total_timesteps=10**9, callback=WallClock(60.0 * args.minutes))
    trained_s = time.perf_counter() - t0
    normaliser.training = False
    monitor = train.envs[0]
    returns, lengths = monitor.get_episode_rewards(), monitor.get_episode_lengths()
    reference = gymnasium.make(TASK, participant=args.train).unwrapped.reference
    results = {
        "trained_s": trained_s,
        "timesteps": int(model.num_timesteps),
        "episodes": len(returns),
        "agent_period_s": args.period,
        "rms_error_deg": {
            who: {
                "ppo": evaluate(model, normaliser, who, args.period),
                "pd": baseline("pd", who, reference),
                "rise": baseline("rise", who, reference),
            }
            for who in (args.train, args.held_out)
        },
    }
    (args.out / "results.json").write_text(json.dumps(results, indent=2))
    steps = np.cumsum(lengths)
    fig = Figure(figsize=(6, 3.5))
    ax = fig.subplots()
    ax.plot(steps, returns, ".-")
    ax.set_xlabel("agent steps")
    ax.set_ylabel("episode return")
    ax.set_title(f"PPO on {TASK}, {args.train} ({trained_s / 60:.1f} min)")
    fig.tight_layout()
    fig.savefig(args.out / "learning_curve.png", dpi=120)
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
