"""Crank-driven legs as closed kinematic chains: the configuration for a crank angle, the torque
transfer ratios, and the 1-DoF dynamics of each side (e.g. a rider's legs on a split-crank
tricycle's pedals).

A *leg* is found from the model itself: a ``connect`` equality between a site on the rider's foot
and a site on a pedal. The 1-DoF joints between the foot and the world are the leg's joints (hip,
knee; an ankle held by an orthosis is no joint); the 1-DoF joint between the pedal and the world is
its crank. With the constraint satisfied (the residual ``r = x_foot - x_pedal = 0``) the leg's joint
angles ``theta`` are functions of the crank angle q, found here by Gauss-Newton on r with MuJoCo's
site Jacobians (``J_theta``, ``J_q``: columns of ``jac(foot) - jac(pedal)``):

    theta <- theta - pinv(J_theta) r                         (solve)
    T(q) = d theta / d q = -pinv(J_theta) J_q                 (torque transfer ratios)

By virtual work a joint torque tau_j gives the crank the torque ``T_j tau_j``, and a muscle of
tension F on a tendon of length L gives ``-F dL/dq = -F sum_j (dL/d theta_j) T_j`` (its crank
torque per newton, in m). With ``S = dq_full/dq`` (1 at the crank, T at the leg's joints) the side's
reduced dynamics are those of paper 003 eq (1) (Lagrange on the constraint manifold):

    M(q) = S^T M_full S,   G(q) = S^T g_full,   V(q, q') = M'(q) q' / 2     (so M' - 2V = 0)

:func:`home_keyframe` solves the chains of a model for given crank angles (the tricycle's keyframe
command is ``python -m fesmj.scenarios.tricycle.keyframe``).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from fesmj.errors import ModelFileError, ParameterError

_ONE_DOF = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))


@dataclass(frozen=True)
class Leg:
    """One closed chain: the ``connect`` equality ``equality`` between ``foot_site`` and
    ``pedal_site``; ``joints`` (the leg's 1-DoF joints, proximal first) and ``crank`` (joint
    names)."""

    equality: str
    foot_site: str
    pedal_site: str
    joints: tuple[str, ...]
    crank: str

    @property
    def side(self) -> str:
        """The crank's name without a leading ``crank_`` (``crank_left`` -> ``left``)."""
        return self.crank[len("crank_") :] if self.crank.startswith("crank_") else self.crank


def _joints_to_world(m: mujoco.MjModel, body: int) -> list[int]:
    out = []
    while body > 0:
        for j in range(
            int(m.body_jntadr[body]), int(m.body_jntadr[body]) + int(m.body_jntnum[body])
        ):
            if int(m.jnt_type[j]) not in _ONE_DOF:
                raise ModelFileError(
                    f"joint '{m.joint(j).name}' of a crank-driven leg is not a hinge or slide"
                )
            out.append(j)
        body = int(m.body_parentid[body])
    return out[::-1]


def find_legs(m: mujoco.MjModel) -> list[Leg]:
    """Every foot-to-pedal ``connect`` equality of the model (site-based), as a :class:`Leg`."""
    legs = []
    for e in range(m.neq):
        if int(m.eq_type[e]) != int(mujoco.mjtEq.mjEQ_CONNECT) or int(m.eq_objtype[e]) != int(
            mujoco.mjtObj.mjOBJ_SITE
        ):
            continue
        foot, pedal = int(m.eq_obj1id[e]), int(m.eq_obj2id[e])
        joints = _joints_to_world(m, int(m.site_bodyid[foot]))
        cranks = _joints_to_world(m, int(m.site_bodyid[pedal]))
        if len(cranks) != 1 or not joints:
            raise ModelFileError(
                f"equality '{m.equality(e).name}': expected a foot on a jointed leg and a pedal "
                f"on one crank joint, found {len(joints)} leg joints and {len(cranks)} crank joints"
            )
        legs.append(
            Leg(
                m.equality(e).name,
                m.site(foot).name,
                m.site(pedal).name,
                tuple(m.joint(j).name for j in joints),
                m.joint(cranks[0]).name,
            )
        )
    if not legs:
        raise ModelFileError(
            "no foot-to-pedal connect equality (site1 on the foot, site2 on the pedal) in the model"
        )
    return legs


