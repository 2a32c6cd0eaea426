"""How the tricycle's virtual riders' derived values come from the rig and the literature (run
``python -m fesmj.scenarios.tricycle.rider`` to print them; the participant files and the rig's
README quote the results).

* **Passive hip and knee moments** (paper 002 eqs 2-3 form,
  :class:`fesmj.rig.passive.PassiveJointMoment`): the elastic part fitted, along the rig's closed
  chain (every crank angle), to the healthy passive moments of Riener and Edrich (1999, J Biomech
  32:539-544; angles in degrees, flexion positive, moments flexing positive, ankle held at 0 deg by
  the orthosis):

      M_hip  = exp(1.4655 - 0.0034 phi_K - 0.0750 phi_H)
               - exp(1.3403 - 0.0226 phi_K + 0.0305 phi_H) + 8.072
      M_knee = exp(1.800 - 0.0352 phi_K + 0.0217 phi_H)
               - exp(-3.971 + 0.0495 phi_K - 0.0128 phi_H) - 4.820

  (their knee term exp(2.220 - 0.150 phi_K) is below 0.04 N m over the cycling range, 37-117 deg,
  and left out). fesmj's form is one-joint: the fit absorbs the other joint's coupling along the
  path, which is exact for the one-DoF chain.
* **B_m (the cadence controller's lower bound of the muscles' control effectiveness, Property 4)**:
  the smallest crank torque per microsecond, over the FES region, of the unfatigued, fully
  activated, isometric muscles whose windows are open: sum_m sigma_m(q) T_m(q) F_m f_L,m(q) /
  (v_sat,m - v_th,m) (N m/us), with T_m the transfer ratio of
  :mod:`fesmj.scenarios.tricycle.crank_windows`.
"""

from __future__ import annotations

import math
import sys

import mujoco
import numpy as np
from scipy.optimize import least_squares

from fesmj.models import scene_path
from fesmj.parts.muscle import optimal_path_length
from fesmj.rig.closed_chain import ClosedChain, find_legs
from fesmj.scenarios.tricycle import common
from fesmj.scenarios.tricycle.crank_windows import transfer_ratios, window_table


