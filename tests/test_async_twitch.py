"""Ding's twitch model as a pool stage (fesmj.parts.muscle.twitch): closed forms, a reference
integration, the force-frequency relation and the ripple of unfused contractions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fesmj import ParameterError
from fesmj.parts.muscle import DING_2003, DingTwitch
from fesmj.parts.muscle.twitch import ding_twitch, ding_twitch_pulse, train_response

DT = 0.001


def response(tw: DingTwitch, pulse_steps, n: int, u: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """x and C_N at the end of each of ``n`` steps with pulses at the steps in ``pulse_steps``."""
    tw.bind(DT)
    xs, cn = [], []
    for k in range(n):
        if k in pulse_steps:
            tw.pulse(u, u)
        tw.advance(u)
        xs.append(tw.x)
        cn.append(tw.s[1])
    return np.array(xs), np.array(cn)


def reference(tw: DingTwitch, pulses: list[float], end: float) -> np.ndarray:
    """Ding 2003 eqs (1)-(2), normalised, integrated with solve_ivp (rtol 1e-10) between pulses, at
    the step ends."""

    def rhs(t, y):
        e, cn, x = y
        m = cn / (tw.km + cn)
        return [
            -e / tw.tauc,
            (e - cn) / tw.tauc,
            m / (tw.tau1 + tw.tau2) - x / (tw.tau1 + tw.tau2 * m),
        ]

    y, out, last = [0.0, 0.0, 0.0], [], None
    for i, t0 in enumerate(pulses):
        y[0] += 1.0 if last is None else 1.0 + (tw.r0 - 1.0) * math.exp(-(t0 - last) / tw.tauc)
        last = t0
        t1 = pulses[i + 1] if i + 1 < len(pulses) else end
        ts = (np.arange(round(t0 / DT), round(t1 / DT)) + 1) * DT
        sol = solve_ivp(rhs, (t0, t1), y, rtol=1e-10, atol=1e-13, dense_output=True)
        out += list(sol.sol(ts)[2])
        y = list(sol.y[:, -1])
    return np.array(out)


def test_one_pulse_gives_the_closed_form_calcium_transient():
    tw = DingTwitch()
    _, cn = response(tw, {0}, 200)
    t = (np.arange(200) + 1) * DT
    np.testing.assert_allclose(cn, [tw.single_twitch_calcium(v) for v in t], rtol=1e-12, atol=1e-15)
    assert t[np.argmax(cn)] == pytest.approx(tw.tauc, abs=DT) and cn.max() == pytest.approx(
        math.exp(-1.0), rel=1e-3
    )


def test_a_pulse_train_matches_a_tight_reference_integration():
    tw = DingTwitch(tauc=0.011)
    pulses = [0.0, 0.05, 0.1, 0.125, 0.3]
    x, _ = response(tw, {round(p / DT) for p in pulses}, 500)
    ref = reference(tw, pulses, 0.5)
    assert np.max(np.abs(x - ref)) < 1e-3 * ref.max()  # 0.1 % of the peak at 1 ms steps


def test_mean_calcium_of_a_steady_train_is_the_closed_form():
    tw = DingTwitch()
    f = 25.0  # a period of exactly 40 steps
    _, cn = response(tw, set(range(0, 2000, 40)), 2000)
    assert np.mean(cn[1600:2000]) == pytest.approx(tw.mean_calcium(f), rel=2e-3)


def test_force_frequency_rises_and_saturates():
    rates = (8, 12, 16, 20, 32, 40, 64, 100)
    mean = [train_response(DING_2003, f, 2.0)[0] for f in rates]
    assert all(b > a for a, b in zip(mean, mean[1:], strict=False))
    gains = np.diff(mean) / np.diff(rates)
    assert gains[-1] < 0.1 * gains[0] and mean[-1] < 1.0
    assert mean[-1] == pytest.approx(DingTwitch().fused_force(100.0), rel=0.02)


def test_ripple_falls_with_rate_and_low_rates_are_unfused():
    ripple = [train_response({"tauc": 0.011}, f, 2.0)[1] for f in (8, 10, 12, 14, 16, 20, 40)]
    assert all(b < a for a, b in zip(ripple, ripple[1:], strict=False))
    assert ripple[0] > 0.2 and ripple[-1] < 0.005


def test_force_is_linear_in_the_recruited_fraction_and_a_pulse_recruiting_nothing_is_no_pulse():
    full, _ = response(DingTwitch(), set(range(0, 1000, 25)), 1000, u=1.0)
    part, _ = response(DingTwitch(), set(range(0, 1000, 25)), 1000, u=0.3)
    np.testing.assert_allclose(part, 0.3 * full, rtol=1e-12)
    tw = DingTwitch()
    tw.bind(DT)
    ding_twitch_pulse(tw.p, tw.s, 0.0, 0.0)
    assert tw.s == [0.0] * len(tw.s)
    assert ding_twitch(tw.p, tw.s, 1.0) == 0.0


def test_state_round_trips_and_the_parameters_are_checked():
    tw = DingTwitch()
    response(tw, {0, 30}, 60)
    state = tw.get_state()
    x = [ding_twitch(tw.p, tw.s, 1.0) for _ in range(20)]
    tw.set_state(state)
    assert [ding_twitch(tw.p, tw.s, 1.0) for _ in range(20)] == x
    with pytest.raises(ParameterError, match="twitch.tauc"):
        DingTwitch(tauc=0.0)
