"""Passive joint moments: the joint's own elastic and viscous resistance."""

from __future__ import annotations

import math

from fesmj.errors import finite, non_negative
from fesmj.kernel import Kernel, provides_kernel


def passive_moment(p: list[float], q: float, qdot: float) -> float:
    """Kernel of :class:`PassiveJointMoment`: ``p = [k1, k2, k3, B1, B2, B3]``; returns N m."""
    k1, k2, k3, B1, B2, B3 = p
    return -k1 * math.exp(-k2 * q) * (q - k3) + B1 * math.tanh(-B2 * qdot) - B3 * qdot


class PassiveJointMoment(Kernel):
    """Nonlinear elastic and viscous joint moment (paper 002 eqs 2-3, paper 000 eqs 3-4;
    Ferrarin and Pedotti 2000), applied to the joint as a generalised force (N m):

        tau_passive = -k1 exp(-k2 q) (q - k3)  +  B1 tanh(-B2 q') - B3 q'

    with q (rad) positive towards the muscle-driven direction of the rig (knee extension). The
    papers move M_e and M_v between the sides of their eq (1) with varying signs; here the signs are
    fixed so that the elastic part restores towards the rest angle k3 (stiffness ``k1 exp(-k2 q)
    (1 - k2 (q - k3))``, larger in flexion where the quadriceps is stretched) and the viscous part
    always dissipates. ``k1`` N m/rad, ``k2`` 1/rad, ``k3`` rad, ``B1`` N m, ``B2`` s/rad,
    ``B3`` N m s/rad. Stateless.
    """

    param_names = ("k1", "k2", "k3", "B1", "B2", "B3")
    kernel = staticmethod(passive_moment)

    def __init__(self, k1: float, k2: float, k3: float, B1: float, B2: float, B3: float):
        self.k1, self.k2 = non_negative("k1", k1), non_negative("k2", k2)
        self.k3 = finite("k3", k3)
        self.B1, self.B2, self.B3 = (
            non_negative("B1", B1),
            non_negative("B2", B2),
            non_negative("B3", B3),
        )
        self.p = [self.k1, self.k2, self.k3, self.B1, self.B2, self.B3]
        self.s = []

    def elastic(self, q: float) -> float:
        return -self.k1 * math.exp(-self.k2 * q) * (q - self.k3)

    def viscous(self, qdot: float) -> float:
        return self.B1 * math.tanh(-self.B2 * qdot) - self.B3 * qdot

    def __call__(self, q: float, qdot: float) -> float:
        return passive_moment(self.p, q, qdot)


def passive_has_kernel(moment) -> bool:
    """Whether a passive moment model runs by its kernel ``kernel(p, q, q') -> tau`` (both loops):
    its class gives ``kernel`` (and ``p``) at least as specifically as ``__call__``."""
    return hasattr(moment, "p") and provides_kernel(moment, "__call__")
