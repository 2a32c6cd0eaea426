"""The safety rules between a controller and a stimulator device (one page: ``docs/device.md``).

:class:`CommandGuard` turns each controller command into what may be sent, in this order, per
channel: a non-finite command is refused (:class:`~fesmj.errors.SafetyStop`, the caller stops
stimulation); the command is clipped to [0, the channel's comfort limit] (the comfort limit is
never above the device's maximum); its rise is limited to ``ramp_limit`` units per second since
the last command sent (falls are never limited); it is rounded *down* to the device step, so it
never rounds across the limit. :meth:`CommandGuard.verify` is the last check, on the exact values
about to be encoded: any value outside [0, comfort limit] or above the ramp raises
:class:`SafetyStop` instead of being sent. Every limit that acts is counted.

The other rules (deadline, sensors, acknowledgement, signals, end of protocol) are in
:mod:`fesmj.device.runner` and :mod:`fesmj.device.backend`; each stops stimulation with the
device's stop command and waits for its acknowledgement.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from fesmj.errors import ParameterError, SafetyStop, non_negative, positive


class CommandGuard:
    """Limits for ``channels``: ``comfort_limits`` (one per channel, units of the modulated
    parameter), the device's ``device_max`` and ``step``, ``ramp_limit`` (units per second, None:
    no ramp limit). Times are seconds of any monotonic clock."""

    def __init__(
        self,
        channels: Sequence[str],
        comfort_limits: Sequence[float],
        device_max: float,
        step: float,
        ramp_limit: float | None = None,
    ):
        self.channels = tuple(channels)
        if len(comfort_limits) != len(self.channels):
            raise ParameterError(
                "comfort_limits", comfort_limits, f"one per channel ({len(self.channels)})"
            )
        self.device_max, self.step = positive("device_max", device_max), positive("step", step)
        for c, limit in zip(self.channels, comfort_limits, strict=True):
            if not 0.0 <= non_negative(f"comfort_limits[{c}]", limit) <= self.device_max:
                raise ParameterError(f"comfort_limits[{c}]", limit, f"[0, {self.device_max:g}]")
        self.comfort_limits = tuple(float(v) for v in comfort_limits)
        self.ramp_limit = None if ramp_limit is None else positive("ramp_limit", ramp_limit)
        self.last = [0.0] * len(self.channels)
        self.last_time: float | None = None
        self.counts = {"comfort_limited": 0, "ramp_limited": 0, "refused": 0}

    def reset(self) -> None:
        """After a stop: the next command ramps up from 0 again."""
        self.last = [0.0] * len(self.channels)
        self.last_time = None

    def _ceiling(self, c: int, now: float) -> float:
        """The highest value channel ``c`` may be sent at ``now``: comfort, then ramp."""
        ceiling = self.comfort_limits[c]
        if self.ramp_limit is not None:
            elapsed = 0.0 if self.last_time is None else max(0.0, now - self.last_time)
            ceiling = min(ceiling, self.last[c] + self.ramp_limit * elapsed)
        return ceiling

    def limit(self, commands: Sequence[float], now: float) -> list[float]:
        """What may be sent for ``commands`` at time ``now`` (see the module docstring)."""
        if len(commands) != len(self.channels):
            raise ParameterError(
                "commands", list(commands), f"one per channel {list(self.channels)}"
            )
        out = []
        for c, v in enumerate(commands):
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                self.counts["refused"] += 1
                raise SafetyStop("exception", f"channel '{self.channels[c]}' command is {v!r}")
            value = max(0.0, float(v))
            if value > self.comfort_limits[c]:
                self.counts["comfort_limited"] += 1
            ceiling = self._ceiling(c, now)
            if value > ceiling:
                if ceiling < self.comfort_limits[c]:
                    self.counts["ramp_limited"] += 1
                value = ceiling
            out.append(math.floor(value / self.step + 1e-9) * self.step)
        return out

    def verify(self, values: Sequence[float], now: float) -> None:
        """The last check before encoding: every value in [0, comfort limit], at most the ramp
        ceiling; raises :class:`SafetyStop` (nothing is sent) otherwise. Then remembers them as
        sent at ``now``."""
        for c, v in enumerate(values):
            if not (
                0.0 <= v <= self.comfort_limits[c] + 1e-9 and v <= self._ceiling(c, now) + 1e-9
            ):
                self.counts["refused"] += 1
                raise SafetyStop(
                    "limit",
                    f"channel '{self.channels[c]}': {v!r} outside [0, {self._ceiling(c, now):g}] "
                    f"(comfort limit {self.comfort_limits[c]:g}); not sent",
                )
        self.last, self.last_time = [float(v) for v in values], now
