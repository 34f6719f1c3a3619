"""Clearance through the null space: the distance gradient, one pose steered clear with the nozzle
held, a path steered continuously; strokes that change posture solved again whole."""
from types import SimpleNamespace

import numpy as np
import pytest

from saypaint.robot.clearance import open_clearance
from saypaint.robot.collisions import CollisionModel
from saypaint.robot.ik import IKSettings, NozzleIK
from saypaint.robot.ik_path import BRANCH_JUMP_RAD, PathIK
from saypaint.robot.robots import load_robot

NEAR_POSE = np.array([0.39, -0.83, -1.1, -3.04, 2.54, 2.4, 0.46])
"""A Panda posture whose first and sixth links' hulls are 9 mm apart; its elbow can swing away."""


@pytest.fixture(scope="module")
def panda():
    robot = load_robot("panda")
    return robot, NozzleIK(robot, IKSettings(nozzle_offset_m=0.15)), CollisionModel(robot, None)


def test_the_clearance_push_is_the_gradient_of_the_distances(panda):
    _, _, cm = panda
    margin = 0.02
    d0, push = cm.clearance_push(NEAR_POSE, margin)
    assert 0.005 < d0 < 0.012
    assert push is not None and np.abs(push).max() > 0.01

    def weighted(q):                   # the quantity push is the gradient of
        cm.clearance_push(q, margin)
        d = np.array([r.min_distance for r in cm.hull_data.distanceResults])
        return float(np.sum(np.where(d < margin, -(margin - d) ** 2 / (2 * margin), 0.0)))

    eps = 1e-6
    numeric = np.array([(weighted(NEAR_POSE + eps * e) - weighted(NEAR_POSE - eps * e)) / (2 * eps)
                        for e in np.eye(7)])
    np.testing.assert_allclose(push, numeric, atol=1e-4 * np.abs(push).max() + 1e-7)
    assert cm.clearance_push(NEAR_POSE, 0.005)[1] is None          # nothing inside a 5 mm margin


def test_steering_opens_the_clearance_and_holds_the_nozzle(panda):
    _, ik, cm = panda
    tip, axis = ik.nozzle(NEAR_POSE)
    q, clear = ik.steer(NEAR_POSE, tip, axis, lambda x: cm.clearance_push(x, 0.02), 1e-4)
    assert clear >= 0.015 and clear == pytest.approx(cm.clearance_push(q, 0.02)[0])
    new_tip, new_axis = ik.nozzle(q)
    assert np.linalg.norm(new_tip - tip) < 1e-4
    assert np.arccos(np.clip(new_axis @ axis, -1, 1)) < 1e-3
    assert np.abs(q - NEAR_POSE).max() > 0.05                    # it moved the arm, not only the nozzle's turn


def test_a_path_that_comes_near_is_steered_continuously(panda):
    robot, ik, cm = panda
    tip, axis = ik.nozzle(NEAR_POSE)
    up = np.array([0.0, 0.0, 1.0]) - axis[2] * axis
    targets = tip + np.linspace(0.0, 0.06, 121)[:, None] * up / np.linalg.norm(up)   # 0.5 mm apart, moving clear
    sol = PathIK(ik, robot, 1e-4).solve(targets, axis, NEAR_POSE)
    assert not sol.failed(1e-4).any()
    before = np.array([cm.clearance_push(q, 0.02)[0] for q in sol.q])
    steered = open_clearance(ik, cm, sol.q, targets, axis, 1e-4, np.full(len(targets), 1e-3), 0.02, 500.0)
    after = np.array([cm.clearance_push(q, 0.02)[0] for q in steered.q])
    assert steered.near == int((before < 0.02).sum()) > 20
    assert steered.cleared == steered.near and after.min() >= 0.02 > before.min() + 0.01
    assert np.abs(np.diff(steered.q, axis=0)).max() < 0.05               # no jump: faded in and out
    for q, p in zip(steered.q, targets):
        t, a = ik.nozzle(q)
        assert np.linalg.norm(t - p) < 1e-4 and np.arccos(np.clip(a @ axis, -1, 1)) < 1e-3
    untouched = open_clearance(ik, cm, sol.q, targets, axis, 1e-4, np.full(len(targets), 1e-3), 0.005, 500.0)
    assert untouched.near == 0 and np.array_equal(untouched.q, sol.q)


