"""Pulse-level force: Ding's twitch model as a pool's activation, so that force depends on pulse
timing.

Ding, Wexler and Binder-Macleod (2003, J Electromyogr Kinesiol 13:575-588), eqs (1) and (2), as
pyomeca's cocofest implements and documents them (``cocofest/models/ding2003/ding2003.py``,
class ``DingModelFrequency``), for pulses at times t_1 < t_2 < ...:

    dC_N/dt = (1 / tau_c) sum_i R_i exp(-(t - t_i) / tau_c) - C_N / tau_c              (1)
    R_1 = 1,  R_i = 1 + (R_0 - 1) exp(-(t_i - t_{i-1}) / tau_c),  R_0 = K_m + 1.04
    dF/dt  = A C_N / (K_m + C_N) - F / (tau_1 + tau_2 C_N / (K_m + C_N))                (2)

C_N (dimensionless) is the normalised Ca2+-troponin complex, F the force (N). The sum in (1) is kept
as one state, E(t) = sum_i R_i exp(-(t - t_i) / tau_c), which decays as exp(-t / tau_c) and jumps by
R_i at each pulse (exactly cocofest's sum, without its truncation to the last 20 pulses).

**Recruitment** (Ding et al. 2007, Muscle Nerve 36:214, the pulse-duration model cocofest implements
as ``DingModelPulseWidthFrequency``: A is scaled by a recruitment factor held between pulses): the
drive of (2) is ``A u m`` with u the fraction of the pool recruited, latched at the last pulse that
recruited any unit. In steady state F is linear in u (recruitment adds units, it does not change
their calcium).

**Normalisation.** A only scales F, so the stage returns x = F / (A (tau_1 + tau_2)), the force as a
fraction of the calcium-saturated force (m = 1); the pool multiplies it by its ``max_force``
(cocofest likewise replaces a(t) F_max of a Hill muscle by the FES model's force). With
m = C_N / (K_m + C_N): ``x' = u m / (tau_1 + tau_2) - x / (tau_1 + tau_2 m)``.

**Integration** over a physics step h (pulses fall on step starts): E and C_N exactly
(``C_N(h) = (C_N + E h / tau_c) exp(-h / tau_c)``, ``E(h) = E exp(-h / tau_c)``); x exactly for m
frozen at its midpoint value (second order in h; ``tests/test_async_twitch.py`` checks it against a
tight reference integration of (1)-(2)).

Defaults (cocofest ``DingModelFrequency``, from Ding et al. 2003; seconds, not Ding's ms):
tau_c = 0.020 s, tau_1 = 0.050957 s, tau_2 = 0.060 s (cocofest: "close value from Ding's
experimentation"), K_m = 0.103, R_0 - K_m = 1.04 (A_rest = 3009 N/s = Ding's 3.009 N/ms drops out of
x). Ding et al. 2007's SCI values (cocofest ``DingModelPulseWidthFrequency``) are in
:data:`DING_2007_SCI`.

The pool calls :func:`ding_twitch_pulse` at each pulse of its channels (the stage is
``pulse_driven``) and :func:`ding_twitch` every physics step. The model counts time from the pulse,
so its latency is the electromechanical delay: a pool with this stage must have no separate delay.
"""

from __future__ import annotations

import math
from math import exp

from fesmj.errors import positive
from fesmj.kernel import Kernel

#: Ding et al. (2003) for able-bodied quadriceps, as cocofest's ``DingModelFrequency`` defaults (s).
DING_2003 = {"tauc": 0.020, "tau1": 0.050957, "tau2": 0.060, "km": 0.103, "r0_offset": 1.04}
#: Ding et al. (2007) for quadriceps after spinal cord injury, cocofest's
#: ``DingModelPulseWidthFrequency`` (s).
DING_2007_SCI = {"tauc": 0.011, "tau1": 0.060601, "tau2": 0.001, "km": 0.137, "r0_offset": 1.04}

_REST = 1e-12  # below this E, C_N and x are zero for all purposes (the rest shortcut)


def ding_twitch(p: list[float], s: list[float], u: float) -> float:
    """Kernel of :class:`DingTwitch` (per physics step): return x at this step and advance E, C_N
    and x by one step (module docstring). ``u`` (the pool's latched input) is not used: the drive is
    the fraction latched by the last recruiting pulse (``s[3]``).
    ``p = [exp(-h / tau_c), exp(-h / 2 tau_c), h / tau_c, h, K_m, tau_1, tau_2,
    1 / (tau_1 + tau_2), R_0 - 1, tau_c]``,
    ``s = [E, C_N, x, u_drive, steps since the last recruiting pulse, pulsed]``."""
    e, cn, x, u = s[0], s[1], s[2], s[3]
    s[4] += 1.0
    if e < _REST and cn < _REST and x < _REST:
        return x
    decay, half, h_over, h, km, tau1, tau2, inv_sum, _, _ = p
    mid = (cn + 0.5 * e * h_over) * half
    m = mid / (km + mid)
    tau = tau1 + tau2 * m
    steady = u * m * inv_sum * tau
    s[2] = steady + (x - steady) * exp(-h / tau)
    s[1] = (cn + e * h_over) * decay
    s[0] = e * decay
    return x


def ding_twitch_pulse(p: list[float], s: list[float], u_pulse: float, u_pool: float) -> None:
    """Pulse kernel of :class:`DingTwitch`: a pulse recruiting ``u_pulse`` of the pool (``u_pool``:
    the pool's input after it) adds ``R_i`` to E and latches the drive; a pulse that recruits
    nothing changes nothing (no unit fires)."""
    if u_pulse <= 0.0:
        return
    r = 1.0 + p[8] * math.exp(-s[4] * p[3] / p[9]) if s[5] else 1.0
    s[0] += r
    s[3] = u_pool
    s[4] = 0.0
    s[5] = 1.0


