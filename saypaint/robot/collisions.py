"""Collisions along a joint trajectory, through Pinocchio and coal.

The URDF's collision meshes go into a ``GeometryModel`` (with the hand's locked joints reduced out
as the kinematic model is), the wall behind the canvas is a half-space, and every sample is checked:
each link against the wall, and each pair of links against each other except neighbours (links on
the same joint or on a joint and its parent) and the pairs the robot's SRDF disables. Each mesh is
checked as its convex hull first, which is cheap and never misses; a pair the hulls say collide is
confirmed on the meshes themselves, so the hulls' extra volume reports nothing.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from saypaint.robot.robots import Robot, robots_dir


@dataclass(frozen=True)
class Contact:
    sample: int
    first: str
    second: str
    depth_m: float
    """How far the convex hulls overlap: at least as far as the meshes themselves do."""


def _link(name: str) -> str:
    """A geometry's link: pinocchio names geometries LINK_0, LINK_1, …"""
    head, _, tail = name.rpartition("_")
    return head if tail.isdigit() and head else name


class CollisionModel:
    def __init__(self, robot: Robot, canvas_pose: np.ndarray | None):
        import coal
        import pinocchio as pin
        self.pin = pin
        share = str(robots_dir().parent.parent)
        full = pin.buildModelFromUrdf(str(robot.urdf_path))
        geom = pin.buildGeomFromUrdf(full, str(robot.urdf_path), pin.GeometryType.COLLISION, package_dirs=[share])
        if robot.locked_joints:
            ids = [full.getJointId(j) for j in robot.locked_joints]
            full, geom = pin.buildReducedModel(full, geom, ids, pin.neutral(full))
        self.model, self.data = full, full.createData()
        self.mesh = geom
        self.hull = geom.copy()
        for g in self.hull.geometryObjects:
            if hasattr(g.geometry, "buildConvexHull"):
                g.geometry.buildConvexHull(True, "Qt")
                g.geometry = g.geometry.convex
        self.wall: int | None = None
        for gm in (self.mesh, self.hull):
            if canvas_pose is not None:                 # solid behind the canvas: z ≤ 0 in the canvas frame
                wall = coal.Halfspace(np.array([0.0, 0.0, 1.0]), 0.0)
                self.wall = gm.addGeometryObject(pin.GeometryObject("wall", 0, 0, pin.SE3(canvas_pose), wall))
            gm.addAllCollisionPairs()
            if robot.srdf_path is not None:
                pin.removeCollisionPairs(self.model, gm, str(robot.srdf_path))
            self._remove_neighbours(gm)
        self.mesh_data, self.hull_data = pin.GeometryData(self.mesh), pin.GeometryData(self.hull)
        self.names = [g.name for g in self.mesh.geometryObjects]

    def _remove_neighbours(self, gm) -> None:
        """Drop link pairs on one joint or on a joint and its parent (the wall is never a neighbour)."""
        parents = self.model.parents
        pairs = [(p.first, p.second) for p in gm.collisionPairs]         # copies: removal shifts the vector
        for i, j in pairs:
            if self.wall is not None and self.wall in (i, j):
                continue
            a, b = gm.geometryObjects[i].parentJoint, gm.geometryObjects[j].parentJoint
            if a == b or parents[a] == b or parents[b] == a:
                gm.removeCollisionPair(self.pin.CollisionPair(i, j))

    def set_canvas(self, pose: np.ndarray) -> None:
        """Move the wall to another canvas pose (the placement search tries many)."""
        for gm in (self.mesh, self.hull):
            gm.geometryObjects[self.wall].placement = self.pin.SE3(pose)

    @property
    def pairs(self) -> int:
        return len(self.mesh.collisionPairs)

    def near(self, q_samples: np.ndarray, margin: float) -> np.ndarray:
        """Per sample, whether any checked pair's convex hulls come within ``margin`` (m) of each
        other: never misses a pair that close, and costs what a collision check does (once per
        distinct pose)."""
        pin = self.pin
        poses, inverse = distinct(q_samples)
        for request in self.hull_data.collisionRequests:
            request.security_margin = margin
        try:
            flags = np.array([pin.computeCollisions(self.model, self.data, self.hull, self.hull_data, q, True)
                              for q in poses], dtype=bool)
        finally:
            for request in self.hull_data.collisionRequests:
                request.security_margin = 0.0
        return flags[inverse]

    def clearance_push(self, q: np.ndarray, margin: float) -> tuple[float, np.ndarray | None]:
        """The smallest clearance between checked hulls at ``q`` (m), and the joint direction that
        widens every clearance under ``margin``, each weighted by how far it is inside (None when
        none is): the gradient of the distances, from each pair's nearest points moving with
        their links."""
        pin = self.pin
        pin.computeDistances(self.model, self.data, self.hull, self.hull_data, q)
        results = self.hull_data.distanceResults
        d = np.array([r.min_distance for r in results])
        close = np.flatnonzero(d < margin)
        if not len(close):
            return float(d.min()), None
        pin.computeJointJacobians(self.model, self.data, q)
        push = np.zeros(self.model.nv)
        for i in close.tolist():
            pair, r = self.hull.collisionPairs[i], results[i]
            normal = np.asarray(r.normal)                     # from the first object towards the second
            grow = normal @ (self._point_jacobian(pair.second, r.getNearestPoint2())
                             - self._point_jacobian(pair.first, r.getNearestPoint1()))
            push += (margin - d[i]) / margin * grow
        return float(d.min()), push

    def _point_jacobian(self, geometry: int, point: np.ndarray) -> np.ndarray:
        """3 × nv: how a point fixed to a geometry's link moves with the joints (zero for the wall)."""
        joint = self.hull.geometryObjects[geometry].parentJoint
        if joint == 0:
            return np.zeros((3, self.model.nv))
        jac = self.pin.getJointJacobian(self.model, self.data, joint, self.pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        r = np.asarray(point) - self.data.oMi[joint].translation
        skew = np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])
        return jac[:3] - skew @ jac[3:]

    def contacts(self, q_samples: np.ndarray, first_only: bool = False) -> list[Contact]:
        """Every colliding pair at every sample (``first_only``: stop at the first), each distinct
        pose checked once."""
        pin = self.pin
        poses, inverse = distinct(q_samples)
        counts = np.bincount(inverse, minlength=len(poses))
        samples = np.split(np.argsort(inverse, kind="stable"), np.cumsum(counts)[:-1])
        found: list[tuple[int, Contact]] = []
        for u in np.argsort([group[0] for group in samples], kind="stable"):    # in the order the path meets them
            q = poses[u]
            if not pin.computeCollisions(self.model, self.data, self.hull, self.hull_data, q, False):
                continue
            pin.updateGeometryPlacements(self.model, self.data, self.mesh, self.mesh_data, q)
            for i, pair in enumerate(self.hull.collisionPairs):
                if not self.hull_data.collisionResults[i].isCollision():
                    continue
                if not pin.computeCollision(self.mesh, self.mesh_data, i):
                    continue
                depth = max(-float(pin.computeDistance(self.hull, self.hull_data, i).min_distance), 0.0)
                first, second = _link(self.names[pair.first]), _link(self.names[pair.second])
                if first_only:
                    return [Contact(int(samples[u][0]), first, second, depth)]
                found += [(int(k), Contact(int(k), first, second, depth)) for k in samples[u]]
        return [c for _, c in sorted(found, key=lambda kc: kc[0])]


