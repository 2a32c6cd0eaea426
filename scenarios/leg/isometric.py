"""Isometric identification of a stimulated muscle from load-cell torque (paper 001 section 5:
Sharma, Kirsch, Alibeji, Dixon 2017), and the offline run of the fatigue-compensation controller's
estimator on a command sequence.

The identified model is paper 001's: recruitment
``sat[v] = clip((v - v_min) / (v_max - v_min), 0, 1)`` (eq 6), activation
``2 x' = -w x + w sat[v(t - d)]`` (eq 5, with a delay d), Riener fatigue
``phi' = (phi_min - phi) x / T_f + (1 - phi)(1 - x) / T_r`` (eq 7), and, the joint being locked
(f_L, f_V constant), torque ``A phi x`` with A the unfatigued saturated torque (N m). The data are
three sessions ("days", each on a rested muscle; :class:`Day`): a recruitment series of trains, a
step at saturation, and a fatigue day (potentiation trains, minutes at saturation, recovery trains);
:class:`Protocol` holds the timing the fits need.

Fits, first as the paper does them, then corrected for the biases its assumptions leave on the
virtual legs (both are returned by :func:`identify`; the corrected ones are the estimates):

* paper: step with phi = 1; fatigue ``phi_min + (1 - phi_min) exp(-t / T_f)`` over the fatiguing
  train (phi(0) = 1, x = 1); recovery ``1 + (phi_r0 - 1) exp(-t / T_r)`` through the peaks of the
  normalised torque of the 1-s trains, phi_r0 the first peak (x = 0 assumed between them);
  recruitment from the raw train responses.
* corrected: the measured torque is fitted with the identified model itself, ``A phi_hat(t)
  x_hat(t)``, where x_hat is the first-order response (with the delay d) to the delivered current
  through the estimated recruitment (:func:`activation`), and phi_hat integrates eq (7) with x_hat
  (:func:`fesmj.parts.muscle.fatigue.riener_trajectory`), so that
  - EMD: the delay is fitted (a delay-free first order would read the dead time as a slower w);
  - activation during short trains: a 1-s train reaches only x = 1 - exp(-w/2), 0.96 at w = 6.67,
    which the paper's peaks read as fatigue; the model's x_hat has it;
  - recovery during the recovery trains: the trains fatigue the muscle again (x is not 0), which
    the paper's exponential reads as a slower recovery (T_r too long by up to 2x on a leg with
    T_f = 20 s); the model integrates it, with T_r and phi_r0 (phi at the end of the 3 min) fitted;
  - potentiation fatigues the legs by 6-27 % before the 3 min: phi(0) is fitted, not 1;
  - fatigue during the step (phi down to 0.92 on Subject 2) lowers A and makes the rise look faster;
    during the recruitment series (phi down to 0.61) it bends the curve: both fits use phi_hat.
  The fits depend on each other's results, so they are iterated (block coordinate descent from the
  paper's values) until the estimates move by less than ``converged`` (relative, default 1e-5), at
  most ``max_passes`` (default 20) passes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from fesmj.parts.muscle.fatigue import riener_trajectory


def least_squares(*args, **kwargs):
    """``scipy.optimize.least_squares``, imported on first use (scipy costs about 1 s to import,
    which every fresh worker process of a sweep would otherwise pay when the registry loads this
    module)."""
    from scipy.optimize import least_squares as fit

    return fit(*args, **kwargs)


PARAMETERS = (
    "w",
    "T_f",
    "T_r",
    "phi_min",
    "v_min",
    "v_max",
)  #: the identified parameters (Table 1's)


@dataclass
class Day:
    """What the experimenter keeps of a session: time (s), measured torque (N m), delivered current
    (mA), sampled every ``dt`` s."""

    t: np.ndarray
    torque: np.ndarray
    current: np.ndarray
    dt: float


@dataclass(frozen=True)
class Protocol:
    """The timing of the sessions the fits need (s; amplitudes in mA): the recruitment trains'
    amplitudes and onsets, the response window of a train (its mean torque over the window is the
    train's response; the recovery fit uses the same window), the start and end of the fatiguing
    train, and the onsets of the recovery trains."""

    amplitudes: tuple[float, ...]
    recruitment_onsets: tuple[float, ...]
    window: float
    fatigue_on: float
    fatigue_off: float
    recovery_onsets: tuple[float, ...]


@dataclass
class Estimates:
    """The identified model: recruitment (v_min, v_max, mA), saturated torque A (N m), activation
    rate w (1/s) and delay (s), fatigue (T_f, T_r in s, phi_min), phi at the start of the fatiguing
    train (phi0) and of the recovery (phi_r0), and the RMS of each fit (normalised torque)."""

    v_min: float
    v_max: float
    A: float
    w: float
    delay: float
    T_f: float
    phi_min: float
    T_r: float
    phi0: float = 1.0
    phi_r0: float = 1.0
    fit_rms: dict[str, float] = field(default_factory=dict)

    def vector(self) -> np.ndarray:
        return np.array(
            [self.v_min, self.v_max, self.A, self.w, self.delay, self.T_f, self.phi_min, self.T_r]
        )


# ---------------------------------------------------------------- the identified model, vectorised


def recruitment(v: np.ndarray, v_min: float, v_max: float) -> np.ndarray:
    """sat[v] of paper 001 eq (6)."""
    return np.clip((v - v_min) / (v_max - v_min), 0.0, 1.0)


def activation(t: np.ndarray, u: np.ndarray, w: float, delay: float) -> np.ndarray:
    """x(t) of ``2 x' = -w x + w u(t - delay)`` (x(0) = 0) for the piecewise-constant input sampled
    as ``u`` (a change between samples k-1 and k happens at t[k]), by superposing exact step
    responses, so the delay is continuous."""
    x = np.zeros_like(t)
    changes = np.nonzero(np.diff(u, prepend=0.0))[0]
    for k in changes:
        start = t[k] + delay
        i = int(np.searchsorted(t, start, side="right"))
        x[i:] -= (u[k] - (u[k - 1] if k else 0.0)) * np.expm1(-0.5 * w * (t[i:] - start))
    return x


def model_states(day: Day, est: Estimates, phi0: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """x_hat and phi_hat over a day (phi_hat(0) = ``phi0``) with the current estimates."""
    x = activation(day.t, recruitment(day.current, est.v_min, est.v_max), est.w, est.delay)
    return x, riener_trajectory(x, day.dt, est.T_f, est.T_r, est.phi_min, phi0)


def _in_windows(t: np.ndarray, onsets: Sequence[float], window: float) -> list[np.ndarray]:
    return [(t >= on) & (t < on + window) for on in onsets]


# ---------------------------------------------------------------- the fits


def train_responses(day: Day, onsets: Sequence[float], window: float) -> np.ndarray:
    """Mean torque over ``window`` s from each train's onset (activation is linear in sat[v], so any
    fixed window gives sat[v] times one constant)."""
    return np.array([day.torque[m].mean() for m in _in_windows(day.t, onsets, window)])


def fit_recruitment(r: np.ndarray, v: np.ndarray) -> tuple[float, float, float]:
    """Breakpoints of ``c sat[v]`` through the train responses ``r``: a grid over (v_min, v_max)
    with c by linear least squares (:func:`recruitment_grid_start`), refined by ``least_squares``.
    Returns (v_min, v_max, rms of the fit relative to c)."""
    a0, b0, c0 = recruitment_grid_start(r, v)
    fit = least_squares(
        lambda p: p[2] * recruitment(v, p[0], p[1]) - r,
        [a0, b0, c0],
        x_scale=[1.0, 1.0, c0],
        bounds=([0.0, 0.0, 0.0], [100.0, 100.0, np.inf]),
    )
    a, b, c = fit.x
    return float(a), float(b), float(np.sqrt(np.mean(fit.fun**2)) / c)


def recruitment_fit_on_grid(
    r: np.ndarray, v: np.ndarray, a: float, b: float
) -> tuple[float, float]:
    """``(c, cost)`` of ``c sat[v; a, b]`` through ``r``: ``c = s.r / s.s`` (linear least squares,
    ``s.s`` at least 1e-12) and ``cost = sum (r - c s)^2``."""
    s = recruitment(v, a, b)
    c = float(s @ r / max(s @ s, 1e-12))
    return c, float(np.sum((r - c * s) ** 2))


def recruitment_grid_start(r: np.ndarray, v: np.ndarray) -> tuple[float, float, float]:
    """``(v_min, v_max, c)`` of the smallest :func:`recruitment_fit_on_grid` cost over the 1-mA grid
    from the first amplitude to the last, v_max more than 2 mA above v_min (the first pair in
    row-major order on a tie). All pairs are evaluated at once as arrays; the few whose cost is
    within 1e-9 (relative) of the smallest are evaluated again one at a time, as a loop over the
    pairs would, so the chosen pair and its c are the loop's to the bit (a matrix product's sums
    may round differently from a dot product's)."""
    grid = np.arange(v[0], v[-1], 1.0)
    ia, ib = np.nonzero(grid[None, :] > grid[:, None] + 2.0)  # row-major: the loop's order
    a, b = grid[ia], grid[ib]
    s = np.clip((v[None, :] - a[:, None]) / (b - a)[:, None], 0.0, 1.0)
    c = (s @ r) / np.maximum(np.einsum("ij,ij->i", s, s), 1e-12)
    cost = np.sum((r[None, :] - c[:, None] * s) ** 2, axis=1)
    least = float(cost.min())
    best = None
    for k in np.nonzero(cost <= least + 1e-9 * least + 1e-15 * float(r @ r))[0]:
        c_k, cost_k = recruitment_fit_on_grid(r, v, a[k], b[k])
        if best is None or cost_k < best[0]:
            best = (cost_k, a[k], b[k], c_k)
    _, a0, b0, c0 = best
    return float(a0), float(b0), c0


