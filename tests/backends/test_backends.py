import io
import json

import numpy as np
import pytest
from conftest import ROOT, default_motion
from PIL import Image

import saypaint
from saypaint.backends.arm import wall_pose
from saypaint.backends.cable import cable_lengths
from saypaint.backends.programs import valve_commands
from saypaint.backends.sim import SimConfig, simulate
from saypaint.backends.verify import verify
from saypaint.errors import SaypaintError
from saypaint.job.ir import Canvas, Job, Paint, Palette, Stroke
from saypaint.job.mcapio import read_job_file, write_job

GOLDEN = ROOT / "tests" / "backends" / "golden"
PALETTE = Palette(paints=(Paint("red", (0.9, 0.1, 0.1)), Paint("blue", (0.1, 0.2, 0.9))))


def tiny_job(kind: str) -> Job:
    """Hand-written jobs for the golden files: fixed strokes, nothing random."""
    c = Canvas(width_m=0.4, height_m=0.3, raster_width=80, raster_height=60)
    if kind == "line":
        strokes = (Stroke(points=np.array([[0.05, 0.15], [0.35, 0.15]]), widths=np.full(2, 0.02), kind="polyline",
                          color=PALETTE.paints[0].rgb, paint=0),)
    elif kind == "two_cans":
        strokes = (Stroke(points=np.array([[0.05, 0.05], [0.15, 0.25], [0.25, 0.25], [0.35, 0.05]]),
                          widths=np.full(4, 0.03), color=PALETTE.paints[0].rgb, paint=0),
                   Stroke(points=np.array([[0.05, 0.25], [0.35, 0.25]]), widths=np.full(2, 0.015), kind="polyline",
                          color=PALETTE.paints[1].rgb, paint=1))
    else:  # a dot and a corner
        strokes = (Stroke(points=np.array([[0.2, 0.15]]), widths=np.array([0.02]), kind="polyline",
                          color=PALETTE.paints[1].rgb, paint=1),
                   Stroke(points=np.array([[0.05, 0.05], [0.2, 0.05], [0.2, 0.1]]), widths=np.full(3, 0.02),
                          kind="polyline", color=PALETTE.paints[1].rgb, paint=1))
    return Job(canvas=c, strokes=strokes, palette=PALETTE, motion=default_motion())


def timed(job: Job) -> Job:
    return saypaint.run_pass("time", saypaint.run_pass("order", job))


def on_machine(job, **options):
    """The job painted by the machine these options choose."""
    from saypaint.robot.machine import MachineConfig
    return job.replace(machine=MachineConfig(**options).machine())


def _run_backend(name, job, **options):
    from saypaint.passes import get_step, run_step
    return run_step(get_step(name), job, options)[:2]


@pytest.mark.parametrize("kind", ["line", "two_cans", "dot_corner"])
def test_programs_match_the_golden_files(kind, update_golden):
    job = timed(tiny_job(kind))
    files = {}
    job, arm_files = _run_backend("arm", job)
    files.update(arm_files)
    files.update(_run_backend("gcode", job)[1])
    files.update(_run_backend("cable", job)[1])
    files.update(_run_backend("plotter", job, travel=True)[1])
    assert set(files) == {"joint_trajectory.json", "joint_trajectory.csv", "program.script", "program.gcode",
                          "cables.csv", "cables.json", "strokes.svg"}
    folder = GOLDEN / kind
    if update_golden:
        folder.mkdir(parents=True, exist_ok=True)
        for name, data in files.items():
            (folder / name).write_bytes(data)
    for name, data in files.items():
        expected = (folder / name).read_bytes()
        assert data == expected, f"{kind}/{name} differs from the golden file (pytest --update-golden rewrites it)"


