"""Proportional-derivative stimulation control: the linear baseline of papers 001 and 002."""

from __future__ import annotations

import math

from fesmj.errors import ParameterError, finite, non_negative
from fesmj.parts.controller import JointTracker
from fesmj.parts.trajectories import Trajectory


def pd(p, s, t, ref, y, out, sig) -> None:
    """Kernel of :class:`PD`: ``p = [kp, kd, offset, low, high, i_angle, i_velocity]`` (low, high
    = -inf, +inf without limits), no state; signals (q_d, error, error_rate, output)."""
    kp, kd, offset, low, high, iq, iv = p
    qd, qd_dot, _ = ref
    e = qd - y[int(iq)]
    e_dot = qd_dot - y[int(iv)]
    v = offset + kp * e + kd * e_dot
    v = low if v < low else (high if v > high else v)
    sig[:] = (qd, e, e_dot, v)
    out[0] = v


class PD(JointTracker):
    """``v = v0 + Kp e + Kd e'`` with ``e = q_d - q`` (rad) and ``e' = q_d' - q'`` (rad/s),
    optionally saturated to ``limits = (low, high)``.

    ``kp`` (stimulator units per rad), ``kd`` (units per rad/s), ``offset`` v0 (units). The
    stimulator then latches, clips and quantises v. :meth:`normalised` builds paper 001's PD, whose
    gains act on a dimensionless control mapped onto the recruitment range. Angle and velocity come
    from the sensors named ``angle_sensor`` and ``velocity_sensor``. Kernel: :func:`pd`.
    """

    name = "pd"
    signal_names = ("q_d", "error", "error_rate", "output")
    kernel = staticmethod(pd)

    def __init__(
        self,
        reference: Trajectory,
        kp: float,
        kd: float,
        offset: float = 0.0,
        *,
        limits: tuple[float, float] | None = None,
        channel: str = "quadriceps",
        units: str = "mA",
        angle_sensor: str = "knee_angle",
        velocity_sensor: str = "knee_velocity",
    ):
        self.reference = reference
        self.kp, self.kd = non_negative("kp", kp), non_negative("kd", kd)
        self.offset = finite("offset", offset)
        if limits is not None:
            low, high = finite("limits[0]", limits[0]), finite("limits[1]", limits[1])
            if high <= low:
                raise ParameterError("limits", limits, "(low, high) with low < high")
            limits = (low, high)
        self.limits = limits
        self.outputs, self.units = (channel,), units
        self.angle_sensor, self.velocity_sensor = angle_sensor, velocity_sensor
        self.p, self.s = [], []

    @classmethod
    def normalised(
        cls, reference: Trajectory, kp: float, kd: float, v_min: float, v_max: float, **options
    ) -> PD:
        """Paper 001's PD: ``u = Kp e + Kd e'`` (dimensionless, Table 1 gains per rad and per
        rad/s), ``v = (v_max - v_min) u + v_min`` saturated to [v_min, v_max], the output mapping of
        its eq (34) (zero error stimulates at threshold). ``v_min``, ``v_max``: the estimated
        recruitment threshold and saturation (stimulator units)."""
        span = finite("v_max", v_max) - finite("v_min", v_min)
        if span <= 0.0:
            raise ParameterError("v_max", v_max, f"> v_min ({v_min:g})")
        return cls(
            reference,
            non_negative("kp", kp) * span,
            non_negative("kd", kd) * span,
            v_min,
            limits=(v_min, v_max),
            **options,
        )

    @classmethod
    def from_participant(
        cls,
        reference: Trajectory,
        participant,
        kp: float,
        kd: float,
        *,
        muscle: str = "quadriceps",
        **options,
    ) -> PD:
        """:meth:`normalised` with the participant's recruitment threshold and saturation."""
        p = participant.muscles[muscle]
        return cls.normalised(
            reference, kp, kd, p["threshold"], p["saturation"], **({"channel": muscle} | options)
        )

    def saturate(self, v: float) -> float:
        if self.limits is None:
            return v
        low, high = self.limits
        return low if v < low else (high if v > high else v)

    def bind(self, rig, period: float) -> None:
        super().bind(rig, period)
        low, high = self.limits if self.limits is not None else (-math.inf, math.inf)
        self.p = [self.kp, self.kd, self.offset, low, high, float(self.iq), float(self.iv)]
