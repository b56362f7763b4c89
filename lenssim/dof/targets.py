"""Slanted-edge targets of a scene: which objects they are, where their edges fall in an image.

A target is an ``[[objects]]`` entry of ``type = "rectangle"`` with an ``emitter`` and a
``name`` starting with ``"edge"`` (when no object is so named, every emissive rectangle
counts). Mitsuba's rectangle is the square [−1, 1]² in its local xy plane (normal +z), placed
by ``position``, ``rotation_deg`` (x, then y, then z) and ``scale``; its four corners follow
from those, so the depth of every target is known exactly from the scene and any camera pose.
For a fair measurement the targets should face the camera (fronto-parallel: one depth per
target) with their sides tilted a few degrees against the pixel grid, and be further apart
in the image than the largest blur.

A point target (the pinhole study's "definition", :mod:`lenssim.dof.pinhole`) is an emissive
object whose ``name`` starts with ``"point"``: small enough that its image lies inside one pixel;
it is never taken for a slanted edge.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from lenssim.camera import frames

LOCAL_CORNERS = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]])


@dataclasses.dataclass(frozen=True)
class EdgeTarget:
    """A target: its name (or ``object<i>``), index in ``scene.objects`` and world corners (4, 3) in m."""

    name: str
    index: int
    corners_world: np.ndarray

    @property
    def centre_world(self) -> np.ndarray:
        return self.corners_world.mean(axis=0)

    @property
    def normal_world(self) -> np.ndarray:
        c = self.corners_world
        n = np.cross(c[1] - c[0], c[3] - c[0])
        return n / np.linalg.norm(n)


@dataclasses.dataclass
class TargetView:
    """A target seen by one camera.

    depth_m: camera-space z of the target's centre (metres; the distance the thin-lens
        formulas use). depth_range_m: (min, max) z over its corners (equal when fronto-parallel).
    tilt_deg: angle between the target's normal and the optical axis.
    corners_px: (4, 2) chief-ray image of the corners (OpenCV pixels).
    centre_px: image of the centre.
    """

    target: EdgeTarget
    depth_m: float
    depth_range_m: tuple[float, float]
    tilt_deg: float
    corners_px: np.ndarray
    centre_px: np.ndarray

    def edges(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The four sides as (a, b) end points in pixels."""
        c = self.corners_px
        return [(c[i], c[(i + 1) % 4]) for i in range(4)]

    def inside_image(self, width: int, height: int, margin: float = 0.0) -> bool:
        c = self.corners_px
        return bool(
            (c[:, 0] >= margin).all()
            and (c[:, 0] <= width - 1 - margin).all()
            and (c[:, 1] >= margin).all()
            and (c[:, 1] <= height - 1 - margin).all()
        )


def edge_targets(scene) -> list[EdgeTarget]:
    """The slanted-edge targets of a validated scene, in file order."""
    objs = list(scene.objects)
    rects = [
        (i, o)
        for i, o in enumerate(objs)
        if o.get("type") == "rectangle" and o.get("emitter") and not str(o.get("name") or "").startswith(POINT_PREFIX)
    ]
    named = [(i, o) for i, o in rects if str(o.get("name") or "").startswith("edge")]
    chosen = named or rects
    out = []
    for i, o in chosen:
        m = frames.world_from_object(o)
        corners = (np.c_[LOCAL_CORNERS, np.ones(4)] @ m.T)[:, :3]
        out.append(EdgeTarget(str(o.get("name") or f"object{i}"), i, corners))
    return out


#: Name prefix of a point target.
POINT_PREFIX = "point"


@dataclasses.dataclass(frozen=True)
class PointTarget:
    """A point target: its name, index in ``scene.objects`` and world position (3,) in m (the
    object's origin: the centre of a rectangle or a sphere)."""

    name: str
    index: int
    centre_world: np.ndarray


def point_targets(scene) -> list[PointTarget]:
    """The point targets of a validated scene (emissive objects named ``point…``), in file order."""
    out = []
    for i, o in enumerate(scene.objects):
        if o.get("emitter") and str(o.get("name") or "").startswith(POINT_PREFIX):
            out.append(PointTarget(str(o["name"]), i, frames.world_from_object(o)[:3, 3].copy()))
    return out


def view(target: EdgeTarget, camera) -> TargetView:
    """Where ``target`` lies for ``camera`` (a :class:`lenssim.camera.model.Camera`)."""
    cam = camera.to_camera(target.corners_world)
    centre = camera.to_camera(target.centre_world[None])[0]
    n_cam = camera.rotation @ target.normal_world
    tilt = math.degrees(math.acos(min(1.0, abs(float(n_cam[2])))))
    return TargetView(
        target,
        float(centre[2]),
        (float(cam[:, 2].min()), float(cam[:, 2].max())),
        tilt,
        camera.project(target.corners_world),
        camera.project(target.centre_world[None])[0],
    )