def test_arm_solves_the_nozzle_normal_to_the_canvas():
    import pinocchio as pin
    job, files = _run_backend("arm", timed(tiny_job("two_cans")))
    jt = job.joint_trajectory
    assert jt.robot == "ur5" and len(jt.joint_names) == 6 and len(jt.t) == len(job.trajectory.t)
    model = pin.buildModelFromXML(jt.urdf)
    data = model.createData()
    frame = model.getFrameId("tool0")
    pose = job.canvas.pose
    for k in range(0, len(jt.t), 25):
        pin.framesForwardKinematics(model, data, jt.q[k])
        m = data.oMf[frame]
        tip = m.translation + 0.10 * m.rotation[:, 2]
        want = pose[:3, :3] @ job.trajectory.position[k] + pose[:3, 3]
        assert np.linalg.norm(tip - want) < 1e-4
        assert m.rotation[:, 2] @ -pose[:3, 2] > 1 - 1e-6  # nozzle axis into the canvas
    assert np.all(np.abs(jt.qd) <= model.velocityLimit * 1.001)
    doc = json.loads(files["joint_trajectory.json"])
    assert set(doc) == {"header", "joint_names", "points"}
    assert set(doc["points"][0]) == {"positions", "velocities", "accelerations", "effort", "time_from_start"}
    script = files["program.script"].decode()
    from saypaint.backends.programs import moving_samples
    kept = moving_samples(jt.q, job.trajectory.spray, job.trajectory.paint)
    assert script.count("servoj(") == len(kept) < len(jt.t) and "movej(" in script  # the can change: no samples
    assert len(doc["points"]) == len(kept)
    assert script.count("set_digital_out(0, True)") == 2 and 'popup("Load spray can 1: blue"' in script


@pytest.mark.parametrize("kind, strokes", [("line", 1), ("two_cans", 2)])
def test_valve_is_commanded_early_by_its_latency(kind, strokes):
    """One open and one close per stroke, each its lead before the flow changes: the edges read
    from the runs of the trajectory's spray flag, not by the programs' own function."""
    import itertools
    tr = timed(tiny_job(kind)).trajectory
    runs, k = [], 0
    for flowing, group in itertools.groupby(tr.spray.tolist()):
        n = len(list(group))
        if flowing:
            runs.append((tr.t[k], tr.t[k + n]))         # flow starts at the run's first sample, stops after its last
        k += n
    assert len(runs) == strokes
    want = sorted([(max(tr.t[0], a - tr.valve_on_lead_s), True) for a, _ in runs]
                  + [(b - tr.valve_off_lead_s, False) for _, b in runs])
    cmds = valve_commands(tr)
    assert [opens for _, opens in cmds] == [opens for _, opens in want] == [True, False] * strokes
    np.testing.assert_allclose([t for t, _ in cmds], [t for t, _ in want], atol=1e-12)
    assert tr.valve_on_lead_s > 0 and tr.valve_off_lead_s > 0


def test_unreachable_strokes_are_one_error_naming_them_and_the_distance():
    job = timed(tiny_job("two_cans"))
    with pytest.raises(SaypaintError, match=r"cannot reach strokes 0, 1 and travel moves \(2\d{3} of 2\d{3} "
                                            r"samples\): the nozzle tip stays up to 5\d\d mm out of reach") as err:
        _run_backend("arm", job, canvas_centre=(1.6, 0.0, 0.3))
    assert "canvas_centre" in err.value.hint


def test_a_reachable_point_the_nozzle_cannot_face_is_not_blamed_on_reach():
    job = timed(tiny_job("two_cans"))                    # the top of the canvas needs the arm straight up
    with pytest.raises(SaypaintError, match=r"reaches strokes 1 and travel moves .* but no pose found there points "
                                            "the nozzle into the canvas") as err:
        _run_backend("arm", job, canvas_centre=(0.0, 0.0, 0.9))
    assert "out of reach" not in str(err.value) and "canvas_yaw_deg" in err.value.hint


def test_joint_limits_slow_the_trajectory_down():
    job = timed(tiny_job("line"))
    fast, _ = _run_backend("arm", job)
    slow, _ = _run_backend("arm", on_machine(job, velocity_scale=0.05))
    assert slow.trajectory.duration_s > 1.5 * fast.trajectory.duration_s
    rec = slow.provenance.passes[-1]
    assert any(level == "warning" and "slowed" in text for level, text in rec.messages)
    assert verify(slow, []) == []


