"""The camera's geometry: a pinhole model from a horizontal field of view or a calibration
file, and optionally the camera's height above the floor and its downward tilt.

Frames: the camera's optical frame (x right, y down, z forward, metres), the frame every
position of :mod:`shadowpose.signals` is in. Pixel coordinates are those of the keypoints:
(0, 0) is the centre of the top-left pixel.

>>> cam = Camera.from_fov(90.0).for_size(640, 480)
>>> round(cam.fx, 1), cam.cx
(320.0, 319.5)
>>> [round(v, 3) for v in cam.ray(319.5, 239.5)]
[0.0, 0.0, 1.0]
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..errors import InputError

#: a horizontal field of view outside this (degrees) is not a pinhole camera (a fisheye needs its calibration)
FOV_RANGE = (20.0, 160.0)
#: the camera's height above the floor (m) and its downward tilt (degrees; negative: looking up)
HEIGHT_RANGE = (0.2, 8.0)
TILT_RANGE = (-45.0, 89.0)
#: the narrowest frame a field of view alone is checked for before the first frame (16:9)
_NARROWEST_ASPECT = 9 / 16


@dataclass(frozen=True)
class Camera:
    """A pinhole camera: focal lengths and principal point in pixels of a ``width`` x ``height``
    image (0 x 0: a field of view, sized by :meth:`for_size` at the first frame), distortion
    coefficients (OpenCV's order) and, when known, its height above the floor (m) and tilt
    (degrees below the horizon). ``source`` says where it came from, for messages."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int = 0
    height: int = 0
    distortion: tuple[float, ...] = ()
    height_m: float | None = None
    tilt_deg: float = 0.0
    source: str = ""
    fov_deg: float | None = None

    @classmethod
    def from_fov(cls, fov_deg: float, height_m: float | None = None, tilt_deg: float = 0.0) -> "Camera":
        """A camera known by its horizontal field of view (degrees), square pixels, centred."""
        fov = float(fov_deg)
        if not FOV_RANGE[0] <= fov <= FOV_RANGE[1]:
            raise InputError(f"--camera-fov {fov_deg:g}: a horizontal field of view is between {FOV_RANGE[0]:g} "
                             f"and {FOV_RANGE[1]:g} degrees (a wider lens needs its calibration: --camera-info)")
        cam = cls(0.0, 0.0, 0.0, 0.0, source=f"--camera-fov {fov:g}", fov_deg=fov)
        return cam.placed(height_m, tilt_deg)

    def placed(self, height_m: float | None, tilt_deg: float | None) -> "Camera":
        """This camera at ``height_m`` above the floor, tilted ``tilt_deg`` down; checked."""
        tilt = 0.0 if tilt_deg is None else float(tilt_deg)
        if not TILT_RANGE[0] <= tilt <= TILT_RANGE[1]:
            raise InputError(f"--camera-tilt {tilt:g}: between {TILT_RANGE[0]:g} (looking up) and "
                             f"{TILT_RANGE[1]:g} degrees (looking down)")
        if height_m is not None:
            h = float(height_m)
            if not HEIGHT_RANGE[0] <= h <= HEIGHT_RANGE[1]:
                raise InputError(f"--camera-height {h:g}: the camera's height above the floor is between "
                                 f"{HEIGHT_RANGE[0]:g} and {HEIGHT_RANGE[1]:g} m")
            half_vfov = self._half_vertical_fov_deg()
            if tilt < -half_vfov:   # every pixel looks above the horizon: no floor to stand on
                raise InputError(f"--camera-tilt {tilt:g} with --camera-height: the camera looks up so far that "
                                 f"the floor is out of view (the horizon is below the image at tilts under "
                                 f"{-half_vfov:.0f} degrees)")
        return replace(self, height_m=None if height_m is None else float(height_m), tilt_deg=tilt)

    def _half_vertical_fov_deg(self) -> float:
        if self.width and self.height:
            return math.degrees(math.atan2(max(self.cy, self.height - 1 - self.cy), self.fy))
        return math.degrees(math.atan(math.tan(math.radians(self.fov_deg or 60.0) / 2) * _NARROWEST_ASPECT))

    def for_size(self, width: int, height: int) -> "Camera":
        """The camera for frames of ``width`` x ``height``: a field of view gets its focal length;
        a calibration is scaled to a resized frame of the same aspect. A frame of another
        aspect than the calibration's: :class:`InputError` (the calibration is of another mode)."""
        if (width, height) == (self.width, self.height):
            return self
        if self.fov_deg is not None:
            f = (width / 2) / math.tan(math.radians(self.fov_deg) / 2)
            return replace(self, fx=f, fy=f, cx=(width - 1) / 2, cy=(height - 1) / 2, width=width, height=height)
        if abs(width / height - self.width / self.height) > 0.01 * self.width / self.height:
            raise InputError(f"{self.source}: the calibration is for {self.width}x{self.height} frames, the camera "
                             f"gives {width}x{height} (another aspect: calibrate this mode)")
        s = width / self.width
        return replace(self, fx=self.fx * s, fy=self.fy * s, cx=(self.cx + 0.5) * s - 0.5,
                       cy=(self.cy + 0.5) * s - 0.5, width=width, height=height)

    @property
    def matrix(self) -> np.ndarray:
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1]], np.float64)

    def undistort(self, points: np.ndarray) -> np.ndarray:
        """(N, 2) pixels → (N, 2) pixels of the distortion-free camera (the same without distortion)."""
        pts = np.asarray(points, np.float64).reshape(-1, 2)
        if not any(self.distortion) or not len(pts):
            return pts
        import cv2

        k = self.matrix
        return cv2.undistortPoints(pts.reshape(-1, 1, 2), k, np.asarray(self.distortion), P=k).reshape(-1, 2)

    def ray(self, u: float, v: float) -> np.ndarray:
        """The direction (x, y, 1) through pixel (u, v) (undistorted)."""
        return np.array([(u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0])

    def project(self, point: np.ndarray) -> np.ndarray:
        """(..., 3) points in the optical frame, z > 0 → (..., 2) undistorted pixels."""
        p = np.asarray(point, np.float64)
        return np.stack([self.fx * p[..., 0] / p[..., 2] + self.cx, self.fy * p[..., 1] / p[..., 2] + self.cy], -1)

    @property
    def down(self) -> np.ndarray:
        """The world's down direction in the optical frame (a unit vector)."""
        t = math.radians(self.tilt_deg)
        return np.array([0.0, math.cos(t), math.sin(t)])

    def on_plane(self, u: float, v: float, height_above_floor: float = 0.0) -> np.ndarray | None:
        """Where the ray through pixel (u, v) meets the horizontal plane ``height_above_floor``
        metres above the floor (needs ``height_m``); None when the ray looks above it."""
        if self.height_m is None:
            return None
        r = self.ray(u, v)
        drop = float(self.down @ r)
        depth = self.height_m - height_above_floor
        if drop <= 1e-6 or depth <= 0:
            return None
        return r * (depth / drop)

    def height_above_floor(self, point: np.ndarray) -> float | None:
        """A point's height above the floor (m), None without ``height_m``."""
        return None if self.height_m is None else float(self.height_m - self.down @ np.asarray(point, np.float64))


def load_camera_info(path: str | Path, height_m: float | None = None, tilt_deg: float = 0.0) -> Camera:
    """A calibration file → :class:`Camera`: a ROS ``camera_info`` YAML (``image_width``,
    ``image_height``, ``camera_matrix: {rows, cols, data}``, ``distortion_coefficients``) as
    ``camera_calibration`` writes it, or OpenCV's ``%YAML:1.0`` FileStorage with
    ``camera_matrix`` (and ``distortion_coefficients``, ``image_width``, ``image_height``).
    Anything else: one :class:`InputError` naming the file and the problem."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: no such calibration file")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"{p}: cannot read the calibration ({type(e).__name__})") from None
    if text.lstrip().startswith("%YAML:"):
        values = _read_opencv_yaml(p)
    else:
        import yaml

        try:
            values = yaml.safe_load(text)
        except yaml.YAMLError as e:
            mark = getattr(e, "problem_mark", None)
            where = f" (line {mark.line + 1})" if mark is not None else ""
            raise InputError(f"{p}: not a YAML calibration file{where}") from None
        if not isinstance(values, dict):
            raise InputError(f"{p}: not a camera calibration (expected keys camera_matrix, image_width, image_height)")
    k = _matrix(values.get("camera_matrix"), p, "camera_matrix", (3, 3))
    try:
        width, height = int(values["image_width"]), int(values["image_height"])
    except (KeyError, TypeError, ValueError):
        raise InputError(f"{p}: image_width and image_height are missing or not numbers") from None
    if width < 2 or height < 2:
        raise InputError(f"{p}: image size {width}x{height} is not a camera's")
    fx, fy, cx, cy = k[0, 0], k[1, 1], k[0, 2], k[1, 2]
    if not (fx > 0 and fy > 0 and 0 <= cx < width and 0 <= cy < height) or k[2, 2] != 1 or k[1, 0] or k[2, 0] or k[2, 1]:
        raise InputError(f"{p}: camera_matrix is not a camera's (focal lengths above 0, the principal point "
                         f"inside the {width}x{height} image, last row 0 0 1)")
    dist: tuple[float, ...] = ()
    if values.get("distortion_coefficients") is not None:
        d = _matrix(values["distortion_coefficients"], p, "distortion_coefficients", None).ravel()
        if len(d) not in (4, 5, 8, 12, 14):
            raise InputError(f"{p}: distortion_coefficients has {len(d)} values (OpenCV takes 4, 5, 8, 12 or 14)")
        dist = tuple(float(v) for v in d)
    if values.get("distortion_model") not in (None, "plumb_bob", "rational_polynomial"):
        raise InputError(f"{p}: distortion model {values['distortion_model']!r} is not a pinhole's "
                         "(plumb_bob or rational_polynomial)")
    cam = Camera(float(fx), float(fy), float(cx), float(cy), width, height, dist, source=str(p))
    return cam.placed(height_m, tilt_deg)


def _matrix(node, path: Path, key: str, shape: tuple[int, int] | None) -> np.ndarray:
    if isinstance(node, np.ndarray):
        m = node.astype(np.float64)
    else:
        try:
            m = np.asarray(node["data"], np.float64).reshape(int(node["rows"]), int(node["cols"]))
        except (KeyError, TypeError, ValueError):
            raise InputError(f"{path}: {key} is missing or not a matrix (rows, cols, data)") from None
    if shape is not None and m.shape != shape:
        raise InputError(f"{path}: {key} is {m.shape[0]}x{m.shape[1] if m.ndim > 1 else 1}, expected "
                         f"{shape[0]}x{shape[1]}")
    if not np.all(np.isfinite(m)):
        raise InputError(f"{path}: {key} holds a value that is not a finite number")
    return m


def _read_opencv_yaml(path: Path) -> dict:
    import cv2

    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except cv2.error:
        raise InputError(f"{path}: not an OpenCV calibration file") from None
    try:
        if not fs.isOpened():
            raise InputError(f"{path}: not an OpenCV calibration file")
        out: dict = {}
        for key in ("camera_matrix", "distortion_coefficients"):
            node = fs.getNode(key)
            if not node.empty():
                out[key] = node.mat()
        for key in ("image_width", "image_height"):
            node = fs.getNode(key)
            if not node.empty():
                out[key] = node.real()
        return out
    finally:
        fs.release()
