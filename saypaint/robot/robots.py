"""Robot descriptions: named arms from example-robot-data, or any URDF file, as Pinocchio models."""
from __future__ import annotations

from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import numpy as np

from saypaint.errors import SaypaintError

NOZZLE_OFFSET_M = {"panda": 0.15}
"""Where the nozzle tip must sit beyond the tool frame so the hand itself stays clear of the canvas
(the Panda's fingers reach 0.11 m past its hand frame); every other arm: ``DEFAULT_NOZZLE_OFFSET_M``."""
DEFAULT_NOZZLE_OFFSET_M = 0.10

# name → (URDF path inside example-robot-data's robots/ folder, tool frame, joints to lock)
NAMED = {
    "ur3": ("ur_description/urdf/ur3_robot.urdf", "tool0", ()),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "tool0", ()),
    "ur10": ("ur_description/urdf/ur10_robot.urdf", "tool0", ()),
    "panda": ("panda_description/urdf/panda.urdf", "panda_hand", ("panda_finger_joint1", "panda_finger_joint2")),
}


def robots_dir() -> Path:
    dist = metadata.distribution("example-robot-data")
    return Path(dist.locate_file("cmeel.prefix/share/example-robot-data/robots"))


@dataclass
class Robot:
    name: str
    urdf_path: Path
    urdf_text: str
    model: object
    data: object
    tool_frame: int
    tool_frame_name: str
    joint_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    velocity_limit: np.ndarray
    locked_joints: tuple[str, ...] = ()
    """Joints locked out of the model at their neutral position (a hand's)."""
    srdf_path: Path | None = None
    """The SRDF whose disabled collision pairs apply (example-robot-data ships some)."""

    @property
    def effort_limit(self) -> np.ndarray:
        return np.array(self.model.effortLimit, dtype=float)

    @property
    def is_ur(self) -> bool:
        return self.name.lower().startswith("ur")


SRDF = {"ur3": "ur_description/srdf/ur5.srdf", "ur5": "ur_description/srdf/ur5.srdf",
        "ur10": "ur_description/srdf/ur5.srdf", "panda": "panda_description/srdf/panda.srdf"}
"""Disabled collision pairs per named robot (the UR arms share their link names and neighbours)."""


def srdf_for(name: str, urdf: Path) -> Path | None:
    """The named robot's SRDF, or one beside a URDF file (same stem, there or in ../srdf/)."""
    if name in SRDF and urdf.is_relative_to(robots_dir()):
        return robots_dir() / SRDF[name]
    for candidate in (urdf.with_suffix(".srdf"), urdf.parent.parent / "srdf" / f"{urdf.stem}.srdf"):
        if candidate.is_file():
            return candidate
    return None


def check_robot_spec(spec: str) -> None:
    """A robot option that cannot name a robot fails when the options are read, before any step runs."""
    if spec.lower() in NAMED:
        return
    path = Path(spec)
    if path.suffix.lower() != ".urdf":
        raise SaypaintError(f"unknown robot '{spec}'", f"give one of {', '.join(NAMED)} or a .urdf file")
    if not path.is_file():
        raise SaypaintError(f"robot file not found: {path}", "check the path of arm.robot")


GRIPPER_WORDS = ("finger", "gripper")
"""Joints whose names hold one of these are a hand's, locked out of the model unless named to keep."""


def joints_to_lock(model, named_locked: tuple[str, ...], keep: tuple[str, ...]) -> list[str]:
    """The joints to lock: all but ``keep`` when it is given; else the named robot's list and every
    gripper or finger joint."""
    names = [model.names[i] for i in range(1, model.njoints)]
    if keep:
        unknown = [k for k in keep if k not in names]
        if unknown:
            raise SaypaintError(f"the robot has no joint {unknown[0]!r}",
                                f"name joints to keep from: {', '.join(names)}")
        return [n for n in names if n not in keep]
    return [n for n in names if n in named_locked or any(w in n.lower() for w in GRIPPER_WORDS)]


def load_robot(spec: str, tool_frame: str = "", keep_joints: tuple[str, ...] = ()) -> Robot:
    """``spec`` is a name in NAMED or a path to a .urdf file; ``tool_frame`` overrides the default;
    ``keep_joints`` names the joints to solve (default: all but gripper and finger joints)."""
    import pinocchio as pin
    locked: tuple[str, ...] = ()
    if spec.lower() in NAMED:
        rel, default_frame, locked = NAMED[spec.lower()]
        path = robots_dir() / rel
        name = spec.lower()
    else:
        check_robot_spec(spec)
        path = Path(spec)
        default_frame, name = "", path.stem
    try:
        model = pin.buildModelFromUrdf(str(path))
    except Exception as exc:  # pinocchio raises plain RuntimeErrors/ValueErrors for bad URDF
        raise SaypaintError(f"cannot read robot {path.name}: {exc}", "check that it is a valid URDF") from None
    lock = joints_to_lock(model, locked, tuple(keep_joints))
    if lock:
        model = pin.buildReducedModel(model, [model.getJointId(j) for j in lock], pin.neutral(model))
    frame = tool_frame or default_frame
    if not frame:
        frame = model.frames[len(model.frames) - 1].name
    if not model.existFrame(frame):
        raise SaypaintError(f"robot {name} has no frame '{frame}'",
                            f"set tool_frame to one of its frames, e.g. {model.frames[len(model.frames) - 1].name}")
    if model.nq != model.nv:
        raise SaypaintError(f"robot {name} has joints saypaint cannot solve (continuous or free joints)",
                            "use an arm of revolute and prismatic joints")
    lower = np.array(model.lowerPositionLimit, dtype=float)
    upper = np.array(model.upperPositionLimit, dtype=float)
    return Robot(name, path, path.read_text(encoding="utf-8"), model, model.createData(), model.getFrameId(frame),
                 frame, tuple(model.names[i] for i in range(1, model.njoints)), lower, upper,
                 np.array(model.velocityLimit, dtype=float), tuple(lock), srdf_for(name, path))


def nozzle_offset(given_m: float | None, robot: Robot) -> float:
    """The nozzle tip's distance along the tool frame's z axis: as given, else the robot's own."""
    if given_m is not None:
        return given_m
    return NOZZLE_OFFSET_M.get(robot.name, DEFAULT_NOZZLE_OFFSET_M)
