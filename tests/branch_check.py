"""An independent evaluation of the IK branch of a configuration, for the tests.

It restates the geometric definition of :mod:`lyapforce.plant.robots` ("Inverse-kinematics
branches") from the forward kinematics alone, by another route than
:meth:`lyapforce.plant.robots.Robot.branch_tests`: the normal of the arm plane is the cross
product of the finite-difference velocities of the operational point under joints 2 and 3
(both lie in that plane), the waist axis is the base z axis through the origin (true of the
UR5 and the Puma 560 models), and the shoulder and elbow axes are located by the origins of
joints 2 and 3 from Pinocchio's forward kinematics. No IK code is involved.
"""

from __future__ import annotations

import numpy as np

_H = 1e-6  # rad, finite-difference step of the arm-plane normal (only its direction matters)


def geometric_branch(robot, q) -> str:  # noqa: ANN001 - a PinocchioRobot with a vertical waist
    """``"left_up"`` ... ``"right_down"`` of configuration ``q`` of a UR5- or Puma-like arm."""
    import pinocchio as pin

    q = np.asarray(q, dtype=float)
    p = robot.fk(q)
    e2, e3 = np.eye(3)[1], np.eye(3)[2]
    v2 = (robot.fk(q + _H * e2) - robot.fk(q - _H * e2)) / (2 * _H)
    v3 = (robot.fk(q + _H * e3) - robot.fk(q - _H * e3)) / (2 * _H)
    n = np.cross(v2, v3)
    n /= np.linalg.norm(n)  # normal of the arm plane (either sign)
    z = np.array([0.0, 0.0, 1.0])
    r = np.array([p[0], p[1], 0.0])  # horizontal reach from the waist axis (base z)
    offset = (p @ n) * n  # from the waist axis to the arm plane (n is horizontal)
    left = float(z @ np.cross(r, offset)) > 0
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q)
    s, e = data.oMi[2].translation.copy(), data.oMi[3].translation.copy()
    s -= ((s - p) @ n) * n  # into the arm plane
    e -= ((e - p) @ n) * n
    d = (p - s) / np.linalg.norm(p - s)
    up = z - (z @ d) * d
    elbow_up = float((e - s) @ up) > 0
    return ("left" if left else "right") + ("_up" if elbow_up else "_down")
