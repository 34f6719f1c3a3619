"""Any URDF arm: the SVG example on UR5, UR10 and the Panda at an automatic placement, verified;
the IK's fallbacks; gripper joints locked out; the placement search."""
import numpy as np
import pytest
from test_backends import _run_backend, timed, tiny_job

from saypaint.errors import SaypaintError
from saypaint.robot.ik import IKSettings, NozzleIK
from saypaint.robot.ik_path import PathIK
from saypaint.robot.robots import load_robot, robots_dir


@pytest.mark.parametrize("robot", ["ur5", "ur10", "panda"])
def test_the_svg_example_compiles_and_verifies_at_an_automatic_placement(robot, cli, examples, tmp_path):
    from saypaint.job.mcapio import read_job
    out = tmp_path / "job.mcap"
    r = cli("compile", examples / "girl_on_grass.svg", "-o", out, "--backend", "arm", "--set",
            f"machine.robot={robot}", "--set", "arm.canvas_centre=auto", "-q")
    assert r.exit_code == 0, r.stderr
    job = read_job(out)
    messages = [text for _, text in job.provenance.passes[-1].messages]
    assert any(m.startswith("placement: canvas centre") for m in messages)
    assert job.joint_trajectory.robot == robot
    assert len(job.joint_trajectory.joint_names) == (7 if robot == "panda" else 6)
    r = cli("verify", out)
    assert r.exit_code == 0, r.stdout + r.stderr


def test_restarts_solve_what_the_warm_start_misses():
    robot = load_robot("ur5")
    ik = NozzleIK(robot, IKSettings(nozzle_offset_m=0.1))
    path = PathIK(ik, robot, 1e-4)
    axis = np.array([1.0, 0.0, 0.0])
    targets = np.array([[0.4, 0.0, 0.25], [0.4, 0.1, 0.30]])
    q0 = path.first(targets[0], axis)
    far = np.clip(q0 + 2.5, robot.lower, robot.upper)                   # a warm start that cannot converge
    _, ep, er, _ = ik.solve(far, targets[1], axis)
    assert not path.ok(ep, er)
    q, ep, er = path.recover(targets[1], axis, q0)
    assert path.ok(ep, er) and np.max(np.abs(q - q0)) < np.pi         # and on q0's side, not just any
    sol = path.solve(targets, axis, q0)
    assert not sol.failed(1e-4).any()


def test_gripper_joints_are_locked_out_of_a_urdf_unless_kept():
    urdf = str(robots_dir() / "panda_description" / "urdf" / "panda.urdf")
    assert len(load_robot(urdf, "panda_hand").joint_names) == 7
    kept = load_robot(urdf, "panda_hand", keep_joints=tuple(f"panda_joint{i}" for i in range(1, 7)))
    assert kept.joint_names == tuple(f"panda_joint{i}" for i in range(1, 7))
    with pytest.raises(SaypaintError, match="no joint 'elbow'"):
        load_robot(urdf, "panda_hand", keep_joints=("elbow",))


def test_the_placement_search_picks_a_pose_inside_its_ranges_that_reaches_every_probe():
    from saypaint.backends.arm import ArmConfig
    from saypaint.robot.placement import probe_points, ranked_placements
    job = timed(tiny_job("two_cans"))
    robot = load_robot("ur5")
    ik = NozzleIK(robot, IKSettings(nozzle_offset_m=0.1))
    cfg = ArmConfig(canvas_centre="auto", placement_distance_m=(0.3, 0.6), placement_height_m=(0.0, 0.4))
    ranked = ranked_placements(job.canvas, job.trajectory, robot, ik, cfg)
    assert ranked and all(0.3 <= p.centre[0] <= 0.6 and 0.0 <= p.centre[2] <= 0.4 for p in ranked)
    assert ranked[0].margin >= ranked[-1].margin - 0.05
    assert len(probe_points(job.canvas, job.trajectory)) >= 50
    with pytest.raises(SaypaintError, match="no canvas placement"):
        _run_backend("arm", job, canvas_centre="auto", placement_distance_m=(1.5, 1.6))
    with pytest.raises(SaypaintError, match="low end is above its high end"):
        ArmConfig(placement_height_m=(0.5, 0.1))


def test_a_canvas_inside_the_arms_base_is_a_collision_verify_reports(cli, tmp_path):
    from saypaint.job.mcapio import write_job
    job, _ = _run_backend("arm", timed(tiny_job("two_cans")), canvas_centre=(0.05, 0.0, 0.25))
    warnings = [text for level, text in job.provenance.passes[-1].messages if level == "warning"]
    assert any("collides with wall" in w for w in warnings)
    path = tmp_path / "job.mcap"
    write_job(job, path)
    r = cli("verify", path)
    assert r.exit_code == 1
    lines = [x for x in r.stdout.splitlines() if "collides with wall" in x]
    assert lines and all("first at t = " in x and "overlapping up to" in x for x in lines)
    assert any(x.split("violation: joint trajectory: ")[1].split(" collides")[0] in ("forearm_link", "upper_arm_link",
                                                                                       "shoulder_link", "base_link")
               for x in lines)