class TwoBranchIK:
    """A one-joint stand-in whose nozzle position x has three solution branches: A (q = x) for
    x ≤ 0.6, B (q = x + 2) for x ≥ 0.3 and C (q = x − 2.5) everywhere; a warm start converges to
    the branch solution within 1 rad of it, as a real IK's basin."""

    mid = np.array([0.0])

    def solve(self, q0, target, axis, orient=True):
        x = float(target[0])
        branches = [q for q, valid in ((x, x <= 0.6), (x + 2.0, x >= 0.3), (x - 2.5, True)) if valid]
        near = min(branches, key=lambda q: abs(q - q0[0]))
        if abs(near - q0[0]) > 1.0:
            return np.array(q0, dtype=float), 1.0, 0.0, 30
        return np.array([near]), 0.0, 0.0, 1


def test_a_stroke_that_changes_branch_while_spraying_is_solved_again_on_one():
    robot = SimpleNamespace(lower=np.array([-np.pi]), upper=np.array([np.pi]))
    path = PathIK(TwoBranchIK(), robot, 1e-4)
    xs = np.r_[np.linspace(-0.2, 0.0, 5), np.linspace(0.0, 1.0, 41), np.linspace(1.0, 1.2, 5)]
    targets = np.column_stack([xs, np.zeros_like(xs), np.zeros_like(xs)])
    stroke = np.r_[np.full(5, -1), np.zeros(41, dtype=int), np.full(5, -1)]
    axis = np.array([0.0, 0.0, 1.0])
    sol = path.solve(targets, axis, np.array([-0.2]))
    painting = slice(5, 46)
    assert not sol.failed(1e-4).any()
    assert np.abs(np.diff(sol.q[painting, 0])).max() > BRANCH_JUMP_RAD      # A, then B carried back to 0.3
    changed = path.whole_strokes(targets, axis, sol, stroke)
    assert changed >= 41 and not sol.failed(1e-4).any()
    np.testing.assert_allclose(sol.q[painting, 0], xs[painting] - 2.5)    # the one branch that covers it
    assert np.abs(np.diff(sol.q[painting, 0])).max() < BRANCH_JUMP_RAD
    np.testing.assert_allclose(sol.q[:, 0], xs - 2.5)                 # and carried over the travel either side


def test_a_change_of_posture_is_checked_along_the_sweep_between_its_samples():
    from saypaint.backends.arm import poses_passed
    q = np.array([[0.0, 0.0], [0.0, 0.0], [0.1, 0.0], [1.1, -0.5], [1.1, -0.5]])
    poses = poses_passed(q)
    assert len(poses) == 5 + 19                      # the five samples and 19 poses between the jump's two
    np.testing.assert_array_equal(poses[:5], q)
    between = poses[5:]
    assert np.all(np.abs(np.diff(between, axis=0)).max(axis=1) <= 0.05 + 1e-12)
    along = (between[:, 0] - 0.1) / 1.0                  # on the straight joint-space line from q[2] to q[3]
    np.testing.assert_allclose(between[:, 1], -0.5 * along)
    assert 0 < along.min() and along.max() < 1


def test_a_user_urdfs_mesh_may_not_point_outside_its_folder(tmp_path):
    from saypaint.robot.meshes import mesh_path
    (tmp_path / "arm" / "urdf").mkdir(parents=True)
    (tmp_path / "arm" / "meshes").mkdir()
    (tmp_path / "arm" / "meshes" / "link.stl").write_text("solid x\nendsolid x\n")
    (tmp_path / "elsewhere.stl").write_text("solid y\nendsolid y\n")
    (tmp_path / "arm" / "urdf" / "notes.txt").write_text("not a mesh")
    urdf = tmp_path / "arm" / "urdf" / "arm.urdf"
    assert mesh_path("package://arm/meshes/link.stl", urdf) == (tmp_path / "arm" / "meshes" / "link.stl").resolve()
    assert mesh_path("../meshes/link.stl", urdf) == (tmp_path / "arm" / "meshes" / "link.stl").resolve()
    for hostile in ("../../elsewhere.stl", f"file://{tmp_path / 'elsewhere.stl'}", "package://arm/../elsewhere.stl",
                    "notes.txt", "/etc/hostname", "package://nope/meshes/link.stl"):
        assert mesh_path(hostile, urdf) is None, hostile
