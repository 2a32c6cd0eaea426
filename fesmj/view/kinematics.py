"""The Rerun sink's 3D frames: for each frame of a batch, MuJoCo's own ``mj_kinematics`` and
``mj_tendon`` on the sink's ``MjData``, the body positions, orientations and tendon wrap points
copied out, in one numba loop (MuJoCo's C functions called from numba as the compiled loop calls
``mj_step``, :func:`fesmj.engine.numba_calls.mujoco_call`; cached by numba, ``cache=True``). A
Python loop over the frames costs about 20 us per frame in ``MjData`` copies, more than the
kinematics.
"""

from __future__ import annotations

import numba
import numpy as np

from fesmj.engine.numba_calls import mujoco_call

_KINEMATICS = mujoco_call("mj_kinematics")
_TENDON = mujoco_call("mj_tendon")


@numba.njit(cache=True)
def _frames(m, d, qpos, d_qpos, d_xpos, d_xquat, d_wrap, d_adr, d_num, out):
    xpos, xquat, wrap, adr, num = out
    tendons = wrap.shape[1] > 0
    for r in range(qpos.shape[0]):
        d_qpos[:] = qpos[r]
        _KINEMATICS(m, d)
        xpos[r] = d_xpos
        xquat[r] = d_xquat
        if tendons:
            _TENDON(m, d)
            wrap[r] = d_wrap
            adr[r] = d_adr
            num[r] = d_num


def frames(model, data, qpos: np.ndarray, tendons: bool):
    """``(xpos, xquat, wrap_xpos, ten_wrapadr, ten_wrapnum)`` per row of ``qpos`` (``(n, nq)``):
    ``data`` (an ``MjData`` of ``model``, scratch) set to each row and run through MuJoCo's
    ``mj_kinematics`` (and ``mj_tendon`` when ``tendons``); shapes ``(n,) + data.<field>.shape``
    (the tendon arrays empty without ``tendons``)."""
    n = len(qpos)
    wrap_shape = (n,) + data.wrap_xpos.shape if tendons else (n, 0, 3)
    count = model.ntendon if tendons else 0
    out = (
        np.empty((n,) + data.xpos.shape),
        np.empty((n,) + data.xquat.shape),
        np.empty(wrap_shape),
        np.empty((n, count), dtype=data.ten_wrapadr.dtype),
        np.empty((n, count), dtype=data.ten_wrapnum.dtype),
    )
    _frames(
        model._address,
        data._address,
        np.ascontiguousarray(qpos, dtype=np.float64),
        data.qpos,
        data.xpos,
        data.xquat,
        data.wrap_xpos if tendons else np.empty((0, 3)),
        data.ten_wrapadr if tendons else np.empty(0, dtype=data.ten_wrapadr.dtype),
        data.ten_wrapnum if tendons else np.empty(0, dtype=data.ten_wrapnum.dtype),
        out,
    )
    return out