class ClosedChain:
    """The kinematics of one :class:`Leg` on its own scratch ``MjData`` (the caller's is
    untouched)."""

    def __init__(self, model: mujoco.MjModel, leg: Leg):
        self.model, self.leg = model, leg
        self.data = mujoco.MjData(model)
        self.foot, self.pedal = model.site(leg.foot_site).id, model.site(leg.pedal_site).id
        self.qadr = [int(model.jnt_qposadr[model.joint(j).id]) for j in leg.joints]
        self.dofs = [int(model.jnt_dofadr[model.joint(j).id]) for j in leg.joints]
        crank = model.joint(leg.crank).id
        self.crank_qadr, self.crank_dof = (
            int(model.jnt_qposadr[crank]),
            int(model.jnt_dofadr[crank]),
        )
        self._jf, self._jp = np.zeros((3, model.nv)), np.zeros((3, model.nv))

    def _residual(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        m, d = self.model, self.data
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_jacSite(m, d, self._jf, None, self.foot)
        mujoco.mj_jacSite(m, d, self._jp, None, self.pedal)
        jac = self._jf - self._jp
        return (
            d.site_xpos[self.foot] - d.site_xpos[self.pedal],
            jac[:, self.dofs],
            jac[:, [self.crank_dof]],
        )

    def solve(
        self, q: float, guess: np.ndarray | None = None, tol: float = 1e-12, iterations: int = 50
    ) -> np.ndarray:
        """The leg's joint angles (rad) with its crank at ``q`` (rad): Gauss-Newton from ``guess``
        (default the model's ``home`` keyframe, else qpos0); raises if it does not converge."""
        d = self.data
        if guess is None:
            key = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_KEY, "home")
            d.qpos[:] = self.model.key_qpos[key] if key >= 0 else self.model.qpos0
        else:
            d.qpos[self.qadr] = guess
        d.qpos[self.crank_qadr] = q
        for _ in range(iterations):
            r, j_theta, _ = self._residual()
            if float(r @ r) < tol * tol:
                return d.qpos[self.qadr].copy()
            d.qpos[self.qadr] -= np.linalg.lstsq(j_theta, r, rcond=None)[0]
        raise ParameterError(
            f"crank angle of '{self.leg.crank}'",
            q,
            "an angle where the leg reaches its pedal "
            f"(the closed chain of '{self.leg.equality}' did not converge)",
        )

    def sweep(self, angles: np.ndarray) -> dict[str, np.ndarray]:
        """For each crank angle (rad, increasing): joint angles ``theta`` (n x joints), transfer
        ratios ``T`` (n x joints), tendon length derivatives ``dL_dq`` (n x ntendon, m/rad), reduced
        inertia ``M`` (kg m^2) and gravity torque ``G`` (N m, paper 003 eq 1 sign: the torque needed
        to hold the side still) -- each solved from the previous angle."""
        m, d = self.model, self.data
        n = len(angles)
        out = {
            "theta": np.zeros((n, len(self.dofs))),
            "T": np.zeros((n, len(self.dofs))),
            "dL_dq": np.zeros((n, m.ntendon)),
            "M": np.zeros(n),
            "G": np.zeros(n),
        }
        full = np.zeros((m.nv, m.nv))
        guess = None
        for i, q in enumerate(angles):
            guess = self.solve(float(q), guess)
            _, j_theta, j_q = self._residual()
            T = -np.linalg.lstsq(j_theta, j_q, rcond=None)[0][:, 0]
            S = np.zeros(m.nv)
            S[self.crank_dof], S[self.dofs] = 1.0, T
            d.qvel[:] = 0.0
            mujoco.mj_fwdPosition(m, d)
            mujoco.mj_fwdVelocity(m, d)
            mujoco.mj_fullM(m, d, full)
            ten_J = np.zeros((m.ntendon, m.nv))
            mujoco.mju_sparse2dense(ten_J, d.ten_J, m.ten_J_rownnz, m.ten_J_rowadr, m.ten_J_colind)
            out["theta"][i], out["T"][i], out["dL_dq"][i] = guess, T, ten_J @ S
            out["M"][i], out["G"][i] = S @ full @ S, S @ d.qfrc_bias
        return out


def solve_configuration(
    model: mujoco.MjModel, data: mujoco.MjData, cranks: dict[str, float]
) -> None:
    """Set every crank of ``cranks`` (joint name -> angle, rad) and solve each leg for it in
    ``data`` (other coordinates unchanged), then ``mj_forward``."""
    for leg in find_legs(model):
        if leg.crank not in cranks:
            continue
        chain = ClosedChain(model, leg)
        chain.data.qpos[:] = data.qpos
        theta = chain.solve(float(cranks[leg.crank]), chain.data.qpos[chain.qadr].copy())
        data.qpos[chain.qadr] = theta
        data.qpos[chain.crank_qadr] = cranks[leg.crank]
    mujoco.mj_forward(model, data)


def home_keyframe(model: mujoco.MjModel, cranks: dict[str, float]) -> np.ndarray:
    """qpos of the closed chains solved for ``cranks`` (from qpos0 / the current home keyframe)."""
    d = mujoco.MjData(model)
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
    d.qpos[:] = model.key_qpos[key] if key >= 0 else model.qpos0
    solve_configuration(model, d, cranks)
    return d.qpos.copy()
