"""Paper 004's tracking controllers: RISE with channel transitions (Ch. 4) and switched sliding-mode
control (Ch. 5): the chi blending, the channel sequence, the kernels."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fesmj import ParameterError
from fesmj.controllers import AsyncRISE, Switched
from fesmj.parts.trajectories import Sinusoid

from .conftest import FakeRig, assert_kernel_is_pure

CHANNELS = ("ch1", "ch2", "ch3", "ch4")
REF = Sinusoid(math.radians(5.0), math.radians(50.0), 2.0)


def readings(n: int, dt: float = 0.001) -> list[list[float]]:
    t = np.arange(n) * dt
    return [[0.2 * math.sin(2.0 * v), 0.4 * math.cos(2.0 * v)] for v in t]


def run(ctl, n: int, dt: float = 0.001) -> np.ndarray:
    ctl.bind(FakeRig(), dt)
    return np.array(
        [list(ctl.compute(k * dt, y)) + list(ctl.signals) for k, y in enumerate(readings(n, dt))]
    )


def test_rise_transitions_blend_continuously_and_each_pulse_gets_the_whole_input():
    ctl = AsyncRISE(
        REF,
        ks=20.0,
        alpha1=2.0,
        alpha2=2.0,
        beta=10.0,
        nu0=30.0,
        channels=CHANNELS,
        frequency=16.0,
        transition=0.008,
    )
    out = run(ctl, 2000)
    v = out[:, 4 + 4]  # the signal "output" (V)
    np.testing.assert_allclose(
        out[:, :4].sum(axis=1), v, rtol=1e-12, atol=1e-12
    )  # (4-15): V_i + V_j = V
    weights = out[:, :4] / v[:, None]
    assert (
        np.max(np.abs(np.diff(weights, axis=0))) < 0.25
    )  # (4-16): no jump, at most pi/16 per ms over 8 ms
    slot = 1.0 / 64.0
    for m in range(1, 100):  # each channel's pulse step: the whole V on it
        k = math.ceil(m * slot / 0.001 - 1e-9)
        assert weights[k, m % 4] == pytest.approx(1.0)
    chi = out[:, 4 + 6]
    assert chi.max() > 0.99 and np.count_nonzero(chi) < 0.6 * len(chi)
    assert out[0, 4 + 3] == 30.0  # nu(0) = nu0


def test_rise_on_one_channel_is_rise_without_switching():
    ctl = AsyncRISE(
        REF, ks=20.0, alpha1=2.0, alpha2=2.0, beta=10.0, channels=("quadriceps",), frequency=64.0
    )
    out = run(ctl, 500)
    np.testing.assert_array_equal(out[:, 0], out[:, 1 + 4])
    np.testing.assert_array_equal(out[:, 1 + 6], 0.0)


def test_switched_control_follows_the_interleaving_with_each_channels_gains():
    gains = [1.0, 2.0, 3.0, 4.0]
    ctl = Switched(
        REF,
        alpha0=1.0,
        alpha1=2.0,
        k1=gains,
        k2=gains,
        k3=[0.5, 1.0, 1.5, 2.0],
        channels=CHANNELS,
        frequency=16.0,
    )
    out = run(ctl, 1000)
    active = out[:, 4 + 5].astype(int) - 1
    t = np.arange(1000) * 0.001
    np.testing.assert_array_equal(active, np.floor(t * 64.0 + 1e-9).astype(int) % 4)
    for k in range(1000):
        nonzero = np.nonzero(out[k, :4])[0]
        assert set(nonzero) <= {active[k]}
        e2 = out[k, 4 + 4]
        assert out[k, active[k]] == pytest.approx(
            2.0 * gains[active[k]] * e2 + 0.5 * gains[active[k]] * np.sign(e2)
        )


def test_kernels_are_pure_and_bad_settings_are_refused():
    y = readings(300)
    for ctl in (
        AsyncRISE(REF, 20.0, 2.0, 2.0, 10.0, channels=CHANNELS),
        Switched(REF, 1.0, 2.0, 3.0, 3.0, 1.0),
    ):
        ctl.bind(FakeRig(), 0.001)
        assert_kernel_is_pure(ctl, y, 50)
    with pytest.raises(ParameterError, match="transition"):
        AsyncRISE(
            REF, 20.0, 2.0, 2.0, 10.0, channels=CHANNELS, frequency=16.0, transition=0.02
        ).bind(FakeRig(), 0.001)
    with pytest.raises(ParameterError, match="k3"):
        Switched(REF, 1.0, 2.0, 3.0, 3.0, [1.0, 2.0])