def riener_edrich(phi_h: np.ndarray, phi_k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Passive elastic (hip, knee) flexing moments, N m, of Riener and Edrich (1999), angles in
    deg."""
    hip = (
        np.exp(1.4655 - 0.0034 * phi_k - 0.0750 * phi_h)
        - np.exp(1.3403 - 0.0226 * phi_k + 0.0305 * phi_h)
        + 8.072
    )
    knee = (
        np.exp(1.800 - 0.0352 * phi_k + 0.0217 * phi_h)
        - np.exp(-3.971 + 0.0495 * phi_k - 0.0128 * phi_h)
        - 4.820
    )
    return hip, knee


def fit_passive(model: mujoco.MjModel, crank: str = "crank_left") -> dict[str, dict[str, float]]:
    """k1 (N m/rad), k2 (1/rad), k3 (rad) of the leg's hip and knee (q = 90 deg - flexion, rad) such
    that their extending moments, carried to the crank by the transfer ratios, give the crank the
    torque of :func:`riener_edrich` along the chain's path (least squares over the revolution, both
    joints together: only that torque acts on the one-DoF chain), with a small weight on each
    joint's own misfit so that each joint stays close to its own moment. Also each joint's RMS
    misfit and the RMS misfit of the crank torque (N m)."""
    leg = next(x for x in find_legs(model) if x.crank == crank)
    sweep = ClosedChain(model, leg).sweep(np.radians(np.arange(0.0, 360.0, 2.0)))
    theta, T = sweep["theta"], sweep["T"]
    phi = 90.0 - np.degrees(theta)
    target = np.column_stack([-m for m in riener_edrich(phi[:, 0], phi[:, 1])])

    def moments(k):
        return np.column_stack(
            [
                -k[3 * j] * np.exp(-k[3 * j + 1] * theta[:, j]) * (theta[:, j] - k[3 * j + 2])
                for j in range(2)
            ]
        )

    def misfit(k):
        m = moments(k)
        return np.concatenate([np.sum(T * (m - target), axis=1), 0.3 * (m - target).ravel()])

    fit = least_squares(
        misfit, [2.0, 1.0, 0.0, 4.0, 0.1, 0.8], bounds=([0, 0, -2] * 2, [200, 5, 2] * 2)
    )
    m = moments(fit.x)
    out = {
        joint: {
            "k1": float(fit.x[3 * j]),
            "k2": float(fit.x[3 * j + 1]),
            "k3": float(fit.x[3 * j + 2]),
            "rms_misfit_Nm": float(np.sqrt(np.mean((m[:, j] - target[:, j]) ** 2))),
            "range_Nm": float(np.ptp(target[:, j])),
        }
        for j, joint in enumerate(leg.joints)
    }
    crank_torque = np.sum(T * target, axis=1)
    out["crank"] = {
        "rms_misfit_Nm": float(np.sqrt(np.mean(np.sum(T * (m - target), axis=1) ** 2))),
        "range_Nm": float(np.ptp(crank_torque)),
    }
    return out


def effectiveness_lower_bound(name: str, threshold: float = 0.5) -> dict[str, float]:
    """B_m of participant ``name`` per side (module docstring), N m/us."""
    model = mujoco.MjModel.from_xml_path(str(scene_path(common.RIG)))
    ratios = transfer_ratios(model)
    p = common.participant(name)
    out = {}
    for x in common.SIDES:
        crank = ratios[f"crank_{x}"]
        total = np.zeros(len(crank["angles"]))
        for c in common.channels(name):
            if not c.endswith(x):
                continue
            mu = p.muscles[c]
            T = crank[f"T_{c}_tendon"]
            total += (
                window_table(T, threshold)
                * T
                * mu["max_force"]
                * _force_length(model, c, mu)
                / (mu["saturation"] - mu["threshold"])
            )
        out[x] = float(np.min(total[total > 0.0])) if np.any(total > 0.0) else math.nan
    return out


def _force_length(model: mujoco.MjModel, actuator: str, mu: dict) -> np.ndarray:
    """f_L of the muscle at every crank angle of the grid (rigid tendon, Hatze,
    fesmj.parts.muscle.force)."""
    aid = model.actuator(actuator).id
    leg = next(x for x in find_legs(model) if actuator.endswith(x.side))
    chain = ClosedChain(model, leg)
    angles = np.arange(720) * (2.0 * math.pi / 720)
    theta = chain.sweep(angles)["theta"]
    fl = mu["force_length"]
    l_opt_path = optimal_path_length(model, aid, fl["optimal_pose"])
    d = mujoco.MjData(model)
    lengths = []
    for q, th in zip(angles, theta, strict=True):
        d.qpos[chain.qadr], d.qpos[chain.crank_qadr] = th, q
        mujoco.mj_fwdPosition(model, d)
        lengths.append(float(d.actuator_length[aid]))
    z = (np.array(lengths) - l_opt_path) / (fl["width"] * fl["optimal_fiber_length"])
    return np.exp(-z * z)


def main() -> None:
    model = mujoco.MjModel.from_xml_path(str(scene_path(common.RIG)))
    print(
        "passive elastic moments fitted to Riener and Edrich (1999) along the chain (paper 002 "
        "form):"
    )
    for joint, k in fit_passive(model).items():
        values = (
            f"k1 = {k['k1']:.3f} N m/rad, k2 = {k['k2']:.3f} 1/rad, k3 = {k['k3']:.3f} rad; "
            if "k1" in k
            else ""
        )
        print(
            f"  {joint}: {values}RMS misfit {k['rms_misfit_Nm']:.2f} N m of a {k['range_Nm']:.1f} "
            "N m range"
        )
    print("B_m, the lower bound of the muscles' control effectiveness at the crank (N m/us):")
    for who in sys.argv[1:] or common.PARTICIPANTS:
        print(
            f"  {who}: "
            + ", ".join(f"{x} {v:.4g}" for x, v in effectiveness_lower_bound(who).items())
        )


if __name__ == "__main__":
    main()
