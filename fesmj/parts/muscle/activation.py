"""Activation (calcium) dynamics: recruited fraction -> normalised muscle activation x in [0, 1]."""

from __future__ import annotations

import math

import mujoco

from fesmj.errors import in_range, positive
from fesmj.kernel import Kernel


def first_order_activation(p: list[float], s: list[float], u: float) -> float:
    """Kernel of :class:`FirstOrderActivation`: return x at this step, advance it with input ``u``
    held over the step. ``p = [1 - exp(-w dt / 2)]``, ``s = [x]``."""
    x = s[0]
    s[0] = x + (u - x) * p[0]
    return x


class FirstOrderActivation(Kernel):
    """First-order activation ``2 x' = -w x + w u`` (paper 001 eq 5; Zajac 1989).

    ``rate`` = w (1/s; paper 001 Table 1 calls it the natural frequency, 6.7-12.5) gives the time
    constant ``2 / w``; the unit step response is ``x(t) = 1 - exp(-w t / 2)``. Both
    implementations integrate exactly with the input held over the step:
    ``x_{k+1} = x_k + (u_k - x_k) (1 - exp(-w dt / 2))``:

    * Python (:func:`first_order_activation`);
    * native: MuJoCo ``dyntype="filterexact"`` with ``dynprm[0] = 2 / w`` (activation in ``d.act``).
    """

    supports_native = True
    param_names = ("alpha",)
    state_names = ("x",)
    kernel = staticmethod(first_order_activation)

    def __init__(self, rate: float, initial: float = 0.0):
        self.rate = positive("activation_rate", rate)
        self.initial = in_range("initial_activation", initial, 0.0, 1.0)
        self.p = [0.0]
        self.s = [self.initial]

    @property
    def time_constant(self) -> float:
        return 2.0 / self.rate

    @property
    def x(self) -> float:
        return self.s[0]

    def bind(self, dt: float) -> None:
        self.p[0] = 1.0 - math.exp(-dt / self.time_constant)
        self.reset()

    def reset(self) -> None:
        self.s[0] = self.initial

    def advance(self, u_delayed: float) -> None:
        """Advance ``x`` by one step with input ``u_delayed`` held."""
        first_order_activation(self.p, self.s, u_delayed)

    def configure_native(self, actuator: mujoco.MjsActuator) -> None:
        actuator.dyntype = mujoco.mjtDyn.mjDYN_FILTEREXACT
        actuator.dynprm[0] = self.time_constant