class DingTwitch(Kernel):
    """Ding's twitch model as a pool's activation stage (module docstring): ``x`` in [0, 1), the
    pool's force as a fraction of its calcium-saturated force.

    ``tauc`` tau_c (s, Ca2+ time constant), ``tau1`` tau_1 (s, force decay without cross-bridges),
    ``tau2`` tau_2 (s, added by bound cross-bridges), ``km`` K_m (sensitivity of force to C_N),
    ``r0_offset`` R_0 - K_m (Ding: 1.04). Pulse-driven: :meth:`pulse` at every pulse of the pool's
    channels, :meth:`advance` every step. Kernels :func:`ding_twitch`, :func:`ding_twitch_pulse`.
    """

    pulse_driven = True
    param_names = (
        "decay",
        "half_decay",
        "h_over_tauc",
        "h",
        "km",
        "tau1",
        "tau2",
        "inverse_tau_sum",
        "r0_minus_1",
        "tauc",
    )
    state_names = ("E", "C_N", "x", "u_drive", "steps_since_pulse", "pulsed")
    kernel = staticmethod(ding_twitch)
    pulse_kernel = staticmethod(ding_twitch_pulse)

    def __init__(
        self,
        tauc: float = DING_2003["tauc"],
        tau1: float = DING_2003["tau1"],
        tau2: float = DING_2003["tau2"],
        km: float = DING_2003["km"],
        r0_offset: float = DING_2003["r0_offset"],
    ):
        self.tauc, self.tau1 = positive("twitch.tauc", tauc), positive("twitch.tau1", tau1)
        self.tau2, self.km = positive("twitch.tau2", tau2), positive("twitch.km", km)
        self.r0_offset = positive("twitch.r0_offset", r0_offset)
        self.p = [0.0] * len(self.param_names)
        self.s = [0.0] * len(self.state_names)

    @property
    def x(self) -> float:
        return self.s[2]

    @property
    def r0(self) -> float:
        return self.km + self.r0_offset

    def bind(self, dt: float) -> None:
        h = positive("timestep", dt)
        self.p[:] = [
            math.exp(-h / self.tauc),
            math.exp(-0.5 * h / self.tauc),
            h / self.tauc,
            h,
            self.km,
            self.tau1,
            self.tau2,
            1.0 / (self.tau1 + self.tau2),
            self.r0 - 1.0,
            self.tauc,
        ]
        self.reset()

    def reset(self) -> None:
        self.s[:] = [0.0] * len(self.state_names)

    def advance(self, u: float) -> None:
        ding_twitch(self.p, self.s, u)

    def pulse(self, u_pulse: float, u_pool: float) -> None:
        ding_twitch_pulse(self.p, self.s, u_pulse, u_pool)

    # ------------------------------------------------------------ closed forms (tests, calibration)
    def single_twitch_calcium(self, t: float) -> float:
        """C_N(t) after one pulse at t = 0 from rest: ``(t / tau_c) exp(-t / tau_c)`` (peak 1/e at
        tau_c)."""
        return (t / self.tauc) * math.exp(-t / self.tauc) if t > 0.0 else 0.0

    def mean_calcium(self, frequency: float) -> float:
        """Mean of C_N over a period of a steady train at ``frequency`` (Hz): each pulse adds R
        tau_c to the integral of C_N (eq 1 is linear in C_N), so the mean is ``R f tau_c`` with
        ``R = 1 + (R_0 - 1) exp(-1 / (f tau_c))``."""
        f = positive("frequency", frequency)
        return (1.0 + (self.r0 - 1.0) * math.exp(-1.0 / (f * self.tauc))) * f * self.tauc

    def fused_force(self, frequency: float) -> float:
        """x of a train at ``frequency`` (full recruitment) if C_N were held at its mean
        (:meth:`mean_calcium`): ``m (tau_1 + tau_2 m) / (tau_1 + tau_2)``; the limit of the
        steady mean force at high rates, where C_N barely varies within a period."""
        c = self.mean_calcium(frequency)
        m = c / (self.km + c)
        return m * (self.tau1 + self.tau2 * m) / (self.tau1 + self.tau2)


def train_response(
    params: dict[str, float] | None = None,
    frequency: float = 20.0,
    duration: float = 2.0,
    dt: float = 0.001,
    settle: float = 1.0,
) -> tuple[float, float]:
    """Steady response of one fully recruited pool with twitch ``params`` (``DingTwitch`` keywords)
    to a train at ``frequency`` (Hz; pulse n at the first step at or after n / f, as the stimulator
    places them): (mean x, RMS of x about its mean as a fraction of the mean) over the whole periods
    after ``settle`` s. For calibration and tests; no MuJoCo involved."""
    tw = DingTwitch(**(params or {}))
    tw.bind(dt)
    n_steps = round(duration / dt)
    xs, k_next, n = [], 0, 0
    for k in range(n_steps):
        if k >= k_next:
            tw.pulse(1.0, 1.0)
            n += 1
            k_next = math.ceil(n / (frequency * dt) - 1e-9)
        xs.append(tw.s[2])
        ding_twitch(tw.p, tw.s, 1.0)
    first = math.ceil(settle * frequency - 1e-9)
    start = math.ceil(first / (frequency * dt) - 1e-9)
    whole = math.floor((n_steps * dt) * frequency) - first
    stop = math.ceil((first + max(whole, 1)) / (frequency * dt) - 1e-9)
    window = xs[start:stop]
    mean = math.fsum(window) / len(window)
    ripple = (
        math.sqrt(math.fsum((x - mean) ** 2 for x in window) / len(window)) / mean
        if mean > 0
        else math.nan
    )
    return mean, ripple