def test_a_trajectory_needing_more_torque_than_the_urdf_allows_is_rejected(cli, tmp_path):
    import re

    from saypaint.job.mcapio import write_job
    job, _ = _run_backend("arm", timed(tiny_job("line")))
    path = tmp_path / "job.mcap"
    write_job(job, path)
    weak = tmp_path / "ur5_weak.urdf"                          # the same arm with a hundredth of its effort
    text = load_robot("ur5").urdf_text
    weak.write_text(re.sub(r'effort="([0-9.]+)"', lambda m: f'effort="{float(m.group(1)) / 100:g}"', text))
    r = cli("verify", path, "--robot", weak)
    assert r.exit_code == 1
    torque = [x for x in r.stdout.splitlines() if "N·m, more than its" in x]
    assert any("shoulder_lift_joint needs" in x and "1.5 N·m limit" in x for x in torque), r.stdout
    r = cli("verify", path)
    assert r.exit_code == 0, r.stdout                          # the real UR5 holds it


def test_links_that_touch_by_design_are_not_collisions():
    from saypaint.robot.collisions import CollisionModel
    for name in ("ur5", "panda"):
        robot = load_robot(name)
        model = CollisionModel(robot, None)
        neutral = np.clip(np.zeros(len(robot.lower)), robot.lower, robot.upper)
        assert model.pairs > 5
        assert model.contacts(neutral[None]) == [], name


def test_where_the_solved_path_collides_the_next_placement_is_taken(monkeypatch):
    """The placement search checks collisions at its probes only; a path solved at the best one
    that collides between them falls back to the next ranked placement."""
    from saypaint.backends import arm
    from saypaint.robot import collisions
    job = timed(tiny_job("two_cans"))
    best, _ = _run_backend("arm", job)
    first = best.canvas.pose

    class CollidesAtTheFirst(collisions.CollisionModel):
        """The arm back end's collision model, reporting a contact at the best placement."""

        def contacts(self, q, first_only=False):
            if np.allclose(self.mesh.geometryObjects[self.wall].placement.homogeneous, first):
                return [collisions.Contact(0, "forearm_link", "wrist_2_link", 0.01)]
            return super().contacts(q, first_only)

    monkeypatch.setattr(arm, "CollisionModel", CollidesAtTheFirst)        # the placement search keeps its own
    moved, _ = _run_backend("arm", job)
    messages = [text for _, text in moved.provenance.passes[-1].messages]
    assert any("placement choice 1: the arm collides" in m for m in messages)
    assert any("(choice 2 of" in m for m in messages)
    assert not np.allclose(moved.canvas.pose, first)


def test_a_user_urdf_carries_its_own_meshes_into_the_job_file(tmp_path):
    """Visual meshes found beside the URDF are converted and carried in the job; a reference that
    climbs out of the robot's folder is refused and named; the meshes survive a job file rewrite."""
    import re
    import shutil

    from saypaint.job.mcapio import read_job, read_job_file, write_job
    text = (robots_dir() / "ur_description" / "urdf" / "ur5_robot.urdf").read_text()
    visual = robots_dir() / "ur_description" / "meshes" / "ur5" / "visual"
    robot_dir = tmp_path / "my_arm"
    (robot_dir / "urdf").mkdir(parents=True)
    shutil.copytree(visual, robot_dir / "meshes")
    text = re.sub(r"package://example-robot-data/robots/ur_description/meshes/ur5/visual/(\w+)\.dae",
                  lambda m: f"package://my_arm/meshes/{m.group(1)}.dae", text)
    (tmp_path / "secret.dae").write_bytes((visual / "base.dae").read_bytes())
    text = text.replace("package://my_arm/meshes/base.dae", "../../secret.dae", 1)    # outside my_arm/
    urdf = robot_dir / "urdf" / "my_arm.urdf"
    urdf.write_text(text)
    from saypaint.passes import get_step, run_step
    from saypaint.robot.machine import MachineConfig
    job = timed(tiny_job("line")).replace(machine=MachineConfig(robot=str(urdf)).machine())
    result = run_step(get_step("arm"), job, {"canvas_centre": (0.4, 0.0, 0.25)})
    jt = result.job.joint_trajectory
    links = {m.link for m in jt.meshes}
    assert {"shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link", "wrist_3_link"} <= links
    assert "base_link" not in links
    assert any("left out" in m and "base_link" in m for _, m in result.job.provenance.passes[-1].messages)
    out = tmp_path / "job.mcap"
    write_job(result.job, out)
    (update,) = [m for _, m in read_job_file(out).topics["/robot/meshes"]]
    drawn = {e["frame_id"]: e for e in update["entities"]}
    assert set(drawn) == links
    assert all(model["data"] for e in drawn.values() for model in e["models"])
    again = tmp_path / "again.mcap"
    write_job(read_job(out), again)
    assert read_job_file(again).topics["/robot/meshes"] == read_job_file(out).topics["/robot/meshes"]


def test_the_safety_check_says_the_same_read_a_piece_at_a_time(tmp_path, monkeypatch):
    import re

    from saypaint.robot import torques
    job, _ = _run_backend("arm", timed(tiny_job("two_cans")), canvas_centre=(0.05, 0.0, 0.25))
    weak = tmp_path / "ur5_weak.urdf"
    weak.write_text(re.sub(r'effort="([0-9.]+)"', lambda m: f'effort="{float(m.group(1)) / 100:g}"',
                           load_robot("ur5").urdf_text))
    robot = load_robot(str(weak))
    jt = job.joint_trajectory
    qd, qdd = torques.derivatives(jt.t, jt.q)
    whole = torques.safety_problems(robot, job.canvas.pose, jt.t, jt.q, qd, qdd)
    assert any("collides with wall" in m for m in whole) and any("N·m, more than its" in m for m in whole)
    monkeypatch.setattr(torques, "SAFETY_CHUNK", 7)               # many pieces, a run of one state split
    assert torques.safety_problems(robot, job.canvas.pose, jt.t, jt.q, qd, qdd) == whole
