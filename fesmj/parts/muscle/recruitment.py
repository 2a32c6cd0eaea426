"""Recruitment: stimulation intensity -> fraction of the motor-unit pool recruited."""

from __future__ import annotations

from fesmj.errors import ParameterError, non_negative
from fesmj.kernel import Kernel


def linear_recruitment(p: list[float], v: float) -> float:
    """Kernel of :class:`LinearRecruitment`: ``p = [v_min, v_max, 1 / (v_max - v_min)]``."""
    if v <= p[0]:
        return 0.0
    if v >= p[1]:
        return 1.0
    return (v - p[0]) * p[2]


class LinearRecruitment(Kernel):
    """Piecewise-linear recruitment curve ``u = sat[v]`` (paper 001 eq 6; Schauer et al. 2005).

        u = 0                                   v <  v_min
        u = (v - v_min) / (v_max - v_min)       v_min <= v <= v_max
        u = 1                                   v >  v_max

    ``v`` is the delivered stimulation in the stimulator's units (mA for current amplitude,
    us for pulse width); ``threshold`` = v_min and ``saturation`` = v_max are in the same units.
    Stateless (``s`` is empty); evaluated once per stimulation pulse.
    """

    param_names = ("threshold", "saturation", "inverse_span")
    kernel = staticmethod(linear_recruitment)

    def __init__(self, threshold: float, saturation: float):
        self.threshold = non_negative("threshold", threshold)
        self.saturation = non_negative("saturation", saturation)
        if self.saturation <= self.threshold:
            raise ParameterError("saturation", saturation, f"> threshold ({self.threshold:g})")
        self.p = [self.threshold, self.saturation, 1.0 / (self.saturation - self.threshold)]
        self.s = []

    def __call__(self, v: float) -> float:
        return linear_recruitment(self.p, v)

    def inverse(self, u: float) -> float:
        """Stimulation that recruits the fraction ``u`` (0 < u <= 1):
        ``v_min + u (v_max - v_min)``."""
        return self.threshold + u * (self.saturation - self.threshold)
