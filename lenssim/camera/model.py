"""The camera: model, intrinsics, pose and physical parameters, all in SI units.

Models (Hartley & Zisserman, *Multiple View Geometry*, 2nd ed., ch. 6):

``pinhole``           u ~ K·[R | t]·X (perspective).
``thinlens``          the same projection for points on the focus plane, with K built from
                      the sensor distance z' = f·z_f/(z_f − f) (not f); other depths blur.
``orthographic``      parallel projection, u = cx + mx·Xc (+ skew), v = cy + my·Yc, with
                      mx, my in px/m (magnification / pixel pitch).
``weak_perspective``  scaled orthographic: mx = fx / Z0, my = fy / Z0 for a reference
                      depth Z0 (magnification f/Z0; Hartley & Zisserman §6.3.1).
``equirectangular``   the sphere of directions (or a longitude/latitude window of it) mapped
                      linearly onto the image (:mod:`lenssim.camera.equirectangular`); no K,
                      no P (its K here is all NaN; the truth's K and P are null).

For the affine models P is the affine 3×4 [[mx, s/Z0, 0, cx'], [0, my, 0, cy'], [0, 0, 0, 1]]·
[[R, t], [0, 1]] (third row (0, 0, 0, 1)).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from lenssim.camera import equirectangular, frames

MODELS = ("pinhole", "thinlens", "orthographic", "weak_perspective", "lens", "equirectangular")
PERSPECTIVE_MODELS = ("pinhole", "thinlens", "lens")
AFFINE_MODELS = ("orthographic", "weak_perspective")


def no_intrinsics() -> np.ndarray:
    """The K of a camera that has none (equirectangular): 3×3 NaN, so that nothing computes with it."""
    return np.full((3, 3), np.nan)


@dataclasses.dataclass
class Camera:
    """Everything about the camera; SI units (metres, radians), OpenCV frames.

    Attributes:
        model: one of :data:`MODELS`.
        width, height: image size in pixels (> 0).
        K: 3×3 intrinsics (pixels). For affine models fx, fy are the perspective focal
            lengths if known (weak perspective) and the projection uses :attr:`affine_scale`.
            The equirectangular camera has none (:func:`no_intrinsics`, all NaN).
        rotation, translation: world → camera (OpenCV), X_cam = R·X + t.
        focal_length_m: lens focal length f (None when only K was given for a pinhole).
        pixel_pitch_m: (pitch_x, pitch_y) in metres, or None.
        f_number: N = f/A (thin lens, or the pinhole's aperture ratio for radiometry).
        aperture_diameter_m: A (thin lens).
        focus_distance_m: z_f, the in-focus plane at camera-space z = z_f (thin lens).
        sensor_distance_m: z' (lens → sensor), f for a pinhole.
        aperture_blades: 0 = circular aperture, N ≥ 3 = regular N-gon.
        aperture_rotation_rad: rotation of the polygon (radians, about +z, from +x towards +y).
        pinhole_diameter_m: ``pinhole`` only: diameter d (m, ≥ 0) of the opening, a disk in the
            camera's z = 0 plane; 0 is the ideal pinhole. A finite one blurs a point at depth z
            into a disk of d·(1 + z'/z) on the sensor (z' = :attr:`sensor_distance_m`); K and the
            pose keep their meaning (the chief ray through the opening's centre).
        reference_depth_m: Z0 for weak perspective.
        affine_scale: (mx, my) in px/m for the affine models.
        lens_system: for ``model == "lens"``, the focused lens
            (:class:`lenssim.lenssystem.camera.LensSystemCamera`); the camera centre is its
            entrance pupil and K its paraxial K at the focused sensor position.
        shutter: when the pixels collect light (:class:`lenssim.motion.shutter.Shutter`), or None
            (an instant). motion: the trajectory (:mod:`lenssim.motion.trajectory`), or None
            (the pose R, t at every time); R, t are the pose at t = 0.
        longitude_range_rad, latitude_range_rad: ``equirectangular`` only: the window of the
            sphere the image spans, (lo, hi) in radians, −π ≤ lo < hi ≤ π (longitude) and
            −π/2 ≤ lo < hi ≤ π/2 (latitude); None for the other models.
    """

    model: str
    width: int
    height: int
    K: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray
    focal_length_m: float | None = None
    pixel_pitch_m: tuple[float, float] | None = None
    f_number: float | None = None
    aperture_diameter_m: float | None = None
    focus_distance_m: float | None = None
    sensor_distance_m: float | None = None
    aperture_blades: int = 0
    aperture_rotation_rad: float = 0.0
    reference_depth_m: float | None = None
    affine_scale: tuple[float, float] | None = None
    lens_system: object | None = None
    shutter: object | None = None
    motion: object | None = None
    pinhole_diameter_m: float = 0.0
    longitude_range_rad: tuple[float, float] | None = None
    latitude_range_rad: tuple[float, float] | None = None

    # -- derived -------------------------------------------------------------------------
    @property
    def is_affine(self) -> bool:
        """Orthographic or weak perspective: parallel rays, the affine P."""
        return self.model in AFFINE_MODELS

    @property
    def is_perspective(self) -> bool:
        """Pinhole, thin lens or lens system: rays through a centre, P = K·[R | t]."""
        return self.model in PERSPECTIVE_MODELS

    @property
    def is_equirectangular(self) -> bool:
        return self.model == "equirectangular"

    @property
    def depth_along_ray(self) -> bool:
        """Whether the depth map holds the distance along the chief ray (equirectangular: camera
        z means nothing over a sphere) rather than camera-space z."""
        return self.is_equirectangular

    @property
    def sphere_window(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """(longitude range, latitude range), radians, of an equirectangular camera (the full
        sphere when unset)."""
        return (
            self.longitude_range_rad or equirectangular.FULL_LONGITUDE,
            self.latitude_range_rad or equirectangular.FULL_LATITUDE,
        )

    @property
    def fx(self) -> float:
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        return float(self.K[1, 1])

    @property
    def cx(self) -> float:
        return float(self.K[0, 2])

    @property
    def cy(self) -> float:
        return float(self.K[1, 2])

    @property
    def skew(self) -> float:
        return float(self.K[0, 1])

    @property
    def camera_from_world(self) -> np.ndarray:
        return frames.camera_from_world(self.rotation, self.translation)

    @property
    def world_from_camera(self) -> np.ndarray:
        return frames.world_from_camera(self.rotation, self.translation)

    @property
    def centre(self) -> np.ndarray:
        return frames.camera_centre(self.rotation, self.translation)

    @property
    def lens_radius_m(self) -> float:
        if self.model != "thinlens" or not self.aperture_diameter_m:
            return 0.0
        return 0.5 * self.aperture_diameter_m

    @property
    def affine_matrix(self) -> np.ndarray:
        """The 3×4 map from camera coordinates (homogeneous) to pixels for affine models."""
        assert self.affine_scale is not None  # set for every affine model
        mx, my = self.affine_scale
        skew_affine = self.skew * (mx / self.fx) if self.fx else 0.0
        return np.array([[mx, skew_affine, 0.0, self.cx], [0.0, my, 0.0, self.cy], [0.0, 0.0, 0.0, 1.0]])

    @property
    def P(self) -> np.ndarray:
        """3×4 projection matrix: K·[R | t], or the affine 3×4 for affine models; the
        equirectangular camera has none (ValueError)."""
        if self.is_equirectangular:
            raise ValueError("the equirectangular camera has no projection matrix P (its map is not linear)")
        rt = self.camera_from_world
        if self.is_affine:
            return self.affine_matrix @ rt
        return self.K @ rt[:3, :]

    @property
    def fov_rad(self) -> tuple[float, float]:
        """Full horizontal and vertical field of view (radians), perspective models; the
        equirectangular camera's longitude and latitude spans."""
        if self.is_equirectangular:
            (lon_lo, lon_hi), (lat_lo, lat_hi) = self.sphere_window
            return (lon_hi - lon_lo, lat_hi - lat_lo)
        return (2.0 * math.atan(self.width / (2.0 * self.fx)), 2.0 * math.atan(self.height / (2.0 * self.fy)))

    # -- geometry ------------------------------------------------------------------------
    def to_camera(self, points_world) -> np.ndarray:
        """(N, 3) world points (metres) → (N, 3) camera-frame points (OpenCV)."""
        pts = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
        return pts @ self.rotation.T + self.translation

    def project(self, points_world) -> np.ndarray:
        """Ideal (distortion-free) pixel positions (N, 2) of world points, OpenCV pixels
        (equirectangular: NaN rows for points outside its window, and for the camera centre)."""
        pc = self.to_camera(points_world)
        if self.is_equirectangular:
            lon, lat = self.sphere_window
            uv = equirectangular.pixels_from_rays(pc, (self.width, self.height), lon, lat)
            uv[~(np.abs(pc) > 0).any(axis=1)] = np.nan  # the centre itself has no direction
            return uv
        if self.is_affine:
            hom = np.concatenate([pc, np.ones((len(pc), 1))], axis=1)
            return (hom @ self.affine_matrix.T)[:, :2]
        uvw = pc @ self.K.T
        return uvw[:, :2] / uvw[:, 2:3]

    def truth(self) -> dict:
        """JSON-serialisable camera ground truth (OpenCV conventions, SI + pixel units)."""
        phys = {
            "focal_length_m": self.focal_length_m,
            "sensor_distance_m": self.sensor_distance_m,
            "pixel_pitch_m": list(self.pixel_pitch_m) if self.pixel_pitch_m else None,
            "sensor_size_m": (
                [self.pixel_pitch_m[0] * self.width, self.pixel_pitch_m[1] * self.height]
                if self.pixel_pitch_m
                else None
            ),
            "f_number": self.f_number,
            "aperture_diameter_m": self.aperture_diameter_m,
            "focus_distance_m": self.focus_distance_m,
            "aperture_blades": self.aperture_blades,
            "aperture_rotation_rad": self.aperture_rotation_rad,
            "pinhole_diameter_m": self.pinhole_diameter_m,
            "reference_depth_m": self.reference_depth_m,
            "affine_scale_px_per_m": list(self.affine_scale) if self.affine_scale else None,
        }
        sphere = self.is_equirectangular
        out = {
            "model": self.model,
            "image_size": [self.width, self.height],
            "K": None if sphere else self.K.tolist(),
            "R": self.rotation.tolist(),
            "t": self.translation.tolist(),
            "P": None if sphere else self.P.tolist(),
            "camera_centre_world": self.centre.tolist(),
            "physical": phys,
        }
        if not self.is_affine:
            fov = self.fov_rad
            out["fov_deg"] = [math.degrees(fov[0]), math.degrees(fov[1])]
        if sphere:
            lon, lat = self.sphere_window
            out["equirectangular"] = {
                "convention": equirectangular.CONVENTION,
                "longitude_range_rad": list(lon),
                "latitude_range_rad": list(lat),
                # as the scene file gives them (the radians' round trip, rounded to 1e-9°)
                "longitude_range_deg": [round(math.degrees(a), 9) for a in lon],
                "latitude_range_deg": [round(math.degrees(a), 9) for a in lat],
            }
        return out

    def with_pose(self, rotation, translation) -> Camera:
        """The camera at another pose (world → camera R, t). A motion relative to the scene's
        pose (constant velocity) follows it; keyframes are absolute poses and stay."""
        rotation = np.asarray(rotation, np.float64)
        translation = np.asarray(translation, np.float64)
        motion = self.motion
        if motion is not None and hasattr(motion, "at_pose"):
            motion = motion.at_pose(rotation.T, frames.camera_centre(rotation, translation))
        return dataclasses.replace(self, rotation=rotation, translation=translation, motion=motion)


def camera_from_truth(truth: dict) -> Camera:
    """Rebuild a :class:`Camera` from the ``camera`` block of a truth JSON (or the whole JSON)."""
    cam = truth.get("camera", truth)
    phys = cam.get("physical", {})
    pitch = phys.get("pixel_pitch_m")
    scale = phys.get("affine_scale_px_per_m")
    sphere = cam.get("equirectangular") or {}
    lon, lat = sphere.get("longitude_range_rad"), sphere.get("latitude_range_rad")
    return Camera(
        model=cam["model"],
        width=int(cam["image_size"][0]),
        height=int(cam["image_size"][1]),
        K=no_intrinsics() if cam.get("K") is None else np.asarray(cam["K"], np.float64),
        rotation=np.asarray(cam["R"], np.float64),
        translation=np.asarray(cam["t"], np.float64),
        focal_length_m=phys.get("focal_length_m"),
        pixel_pitch_m=tuple(pitch) if pitch else None,
        f_number=phys.get("f_number"),
        aperture_diameter_m=phys.get("aperture_diameter_m"),
        focus_distance_m=phys.get("focus_distance_m"),
        sensor_distance_m=phys.get("sensor_distance_m"),
        aperture_blades=int(phys.get("aperture_blades") or 0),
        aperture_rotation_rad=float(phys.get("aperture_rotation_rad") or 0.0),
        reference_depth_m=phys.get("reference_depth_m"),
        affine_scale=tuple(scale) if scale else None,
        pinhole_diameter_m=float(phys.get("pinhole_diameter_m") or 0.0),
        longitude_range_rad=(float(lon[0]), float(lon[1])) if lon else None,
        latitude_range_rad=(float(lat[0]), float(lat[1])) if lat else None,
    )