def fit_step(day: Day, est: Estimates, phi: np.ndarray | None) -> tuple[float, float, float, float]:
    """(A, w, delay, rms of the normalised fit) of ``A phi(t) x(t; w, delay)`` over the step day
    (the train at saturation: sat[v] = 1 during it; ``phi`` None: phi = 1, the paper's fit)."""
    u = (day.current > 0).astype(float)
    phi = np.ones_like(day.t) if phi is None else phi
    y = day.torque

    def residual(p):
        return p[0] * phi * activation(day.t, u, p[1], p[2]) - y

    fit = least_squares(
        residual,
        [est.A, est.w, est.delay],
        x_scale=[est.A, est.w, 0.01],
        bounds=([0.0, 0.5, 0.0], [np.inf, 100.0, 0.5]),
    )
    A, w, d = fit.x
    return float(A), float(w), float(d), float(np.sqrt(np.mean(fit.fun**2)) / A)


def fit_fatigue_paper(day: Day, A: float, f_on: float, f_off: float) -> tuple[float, float, float]:
    """Paper: ``phi_min + (1 - phi_min) exp(-t / T_f)`` through the normalised torque of the
    fatiguing train [f_on, f_off). Returns (T_f, phi_min, rms)."""
    m = (day.t >= f_on) & (day.t < f_off)
    t, y = day.t[m] - f_on, day.torque[m] / A
    fit = least_squares(
        lambda p: p[1] + (1.0 - p[1]) * np.exp(-t / p[0]) - y,
        [30.0, 0.2],
        bounds=([1.0, 0.0], [1e4, 1.0]),
    )
    return float(fit.x[0]), float(fit.x[1]), float(np.sqrt(np.mean(fit.fun**2)))


