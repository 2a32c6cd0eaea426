"""Switched sliding-mode tracking with per-channel gains for asynchronous stimulation
(paper 004 Ch. 5)."""

from __future__ import annotations

import math
from collections.abc import Sequence

from fesmj.errors import ParameterError, positive
from fesmj.parts.controller import JointTracker
from fesmj.parts.trajectories import Trajectory


def switched(p, s, t, ref, y, out, sig) -> None:
    """Kernel of :class:`Switched`: ``p = [alpha0, alpha1, dt, i_angle, i_velocity, n_channels,
    slot, g_1 .. g_n, k3_1 .. k3_n]`` (g_i = k1_i + k2_i), ``s = [e0]``; signals (q_d, error, e0,
    e1, e2, channel, output)."""
    alpha0, alpha1, dt, iq, iv, n, slot = p[0], p[1], p[2], p[3], p[4], p[5], p[6]
    nc = int(n)
    qd, qd_dot, _ = ref
    e = qd - y[int(iq)]
    e_dot = qd_dot - y[int(iv)]
    e0 = s[0]  # (5-4), rectangle rule up to t - dt
    e1 = e + alpha0 * e0  # (5-5): e0' = e
    e2 = e_dot + alpha0 * e + alpha1 * e1  # (5-6): e1' = e' + alpha0 e
    s[0] = e0 + e * dt
    active = (
        math.floor(t / slot + 1e-9) % nc if nc > 1 else 0
    )  # sigma(t): the channel that pulses next
    sign = 1.0 if e2 > 0.0 else (-1.0 if e2 < 0.0 else 0.0)
    nu = p[7 + active] * e2 + p[7 + nc + active] * sign  # (5-12)
    for c in range(nc):
        out[c] = 0.0
    out[active] = nu  # (5-2)
    sig[:] = (qd, e, e0, e1, e2, float(active + 1), nu)


def _per_channel(name: str, value: float | Sequence[float], n: int) -> list[float]:
    values = [value] * n if isinstance(value, (int, float)) else list(value)
    if len(values) != n:
        raise ParameterError(name, value, f"one value or one per channel ({n})")
    return [positive(f"{name}[{i}]", v) for i, v in enumerate(values)]


class Switched(JointTracker):
    """Switched sliding-mode control of the knee, one channel active at a time, paper 004 Ch. 5:

        e0 = integral of (q_d - q) dt                              (5-4)
        e1 = e0' + alpha0 e0                                       (5-5)
        e2 = e1' + alpha1 e1                                       (5-6)
        nu_i = (k1_i + k2_i) e2 + k3_i sgn(e2)                     (5-12)
        V_i = nu_i when sigma(t) = i, else 0                       (5-2)

    with e1' = (q_d' - q') + alpha0 (q_d - q) from the velocity sensor. sigma(t) follows the
    interleaving of the ``channels`` (``frequency`` Hz each, even phases): channel i is active over
    its slot [i / (n f), (i + 1) / (n f)) of each period, which starts at its pulse, so every pulse
    carries that channel's own nu_i (no transition: the common Lyapunov function of Theorem 5.1
    allows instant switching). Gains per channel (one value or one per channel): ``k1``, ``k2`` (us
    per rad/s), ``k3`` (us); ``alpha0``, ``alpha1`` > 1/2 (1/s). The integral is advanced once per
    control period with the rectangle rule. Kernel: :func:`switched`.
    """

    name = "switched"
    signal_names = ("q_d", "error", "e0", "e1", "e2", "channel", "output")
    plot_groups = {"channel": "stimulation"}
    state_names = ("e0",)
    kernel = staticmethod(switched)

    def __init__(
        self,
        reference: Trajectory,
        alpha0: float,
        alpha1: float,
        k1: float | Sequence[float],
        k2: float | Sequence[float],
        k3: float | Sequence[float],
        *,
        channels: Sequence[str] = ("ch1", "ch2", "ch3", "ch4"),
        frequency: float = 16.0,
        units: str = "us",
        angle_sensor: str = "knee_angle",
        velocity_sensor: str = "knee_velocity",
    ):
        self.reference = reference
        self.alpha0, self.alpha1 = positive("alpha0", alpha0), positive("alpha1", alpha1)
        if isinstance(channels, str) or not channels:
            raise ParameterError("channels", channels, "a non-empty list of stimulator channels")
        n = len(channels)
        self.k1, self.k2, self.k3 = (
            _per_channel(k, v, n) for k, v in (("k1", k1), ("k2", k2), ("k3", k3))
        )
        self.outputs, self.units = tuple(channels), units
        self.frequency = positive("frequency", frequency)
        self.angle_sensor, self.velocity_sensor = angle_sensor, velocity_sensor
        self.p, self.s = [], [0.0]

    def bind(self, rig, period: float) -> None:
        super().bind(rig, period)
        n = len(self.outputs)
        self.p = [
            self.alpha0,
            self.alpha1,
            period,
            float(self.iq),
            float(self.iv),
            float(n),
            1.0 / (n * self.frequency),
            *(a + b for a, b in zip(self.k1, self.k2, strict=True)),
            *self.k3,
        ]

    def reset(self) -> None:
        super().reset()
        self.s[:] = [0.0]
