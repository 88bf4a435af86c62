"""Rolling contacts: the rolling step against the contact constraint, the no-slip check, the centre of mass."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import quad

import fingerplan as fp
from fingerplan.errors import VerificationError
from fingerplan.manipulation.contact_rules import thesis_contacts
from fingerplan.manipulation.rolling import roll
from fingerplan.model.grasp import thesis_grasp
from fingerplan.model.hand import load_thesis_hand, thesis_hand_urdf


@pytest.fixture(scope="module")
def setup():
    return fp.ManipulationSetup()


def _turn(angle_deg: float, samples: int, axis=(1.0, 1.0, 1.0)):
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    angles = np.linspace(0.0, math.radians(angle_deg), samples)
    return np.array([pin.exp3(a * axis) for a in angles]), np.zeros((samples, 3))


def test_the_rolling_joints_satisfy_the_contact_constraint(setup):
    # (J_v + r [n]x J_w) qdot = v_o + w_o x (c - o) at every held contact: central
    # differences of the rolled joints against the object's twist, O(h^2) apart.
    grasp = thesis_contacts(setup, np.eye(3), np.zeros(3))
    hand, r = setup.hand, setup.obj.tip_radius
    errors = {}
    for samples in (21, 41):
        rotation, position = _turn(2.0, samples)
        out = roll(hand, setup.obj, grasp.q, rotation, position, [1, 2, 3, 4])
        assert out.residual <= 1e-12 and np.all(np.abs(out.fitted[:, :, 2]) <= 1e-12)
        k = samples // 2
        qd = (out.q[k + 1] - out.q[k - 1]) / 2.0
        w = pin.log3(rotation[k + 1] @ rotation[k - 1].T) / 2.0
        tips, _, jacs = hand.tip_frame_kinematics(out.q[k])
        _, _, normals = setup.obj.surface.frames_many(out.fitted[k, :, :2])
        worst = 0.0
        for i in range(4):
            n = rotation[k] @ normals[i]
            c = tips[i] - r * n
            cols = list(hand.finger(i + 1).q_indices)
            lhs = (jacs[i][:3] + r * pin.skew(n) @ jacs[i][3:]) @ qd[cols]
            worst = max(worst, float(np.linalg.norm(lhs - np.cross(w, c)) / np.linalg.norm(np.cross(w, c))))
        errors[samples] = worst
    assert errors[21] < 1e-3 and errors[41] < errors[21] / 1.8  # the step's error over the turn: first order


def test_contacts_roll_on_sphere_tips_and_stay_put_on_point_tips(setup):
    rotation, position = _turn(4.0, 41)
    grasp = thesis_contacts(setup, np.eye(3), np.zeros(3))
    rolled = roll(setup.hand, setup.obj, grasp.q, rotation, position, [1, 2, 3, 4])
    drift = np.linalg.norm(rolled.fitted[-1, :, :2] - rolled.fitted[0, :, :2], axis=1)
    assert np.all(drift > 1e-3)  # the contacts moved on the egg
    # The same turn with point fingertips (the URDF without its tip spheres): each stays on
    # its object point, the thesis' fitted model.
    text = thesis_hand_urdf()
    points = "\n".join(line for line in text.splitlines() if "tip_sphere" not in line)
    point_hand = load_thesis_hand(urdf=points)
    assert point_hand.tip_radius(1) == 0.0
    point_setup = fp.ManipulationSetup(point_hand)
    grasp = thesis_grasp(point_hand, point_setup.obj, pin.SE3.Identity())  # (its link capsules would touch)
    fixed = roll(point_hand, point_setup.obj, grasp.q, rotation, position, [1, 2, 3, 4])
    assert np.max(np.abs(fixed.fitted[-1, :, :2] - fixed.fitted[0, :, :2])) < 1e-12


def test_the_verifier_refuses_the_fixed_centre_model_naming_finger_sample_and_slip(setup):
    task = fp.rotation_task([1, 1, 1], math.radians(2.0))
    plan = fp.plan(task, setup, "stratified", fp.PlannerSettings(dt=0.05))
    assert plan.report.ok and plan.report.max_contact_slip < 1e-12 and plan.report.max_contact_roll > 1e-4
    with pytest.raises(VerificationError, match=r"finger \d slips \d\.\d+e-0\d m at its contact between samples \d+"):
        fp.plan(task, setup, "stratified", fp.PlannerSettings(dt=0.05, rolling=False))


def test_the_rolled_contacts_converge_as_the_samples_get_denser(setup):
    # The step is exact to second order, so the contacts reached after a 4-degree turn
    # converge with the number of samples (first order over the turn).
    grasp = thesis_contacts(setup, np.eye(3), np.zeros(3))
    ends = {}
    for samples in (11, 21, 41, 161):
        rotation, position = _turn(4.0, samples)
        ends[samples] = roll(setup.hand, setup.obj, grasp.q, rotation, position, [1, 2, 3, 4]).fitted[-1, :, :2]
    gaps = [float(np.abs(ends[n] - ends[161]).max()) for n in (11, 21, 41)]
    assert gaps[0] > gaps[1] > gaps[2] and gaps[1] < 0.6 * gaps[0] and gaps[2] < 0.6 * gaps[1], gaps
    assert gaps[0] < 1e-4  # [rad of the chart]: a few micrometres even at 11 samples


def test_the_egg_centre_of_mass_is_the_solids(setup):
    # The solid of revolution of eq. (4.1): radius (1 + u/pi) cos u at height 1.5 sin u.
    def rho(u):
        return (1 + u / np.pi) * np.cos(u)

    def volume(u):
        return np.pi * rho(u) ** 2 * 1.5 * np.cos(u)

    v = quad(volume, -np.pi / 2, np.pi / 2)[0]
    z = quad(lambda u: 1.5 * np.sin(u) * volume(u), -np.pi / 2, np.pi / 2)[0] / v
    com = setup.obj.center_of_mass
    assert com[2] == pytest.approx(z, rel=5e-4) and z == pytest.approx(0.2058, abs=1e-4)
    assert np.abs(com[:2]).max() < 1e-12
    # The grasp checks take the weight there: their least-effort forces balance the weight
    # applied at the centre of mass (forces and torques about it), the default's and a
    # stated one's alike, and differ between the two.
    from fingerplan.manipulation.holding import grasp_check

    off = fp.ManipulationSetup(obj=fp.GraspedObject(fp.egg(), center_of_mass=[0.3, 0.0, 0.2]))
    grasp = thesis_contacts(setup, np.eye(3), np.zeros(3))
    found = []
    for s in (setup, off):
        check = grasp_check(s, pin.SE3.Identity(), grasp.fitted[:3], q=grasp.q, fingers=[1, 2, 3])
        points, _, _ = s.obj.contact_frames(grasp.fitted[:3], pin.SE3.Identity())
        weight = s.stability.mass * np.array(s.stability.gravity)
        com = s.obj.center_of_mass
        np.testing.assert_allclose(check.forces.sum(axis=0) + weight, 0.0, atol=1e-8)
        np.testing.assert_allclose(np.cross(points - com, check.forces).sum(axis=0), 0.0, atol=1e-8)
        found.append(check.forces)
    assert np.abs(found[0] - found[1]).max() > 1.0