def fit_fatigue(
    day: Day, est: Estimates, x: np.ndarray, f_on: float, f_off: float
) -> tuple[float, float, float, float]:
    """Corrected: ``x_hat(t) phi(t)`` with phi from eq (7) driven by x_hat over the fatiguing train,
    phi(0) free (potentiation). Returns (T_f, phi_min, phi0, rms)."""
    m = (day.t >= f_on) & (day.t < f_off)
    xm, y = x[m], day.torque[m] / est.A

    def residual(p):
        return xm * riener_trajectory(xm, day.dt, p[0], est.T_r, p[1], p[2]) - y

    fit = least_squares(
        residual,
        [est.T_f, est.phi_min, est.phi0],
        x_scale=[est.T_f, 0.1, 0.1],
        bounds=([1.0, 1e-9, 0.0], [1e4, 1.0, 1.0]),
    )
    T_f, phi_min, phi0 = fit.x
    return float(T_f), float(phi_min), float(phi0), float(np.sqrt(np.mean(fit.fun**2)))


def recovery_peaks(
    day: Day, A: float, onsets: Sequence[float], window: float, smooth: float = 0.05
) -> tuple[np.ndarray, np.ndarray]:
    """Peak of the normalised torque of each train (after a ``smooth``-s moving average, against the
    noise): their times and values."""
    n = max(1, round(smooth / day.dt))
    y = np.convolve(day.torque / A, np.ones(n) / n, mode="same")
    times, peaks = [], []
    for m in _in_windows(day.t, onsets, window):
        i = np.nonzero(m)[0]
        i = i[np.argmax(y[i])]
        times.append(day.t[i])
        peaks.append(y[i])
    return np.array(times), np.array(peaks)


def fit_recovery_paper(
    day: Day, A: float, onsets: Sequence[float], window: float
) -> tuple[float, float, float]:
    """Paper: ``1 + (phi_r0 - 1) exp(-t / T_r)`` through the train peaks, phi_r0 the first peak.
    Returns (T_r, phi_r0, rms)."""
    t, p = recovery_peaks(day, A, onsets, window)
    t = t - t[0]
    phi_r0 = float(p[0])
    fit = least_squares(
        lambda q: 1.0 + (phi_r0 - 1.0) * np.exp(-t / q[0]) - p, [100.0], bounds=([1.0], [1e5])
    )
    return float(fit.x[0]), phi_r0, float(np.sqrt(np.mean(fit.fun**2)))


