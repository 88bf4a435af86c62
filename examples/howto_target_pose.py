"""How to: reach a target pose, the rotation given as a matrix, a quaternion, a pin.SE3 or a scipy Rotation.

Every form of the same goal (5 degrees about z, the egg raised 1 cm) makes the same task;
one of them is planned and verified.

Run: python examples/howto_target_pose.py
"""

import math

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

import fingerplan as fp

angle = math.radians(5.0)
matrix = pin.utils.rotate("z", angle)
goal_position = np.array([0.0, 0.0, 0.01])
forms = {
    "3x3 matrix": fp.pose_task(matrix, goal_position),
    "quaternion (x, y, z, w)": fp.pose_task([0.0, 0.0, math.sin(angle / 2), math.cos(angle / 2)], goal_position),
    "pin.Quaternion": fp.pose_task(pin.Quaternion(matrix), goal_position),
    "pin.SE3 (carries the position)": fp.pose_task(pin.SE3(matrix, goal_position)),
    "scipy Rotation": fp.pose_task(Rotation.from_rotvec([0.0, 0.0, angle]), goal_position),
}
for name, task in forms.items():
    assert np.allclose(task.goal_rotation, matrix, atol=1e-12) and np.allclose(task.goal_position, goal_position)
    print(f"{name:<32} -> the same goal")

plan = fp.plan(forms["pin.SE3 (carries the position)"], settings=fp.PlannerSettings(dt=0.05))
print(plan.report.summary())