def _longest_standstill_s(traj) -> float:
    still = np.all(np.diff(traj.position, axis=0) == 0, axis=1)
    edges = np.diff(np.r_[0, still.astype(int), 0])
    return float((traj.t[np.flatnonzero(edges == -1)] - traj.t[np.flatnonzero(edges == 1)]).max())


def test_joint_limits_slow_only_the_fast_stretches():
    job = timed(tiny_job("two_cans"))
    slow, _ = _run_backend("arm", on_machine(job, velocity_scale=0.3))
    assert slow.trajectory.duration_s > job.trajectory.duration_s + 0.5
    # The can change (standing still for can_change_s) is not stretched with the motion around it.
    assert _longest_standstill_s(slow.trajectory) == pytest.approx(_longest_standstill_s(job.trajectory), abs=0.05)
    assert verify(slow, []) == []


def test_sim_shows_extra_paint_where_the_nozzle_slows():
    job = saypaint.run_pass("time", saypaint.run_pass("order", tiny_job("dot_corner")), cusps="stop")
    res = simulate(job, SimConfig())
    c = job.canvas
    ppm = c.raster_width / c.width_m
    at = lambda x, y: res.film[int((c.height_m - y) * ppm), int(x * ppm)]  # noqa: E731
    assert at(0.2, 0.05) > 1.3 * at(0.12, 0.05)   # the corner gets more than the straight run
    # Opaque strokes are painted with the thickest film commanded: the straight pass lays it at its
    # centre, and the dot dwells until its centre has it too.
    from saypaint.physics import spray
    off = abs(c.height_m - (int((c.height_m - 0.05) * ppm) + 0.5) / ppm - 0.05)   # the pixel centre's offset
    most = spray.thickest_film(job.motion)
    assert at(0.12, 0.05) == pytest.approx(most * spray.cross_section(off / 0.005), rel=0.05)
    dx = abs((int(0.2 * ppm) + 0.5) / ppm - 0.2)                               # the dot's pixel: a spot, not a pass
    dy = abs(c.height_m - (int((c.height_m - 0.15) * ppm) + 0.5) / ppm - 0.15)
    spot = spray.spot_density(dx, dy, 0.02) / spray.spot_density(0.0, 0.0, 0.02)
    assert at(0.2, 0.15) == pytest.approx(most * spot, rel=0.05)
    assert np.allclose(res.painting[0, -1], c.background)  # untouched corner of the canvas
    blue = res.painting[int((c.height_m - 0.05) * ppm), int(0.12 * ppm)]
    assert blue[2] > 0.7 and blue[0] < 0.3


def test_sim_conserves_paint_volume():
    job = timed(tiny_job("line"))
    res = simulate(job, SimConfig(scale=2.0))
    sprayed = float(np.diff(job.trajectory.t)[job.trajectory.spray[:-1]].sum()) * job.motion.flow_m3_s
    pixel = (job.canvas.width_m / (2 * job.canvas.raster_width)) ** 2
    assert res.film.sum() * pixel == pytest.approx(sprayed, rel=0.05)


def test_cable_lengths_and_gantry_feed():
    job = timed(tiny_job("line"))
    _, files = _run_backend("cable", job, anchors=(0, 0.3, 0.4, 0.3, 0.4, 0, 0, 0))
    lengths = cable_lengths(job, np.array([[0, 0.3], [0.4, 0.3], [0.4, 0], [0, 0]]))
    row = files["cables.csv"].decode().splitlines()[1].split(",")
    assert [float(v) for v in row[1:5]] == pytest.approx(lengths[0], abs=1e-6)
    arrays = json.loads(files["cables.json"])
    from saypaint.backends.programs import moving_samples
    tr = job.trajectory
    assert len(arrays["x"]) == len(moving_samples(tr.position[:, :2], tr.spray, tr.paint))
    assert set(arrays["spray"]) == {0, 1}
    g = _run_backend("gcode", job)[1]["program.gcode"].decode().splitlines()
    assert g[1:3] == ["G21", "G90"] and "M3 S1000" in g and g[-1] == "M2"
    with pytest.raises(SaypaintError, match="8 numbers"):
        _run_backend("cable", job, anchors=(1, 2, 3))


