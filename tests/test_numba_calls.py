"""fesmj.engine.numba_calls: MuJoCo's C functions called from numba code."""

from __future__ import annotations

import mujoco
import numba
import numpy as np

from fesmj.engine.numba_calls import mujoco_call

XML = """<mujoco><worldbody><body><joint name="hinge" type="hinge" axis="0 1 0"/>
<geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="1"/></body></worldbody></mujoco>"""


def test_mujoco_call_runs_the_c_function_as_the_python_binding_does():
    """``mujoco_call("mj_kinematics")`` in a jitted function gives the body positions that
    ``mujoco.mj_kinematics`` gives, bit for bit, and ``mj_step`` steps as ``mujoco.mj_step``."""
    kinematics, step = mujoco_call("mj_kinematics"), mujoco_call("mj_step")
    assert mujoco_call("mj_step") is step  # one intrinsic per name

    @numba.njit
    def run(m, d, n):
        kinematics(m, d)
        for _ in range(n):
            step(m, d)

    model = mujoco.MjModel.from_xml_string(XML)
    ours, theirs = mujoco.MjData(model), mujoco.MjData(model)
    for data in (ours, theirs):
        data.qpos[0], data.qvel[0] = 0.4, -1.0
    run(model._address, ours._address, 25)
    mujoco.mj_kinematics(model, theirs)
    for _ in range(25):
        mujoco.mj_step(model, theirs)
    assert np.array_equal(ours.qpos, theirs.qpos) and np.array_equal(ours.qvel, theirs.qvel)
    assert ours.time == theirs.time > 0.0
    assert np.array_equal(ours.xpos, theirs.xpos)