def fit_recovery(
    day: Day, est: Estimates, x: np.ndarray, f_off: float, onsets: Sequence[float], window: float
) -> tuple[float, float, float]:
    """Corrected: ``x_hat phi`` over the recovery trains' windows, phi from eq (7) driven by x_hat
    from the end of the fatiguing train (phi_r0 there and T_r fitted; T_f, phi_min from the fatigue
    fit). Returns (T_r, phi_r0, rms)."""
    start = int(np.searchsorted(day.t, f_off))
    t, xs, y = day.t[start:], x[start:], day.torque[start:] / est.A
    m = np.zeros(len(t), dtype=bool)
    for w in _in_windows(t, onsets, window):
        m |= w

    def residual(p):
        return (xs * riener_trajectory(xs, day.dt, est.T_f, p[0], est.phi_min, p[1]) - y)[m]

    fit = least_squares(
        residual, [est.T_r, est.phi_r0], x_scale=[est.T_r, 0.1], bounds=([1.0, 0.0], [1e5, 1.0])
    )
    return float(fit.x[0]), float(fit.x[1]), float(np.sqrt(np.mean(fit.fun**2)))


def train_fatigue(
    day: Day, x: np.ndarray, phi: np.ndarray, onsets: Sequence[float], window: float
) -> np.ndarray:
    """Per recruitment train, the activation-weighted mean of phi_hat over its response window
    (the factor by which fatigue scales that train's response); phi_hat itself below threshold."""
    out = []
    for m in _in_windows(day.t, onsets, window):
        out.append(float(phi[m] @ x[m] / x[m].sum()) if x[m].sum() > 1e-9 else float(phi[m].mean()))
    return np.array(out)


def identify(
    days: Mapping[str, Day], protocol: Protocol, max_passes: int = 20, converged: float = 1e-5
) -> tuple[Estimates, Estimates, int]:
    """The paper's fits, then the corrected ones iterated to convergence (module docstring) on the
    days ``"recruitment"``, ``"step"``, ``"fatigue"``: (paper, corrected, passes).

    BLAS runs on one thread meanwhile (``threadpoolctl.threadpool_limits``): the fits' products
    (Jacobians of up to 10^5 rows by 2-3 columns) gain nothing from more, while OpenBLAS's
    extra threads doubled the fit's CPU time on 2 cores; and the estimates no longer depend on how
    many threads BLAS would use (a product split over threads rounds differently: 1 and 2 threads
    give estimates up to 4e-7 apart, relative)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        return _identify(days, protocol, max_passes, converged)


def _identify(
    days: Mapping[str, Day], protocol: Protocol, max_passes: int, converged: float
) -> tuple[Estimates, Estimates, int]:
    """:func:`identify`'s fits."""
    P = protocol
    v = np.array(P.amplitudes)
    rec, step, fat = days["recruitment"], days["step"], days["fatigue"]
    r = train_responses(rec, P.recruitment_onsets, P.window)
    v_min, v_max, rms_a = fit_recruitment(r, v)
    start = Estimates(v_min, v_max, float(np.max(step.torque)), 10.0, 0.05, 30.0, 0.2, 100.0)
    A, w, d, rms_b = fit_step(step, start, None)
    T_f, phi_min, rms_c = fit_fatigue_paper(fat, A, P.fatigue_on, P.fatigue_off)
    T_r, phi_r0, rms_d = fit_recovery_paper(fat, A, P.recovery_onsets, P.window)
    paper = Estimates(
        v_min,
        v_max,
        A,
        w,
        d,
        T_f,
        phi_min,
        T_r,
        1.0,
        phi_r0,
        dict(recruitment=rms_a, step=rms_b, fatigue=rms_c, recovery=rms_d),
    )

    est = replace(paper, fit_rms={})
    passes = 0
    for n in range(1, max_passes + 1):
        passes = n
        before = est.vector()
        _, phi_step = model_states(step, est)
        est.A, est.w, est.delay, rms_b = fit_step(step, est, phi_step)
        x_fat, _ = model_states(fat, est)
        est.T_f, est.phi_min, est.phi0, rms_c = fit_fatigue(
            fat, est, x_fat, P.fatigue_on, P.fatigue_off
        )
        est.T_r, est.phi_r0, rms_d = fit_recovery(
            fat, est, x_fat, P.fatigue_off, P.recovery_onsets, P.window
        )
        x_rec, phi_rec = model_states(rec, est)
        est.v_min, est.v_max, rms_a = fit_recruitment(
            r / train_fatigue(rec, x_rec, phi_rec, P.recruitment_onsets, P.window), v
        )
        est.fit_rms = dict(recruitment=rms_a, step=rms_b, fatigue=rms_c, recovery=rms_d)
        if np.max(np.abs(est.vector() - before) / np.abs(before)) < converged:
            break
    return paper, est, passes


