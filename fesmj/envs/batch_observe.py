"""The observations, rewards and truncations of the simulations a vector environment's batch has
just stepped (:class:`fesmj.envs.FesVectorEnv`), in one compiled call: the numbers of
:meth:`FesEnv._observation <fesmj.envs.gym_env.FesEnv._observation>` and
:meth:`FesEnv.reward <fesmj.envs.gym_env.FesEnv.reward>`, operation for operation (the time
``k dt``, the readings, the reference rows at ``ceil(k / every)`` of the episode's table, the
squared scaled error ``x * x`` and the stimulation cost's mean of squared fractions as
``math.fsum``'s correctly rounded sum: :func:`fesmj.engine.numba_calls.exact_sum`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from fesmj.engine.numba_calls import exact_sum, njit_cached

_OBSERVE: dict[str, Any] = {}


def observe_kernel(
    STATUS, K, READ, TABLE, EVERY, END, dt, CMD, LIMITS, WEIGHTS, angle, scale, OBS, REW, TRUNC
):
    """For each ``i`` with ``STATUS[i]`` 1 or 2 (stepped): ``OBS[i] = [K[i] dt, READ[i],
    TABLE[i, ceil(K[i] / EVERY[i])]]``, ``REW[i] = -(x x) - WEIGHTS[i] mean((CMD[i] /
    LIMITS[i])^2)`` with ``x = (OBS[i, 1 + n] - READ[i, angle]) / scale`` (``n`` readings), and
    ``TRUNC[i] = K[i] >= END[i]``."""
    n_read, n_out = READ.shape[1], CMD.shape[1]
    squares = np.empty(n_out)
    for i in range(len(K)):
        if STATUS[i] != 1 and STATUS[i] != 2:
            continue
        k = K[i]
        OBS[i, 0] = k * dt
        for j in range(n_read):
            OBS[i, 1 + j] = READ[i, j]
        row = -(-k // EVERY[i])
        for j in range(TABLE.shape[2]):
            OBS[i, 1 + n_read + j] = TABLE[i, row, j]
        for j in range(n_out):
            f = CMD[i, j] / LIMITS[i, j]
            squares[j] = f * f
        x = (OBS[i, 1 + n_read] - READ[i, angle]) / scale
        REW[i] = -(x * x) - WEIGHTS[i] * (exact_sum(squares) / n_out)
        TRUNC[i] = k >= END[i]


def observe():
    """:func:`observe_kernel` compiled (numba, cached on disk), once per process."""
    if "fn" not in _OBSERVE:
        _OBSERVE["fn"] = njit_cached(observe_kernel)
    return _OBSERVE["fn"]
