"""Contraction: force-length and force-velocity factors of the muscle force
F = phi F_m f_L f_V x."""

from __future__ import annotations

import math

from fesmj.errors import finite, positive
from fesmj.kernel import Kernel


def pool_force(max_force: float, phi: float, f_l: float, f_v: float, x: float) -> float:
    """The force of one motor-unit pool (N), the one place the muscle force is composed:

        F_p = F_p,max phi f_L(L) f_V(L') x      (paper 001 eq 2; a muscle sums it over its pools)

    ``max_force`` F_p,max (N), ``phi`` fitness in (0, 1], ``f_l`` / ``f_v`` the muscle's
    force-length and force-velocity factors, ``x`` the activation in [0, 1]. Both step loops call
    it, in this order of multiplication (records are bit-identical between them)."""
    return max_force * phi * f_l * f_v * x


def hatze_force_length(p: list[float], path_length: float) -> float:
    """Kernel of :class:`HatzeForceLength`: ``p = [L_opt, 1 / (b l_opt)]``."""
    z = (path_length - p[0]) * p[1]
    return math.exp(-z * z)


def happee_force_velocity(p: list[float], path_velocity: float) -> float:
    """Kernel of :class:`HappeeForceVelocity`: ``p = [d1, d2, d3, d4, 1 / v_max]``."""
    d1, d2, d3, d4, inv = p
    f = d1 * math.atan(d2 * path_velocity * inv + d3) + d4
    return f if f > 0.0 else 0.0


class HatzeForceLength(Kernel):
    """Gaussian force-length factor (paper 001 eq 3; Hatze 1977):

        f_L = exp(-((l - l_opt) / (b l_opt))^2)

    ``l`` is the fibre length (m). With a rigid tendon the fibre length follows the MuJoCo tendon
    (musculotendon path) length L: ``l = l_opt + (L - L_opt)``, where ``L_opt`` is the path length
    at the participant's optimal pose (set by :meth:`bind`). ``optimal_fiber_length`` = l_opt (m),
    ``width`` = b (dimensionless shape factor). f_L = 1 exactly at L = L_opt. Stateless.
    """

    param_names = ("optimal_path_length", "inverse_width")
    kernel = staticmethod(hatze_force_length)

    def __init__(self, optimal_fiber_length: float, width: float):
        self.optimal_fiber_length = positive("optimal_fiber_length", optimal_fiber_length)
        self.width = positive("width", width)
        self.p = [math.nan, 1.0 / (self.width * self.optimal_fiber_length)]
        self.s = []

    @property
    def optimal_path_length(self) -> float:
        return self.p[0]

    def bind(self, optimal_path_length: float) -> None:
        self.p[0] = finite("optimal_path_length", optimal_path_length)

    def __call__(self, path_length: float) -> float:
        return hatze_force_length(self.p, path_length)


class HappeeForceVelocity(Kernel):
    """Arctangent force-velocity factor (paper 001 eq 4; Happee 1994):

        f_V = max(0, d1 atan(d2 v + d3) + d4),   v = (fibre lengthening velocity) / v_max

    ``v`` < 0 while shortening (concentric). The default d1..d4 were fitted (least squares over
    v in [-1, 1], with f_V(0) = 1 imposed) to Hill's hyperbola with a/F0 = 0.25 for shortening and
    an eccentric plateau of 1.5: f_V(-1) = 0.03, f_V(-0.3) = 0.30, f_V(0) = 1, f_V(+1) = 1.45.
    ``max_velocity`` v_max (m/s of fibre; about 10 optimal fibre lengths per second, Zajac 1989).
    Stateless.
    """

    param_names = ("d1", "d2", "d3", "d4", "inverse_max_velocity")
    kernel = staticmethod(happee_force_velocity)

    def __init__(
        self,
        max_velocity: float,
        d1: float = 0.5083,
        d2: float = 5.7647,
        d3: float = 0.5792,
        d4: float = 0.7332,
    ):
        self.max_velocity = positive("max_velocity", max_velocity)
        self.d1, self.d2, self.d3, self.d4 = (
            finite(n, v) for n, v in (("d1", d1), ("d2", d2), ("d3", d3), ("d4", d4))
        )
        self.p = [self.d1, self.d2, self.d3, self.d4, 1.0 / self.max_velocity]
        self.s = []

    def __call__(self, path_velocity: float) -> float:
        return happee_force_velocity(self.p, path_velocity)