# ----------------------------------------------------------- the FC controller's estimator, offline


def estimated_fatigue(
    commands: np.ndarray,
    dt: float,
    est: Mapping[str, float],
    phi_hat0: float = 1.0,
    x_hat0: float = 0.0,
) -> tuple[np.ndarray, float]:
    """The fatigue-compensation controller's estimator (paper 001 eqs 15, 16, with its exact steps:
    ``x_hat <- x_hat + (sat_hat[v] - x_hat)(1 - exp(-w_hat dt / 2))``, phi_hat by
    :func:`~fesmj.parts.muscle.fatigue.riener_trajectory` with x_hat held) run offline on a command
    sequence (mA, one per control period ``dt``) with the estimates ``est`` (``w_hat``, ``T_f_hat``,
    ``T_r_hat``, ``phi_min_hat``, ``v_min_hat``, ``v_max_hat``), from x_hat(0) = ``x_hat0`` and
    phi_hat(0) = ``phi_hat0``: phi_hat at each command and after the last one. Gives paper 001
    Table 4's fatigue estimate for a PD trial; on an FC trial it reproduces the controller's own
    phi_hat (to about 1e-12)."""
    phi, _, end = _estimator(np.asarray(commands, dtype=float), dt, est, phi_hat0, x_hat0)
    return phi[:-1], end


def estimated_fatigue_end(
    commands: np.ndarray,
    dt: float,
    est: Mapping[str, float],
    phi_hat0: float = 1.0,
    block: int = 1 << 16,
) -> float:
    """phi_hat after the last command of :func:`estimated_fatigue`, computed ``block`` commands at a
    time (x_hat and phi_hat carried from block to block), so a 30-minute record needs a few MB."""
    phi, x = phi_hat0, 0.0
    for i in range(0, len(commands), block):
        _, x, phi = _estimator(np.asarray(commands[i : i + block], dtype=float), dt, est, phi, x)
    return float(phi)


def _estimator(
    v: np.ndarray, dt: float, est: Mapping[str, float], phi_hat0: float, x_hat0: float
) -> tuple[np.ndarray, float, float]:
    """(phi_hat at each command and after the last, x_hat after the last, phi_hat after the
    last)."""
    sat = np.clip((v - est["v_min_hat"]) / (est["v_max_hat"] - est["v_min_hat"]), 0.0, 1.0)
    a = 1.0 - math.exp(-0.5 * est["w_hat"] * dt)
    x = first_order_lag(sat, a, x_hat0)
    phi = riener_trajectory(x, dt, est["T_f_hat"], est["T_r_hat"], est["phi_min_hat"], phi_hat0)
    return phi, float(x[-1]), float(phi[-1])


def first_order_lag(u: np.ndarray, a: float, x0: float) -> np.ndarray:
    """``x[0] = x0``, ``x[k+1] = a u[k] + (1 - a) x[k]`` (the exact step of ``2 x' = -w (x - u)``
    with ``a = 1 - exp(-w dt / 2)``): ``len(u) + 1`` values. The same operations as
    ``scipy.signal.lfilter([a], [1, a - 1], u, zi=[(1 - a) x0])`` (equal to the bit), in a loop
    compiled by numba (cached on disk) instead of importing scipy.signal (1-1.7 s for a process)."""
    x = np.empty(len(u) + 1)
    _lag_loop()(np.ascontiguousarray(u, dtype=float), float(a), float(x0), x)
    return x


def _first_order_lag_loop(u, a, x0, x):
    """The loop of :func:`first_order_lag`, into ``x``."""
    c = 1.0 - a
    x[0] = x0
    for k in range(len(u)):
        x[k + 1] = c * x[k] + a * u[k]


_LAG_LOOP: list = []


def _lag_loop():
    """:func:`_first_order_lag_loop` compiled by ``numba.njit(cache=True)`` on first use (numba is
    imported then; without numba, the Python function)."""
    if not _LAG_LOOP:
        try:
            import numba
        except ImportError:
            _LAG_LOOP.append(_first_order_lag_loop)
        else:
            _LAG_LOOP.append(numba.njit(cache=True)(_first_order_lag_loop))
    return _LAG_LOOP[0]