def test_verify_rejects_a_tampered_program(cli, tmp_path):
    job, files = _run_backend("arm", timed(tiny_job("two_cans")))
    job_path = tmp_path / "job.mcap"
    write_job(job, job_path)
    prog = tmp_path / "joint_trajectory.json"
    prog.write_bytes(files["joint_trajectory.json"])
    r = cli("verify", job_path, prog)
    assert r.exit_code == 0 and r.stdout.startswith("ok:"), r.stdout + r.stderr
    doc = json.loads(prog.read_text())
    doc["points"][len(doc["points"]) // 2]["positions"][0] += 0.5  # a sudden jump of one joint
    prog.write_text(json.dumps(doc))
    r = cli("verify", job_path, prog)
    assert r.exit_code == 1
    assert "faster than" in r.stdout and "departs from the job's joint trajectory" in r.stdout
    csv_path = tmp_path / "joint_trajectory.csv"
    lines = files["joint_trajectory.csv"].decode().splitlines()
    fields = lines[5].split(",")
    fields[1] = "9.000000"  # beyond the joint limit of 2π
    lines[5] = ",".join(fields)
    csv_path.write_text("\n".join(lines))
    r = cli("verify", job_path, csv_path)
    assert r.exit_code == 1 and "outside its limits" in r.stdout


def test_verify_reports_trajectory_violations():
    job = timed(tiny_job("line"))
    tr = job.trajectory
    from dataclasses import replace
    bad = replace(tr, spray=np.ones(len(tr.t), dtype=bool))  # spraying during travel too
    problems = verify(job.replace(trajectory=bad), [])
    assert any("spray on during travel" in p for p in problems)
    pos = tr.position.copy()
    pos[:, 2] = 0.5
    problems = verify(job.replace(trajectory=replace(tr, position=pos)), [])
    assert any("standoff outside" in p for p in problems)


def test_compile_runs_arm_and_sim_and_the_file_animates(cli, tmp_path, examples):
    out = tmp_path / "job.mcap"
    r = cli("compile", examples / "girl_on_grass.svg", "-o", out, "-q", "--set", "svg.width_m=0.5")
    assert r.exit_code == 0, r.stderr
    jf = read_job_file(out)
    assert [p.name for p in jf.job.provenance.passes][-2:] == ["arm", "sim"]
    assert {"program.script", "joint_trajectory.json", "painting.png", "timelapse.gif"} <= set(jf.files)
    assert "robot.urdf" in jf.attachments
    tf = jf.topics["/robot/transforms"]
    names = {t["child_frame_id"] for t in tf[0][1]["transforms"]}
    assert {"shoulder_link", "wrist_3_link", "tool0"} <= names
    times = [t for t, _ in tf]
    assert times == sorted(times) and times[-1] > 1e9  # execution clock, in ns
    # One transform tree: no frame its own parent, one parent per frame, every frame reaching the root.
    edges = [(t["parent_frame_id"], t["child_frame_id"]) for t in tf[0][1]["transforms"]]
    edges += [(t["parent_frame_id"], t["child_frame_id"]) for t in jf.topics["/tf"][0][1]["transforms"]]
    parent = dict((c, p) for p, c in edges)
    assert all(p != c for p, c in edges) and len(parent) == len(edges)
    for frame in parent:
        seen = {frame}
        while frame in parent:
            frame = parent[frame]
            assert frame not in seen
            seen.add(frame)
        assert frame == "world"
    from test_mcap import _foxglove_messages_match_schemas
    _foxglove_messages_match_schemas(jf)
    _meshes_ride_on_the_animated_links(jf, names)
    gif = Image.open(io.BytesIO(jf.files["timelapse.gif"].data))
    assert gif.n_frames >= 5  # (the writer merges frames in which nothing changed)
    gif.seek(gif.n_frames - 1)
    last = np.asarray(gif.convert("RGB"), dtype=float)
    final = np.asarray(Image.open(io.BytesIO(jf.files["painting.png"].data)).convert("RGB"), dtype=float)
    assert np.abs(last - final).mean() < 3.0  # the time-lapse ends on the painting (GIF palette aside)
    r = cli("export", out, "--backend", "gcode", "-o", tmp_path / "progs")
    assert r.exit_code == 0 and (tmp_path / "progs" / "program.gcode").is_file()
    r = cli("compile", examples / "girl_on_grass.svg", "-o", out, "--backend", "scara")
    assert r.exit_code == 2 and "unknown back end 'scara'" in r.stderr


def test_wall_pose_is_rigid_and_faces_the_robot():
    c = Canvas(width_m=1.0, height_m=0.5)
    p = wall_pose(c, (0.4, 0.0, 0.25), 0.0)
    assert np.allclose(p[:3, :3] @ p[:3, :3].T, np.eye(3)) and np.linalg.det(p[:3, :3]) == pytest.approx(1)
    assert np.allclose(p[:3, 2], [-1, 0, 0])  # canvas z points back at the robot
    assert np.allclose(p[:3, :3] @ [0.5, 0.25, 0] + p[:3, 3], [0.4, 0.0, 0.25])


def test_the_job_file_logs_what_sim_computed_without_simulating_again(tmp_path, monkeypatch):
    from saypaint.backends import sim as sim_module
    from saypaint.pipelines import pipeline_for, run_pipeline
    calls = []
    real = sim_module.simulate
    monkeypatch.setattr(sim_module, "simulate", lambda job, cfg: calls.append(1) or real(job, cfg))
    svg = ROOT / "examples" / "girl_on_grass.svg"
    steps = pipeline_for(svg, backends="sim")
    result = run_pipeline(svg, steps, {s.name: {} for s in steps}, seed=0, device="cpu", check=False,
                          show_progress=False)
    path = tmp_path / "j.mcap"
    write_job(result.job, path, topics=result.topics)
    jf = read_job_file(path)
    assert calls == [1]
    assert len(jf.topics["/sim/painting"]) == 1 and len(jf.topics["/sim/timelapse"]) == SimConfig().frames
    end = int(round(result.job.trajectory.t[-1] * 1e9))
    assert jf.topics["/sim/painting"][0][0] == end                 # at the robot's clock, the job's end
    write_job(result.job, path)                                     # without the back end's channels: none
    assert "/sim/painting" not in read_job_file(path).topics and calls == [1]


def test_a_new_motion_model_drops_the_trajectory_it_no_longer_describes():
    job = timed(tiny_job("line"))
    same = saypaint.run_pass("motion", job)
    assert same.trajectory is job.trajectory
    faster = saypaint.run_pass("motion", job, max_velocity=(1.0, 1.0, 0.5))
    assert faster.trajectory is None and faster.joint_trajectory is None and faster.plan is not None
    assert faster.motion.max_velocity == (1.0, 1.0, 0.5)


def _meshes_ride_on_the_animated_links(jf, animated: set[str]):
    """Every link's visual meshes are glTF-binary models in that link's frame, readable by trimesh,
    turned Y-up (the URDF's z is the glTF's y)."""
    import base64

    import trimesh
    (_, scene), = jf.topics["/robot/meshes"]
    frames = {e["frame_id"] for e in scene["entities"]}
    assert {"base_link", "shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link", "wrist_2_link",
            "wrist_3_link"} <= frames <= animated | {"world"}
    upper = next(e for e in scene["entities"] if e["frame_id"] == "upper_arm_link")
    (model,) = upper["models"]
    assert model["media_type"] == "model/gltf-binary" and not model["override_color"]
    mesh = trimesh.load(io.BytesIO(base64.b64decode(model["data"])), file_type="glb", force="mesh")
    from saypaint.robot.robots import robots_dir
    dae = trimesh.load(str(robots_dir() / "ur_description/meshes/ur5/visual/upperarm.dae"), force="mesh")
    np.testing.assert_allclose(mesh.extents, dae.extents[[0, 2, 1]], rtol=1e-6)     # z-up → y-up
    assert upper["frame_locked"]