def distinct(q_samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct poses of a joint path (a dwell repeats one), and each sample's index among them."""
    q = np.asarray(q_samples, dtype=float).reshape(len(q_samples), -1) if len(q_samples) else np.zeros((0, 1))
    if not len(q):
        return q, np.zeros(0, dtype=int)
    # Repeats come in runs (a dwell, a can change, a base move): sorting one row per run is enough.
    new = np.r_[True, np.any(q[1:] != q[:-1], axis=1)]
    poses, inverse = np.unique(q[new], axis=0, return_inverse=True)
    return poses, inverse.reshape(-1)[np.cumsum(new) - 1]


def describe_contacts(contacts: list[Contact], t: np.ndarray, what: str = "joint trajectory") -> list[str]:
    """One line per pair of links: how many samples collide, the first time and the deepest overlap."""
    by_pair: dict[tuple[str, str], list[Contact]] = {}
    for c in contacts:
        by_pair.setdefault((c.first, c.second), []).append(c)
    out = []
    for (a, b), cs in sorted(by_pair.items()):
        deepest = max(c.depth_m for c in cs)
        out.append(f"{what}: {a} collides with {b} in {len(cs)} sample(s), first at t = {t[cs[0].sample]:.3f} s, "
                   f"overlapping up to {deepest * 1000:.1f} mm")
    return out
