"""Cameras of pictures: a view fitted to the scene from a direction, or a fixed eye.

One camera policy for every picture (:func:`upright_up`, :func:`upright_camera`): the world's
+y axis is up (the convention of scanned models: armadillo, bunny, spot, Pegasus), except for a
shape that is flat in z (its z extent under half its x and y extents: a torus, a disk, a CAD
plate or terrain modelled in the xy-plane), which gets +z up; the view is a 3/4 view 25° above
the horizon, 55° for a shape flat along its up axis (seen from above).  Applications choose only
the side to look from (``facing``), never the up direction, so nothing is drawn upside down.

``camera`` is ``"auto"`` (that policy, fitted to the scene) or a dict:
``dict(position=..., target=..., up=...)`` fixes the camera; ``dict(direction=..., up=...)``
or ``dict(azimuth=deg, elevation=deg, up=...)`` chooses the side to look from, and the
distance is then fitted.
"""

from __future__ import annotations

import math

import numpy as np

_FRAME_FILL = 0.92  # fraction of the limiting image dimension the scene occupies
_AZIMUTH, _ELEVATION = 35.0, 25.0  # the "auto" 3/4 view, degrees
_FLAT_ELEVATION = 55.0  # the view of a shape flat along its up axis, degrees
_FLAT = 0.5  # a shape is flat along an axis when its extent there is below this × the other two


# --------------------------------------------------------------------------------------
# Camera
# --------------------------------------------------------------------------------------


class _View:
    """The camera of one picture: eye, target and an orthonormal frame, plus the light direction."""

    def __init__(self, eye, target, up):
        self.eye = np.asarray(eye, dtype=float)
        self.target = np.asarray(target, dtype=float)
        self.to_camera = _unit(self.eye - self.target, "position - target")
        right = np.cross(-self.to_camera, _unit(up, "up"))
        if np.linalg.norm(right) < 1e-9:  # looking along up: any perpendicular will do
            right = np.cross(-self.to_camera, np.roll(self.to_camera, 1) + [0.1, 0.2, 0.3])
        self.right = right / np.linalg.norm(right)
        self.up = np.cross(self.right, -self.to_camera)
        light = -0.25 * self.right + 0.4 * self.up + 0.85 * self.to_camera  # above left of the camera
        self.light = light / np.linalg.norm(light)


def _unit(v, what="vector") -> np.ndarray:
    v = np.asarray(v, dtype=float).reshape(3)
    n = np.linalg.norm(v)
    if not np.isfinite(n) or n == 0:
        raise ValueError(f"camera {what} must be a non-zero 3-vector, got {v.tolist()}")
    return v / n


def _view_direction(up: np.ndarray, azimuth: float, elevation: float) -> np.ndarray:
    """Unit vector from the target towards the camera, for angles measured about ``up``."""
    # "front" is the first world axis (z, x, y) that is not parallel to up
    for axis in (np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])):
        front = axis - axis.dot(up) * up
        if np.linalg.norm(front) > 1e-6:
            front /= np.linalg.norm(front)
            break
    side = np.cross(up, front)
    az, el = math.radians(azimuth), math.radians(elevation)
    return math.cos(el) * (math.cos(az) * front + math.sin(az) * side) + math.sin(el) * up


def _fit_camera(points: np.ndarray, to_camera: np.ndarray, up: np.ndarray, fov_deg: float, aspect: float) -> _View:
    """A camera looking along ``-to_camera`` that shows all ``points``, centred, filling the frame."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    target = 0.5 * (lo + hi)
    frame = _View(target + to_camera, target, up)
    right, true_up, forward = frame.right, frame.up, -frame.to_camera
    ty = math.tan(math.radians(fov_deg) / 2) * _FRAME_FILL
    tx = ty * aspect
    radius = max(float(np.linalg.norm(hi - lo)) / 2, 1e-12)
    dist = radius
    for _ in range(4):  # centre the projected extent; perspective needs a few passes
        rel = points - target
        x, y, z = rel @ right, rel @ true_up, rel @ forward
        dist = float(np.max(np.maximum(np.abs(x) / tx, np.abs(y) / ty) - z))
        dist = max(dist, 1e-3 * radius)
        depth = np.maximum(dist + z, 1e-9 * radius)
        sx, sy = x / depth, y / depth
        shift_x = 0.5 * (sx.min() + sx.max()) * dist
        shift_y = 0.5 * (sy.min() + sy.max()) * dist
        if abs(shift_x) + abs(shift_y) < 1e-4 * radius:
            break
        target = target + shift_x * right + shift_y * true_up
    return _View(target + dist * frame.to_camera, target, true_up)


_CAMERA_KEYS = {"position", "target", "up", "direction", "azimuth", "elevation", "fov"}


def _check_camera(camera) -> dict:
    if camera is None or (isinstance(camera, str) and camera == "auto"):
        return {}
    if not isinstance(camera, dict):
        raise ValueError(f"camera must be 'auto' or a dict, got {camera!r}")
    unknown = set(camera) - _CAMERA_KEYS
    if unknown:
        raise ValueError(f"unknown camera keys {sorted(unknown)}; allowed: {sorted(_CAMERA_KEYS)}")
    return camera


_AXES = {f"{sign}{name}": float(f"{sign}1") * np.eye(3)[k] for k, name in enumerate("xyz") for sign in "+-"}
_up_override: np.ndarray | None = None


def set_up_axis(axis: str = "auto") -> None:
    """Fix the up axis of every picture from now on: ``"+y"``, ``"-z"``, … (``"y"`` means
    ``"+y"``), or ``"auto"`` (the policy of the module docstring, the default).  The command
    line's ``--up`` sets it, for the models the policy cannot tell (a T-posed figure is as flat
    in z as a terrain: ogre.obj needs ``--up y``)."""
    global _up_override
    key = str(axis).strip().lower()
    if key == "auto":
        _up_override = None
        return
    key = key if key[:1] in "+-" else "+" + key
    if key not in _AXES:
        raise ValueError(f"up axis must be one of auto, {', '.join(_AXES)}; got {axis!r}")
    _up_override = _AXES[key].copy()


def upright_up(points) -> np.ndarray:
    """The up axis of the camera policy (module docstring): +z for a shape flat in z, else +y
    (or the axis fixed by :func:`set_up_axis`)."""
    if _up_override is not None:
        return _up_override.copy()
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    P = P[np.all(np.isfinite(P), axis=1)]
    if len(P) == 0:
        return np.array([0.0, 1.0, 0.0])
    ext = P.max(axis=0) - P.min(axis=0)
    if ext[2] < _FLAT * min(ext[0], ext[1]):
        return np.array([0.0, 0.0, 1.0])
    return np.array([0.0, 1.0, 0.0])


def upright_camera(points, facing=None, elevation: float | None = None) -> dict:
    """The camera of the policy (module docstring) for a scene spanning ``points``: a dict for
    :func:`torsion.render.figure` with ``up`` = :func:`upright_up` and the view ``direction``.

    ``facing``: a point to look at from its side (the camera turns about the up axis so that
    the point faces it, e.g. a log-map source or a torsion bump); default: the 3/4 view.
    ``elevation``: degrees above the horizon (default 25°, 55° for a shape flat along up).
    """
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    P = P[np.all(np.isfinite(P), axis=1)]
    up = upright_up(P)
    if elevation is None:
        elevation = _ELEVATION
        if len(P):
            ext = P.max(axis=0) - P.min(axis=0)
            k = int(np.argmax(np.abs(up)))
            others = np.delete(ext, k)
            if ext[k] < _FLAT * others.min():
                elevation = _FLAT_ELEVATION
    azimuth = _AZIMUTH
    if facing is not None and len(P):
        c = 0.5 * (P.min(axis=0) + P.max(axis=0))
        d = np.asarray(facing, dtype=float).reshape(3) - c
        d = d - (d @ up) * up
        if np.linalg.norm(d) > 1e-9 * (np.linalg.norm(P.max(axis=0) - P.min(axis=0)) or 1.0):
            front = _view_direction(up, 0.0, 0.0)
            side = np.cross(up, front)
            azimuth = math.degrees(math.atan2(d @ side, d @ front))
    return dict(direction=_view_direction(up, azimuth, float(elevation)), up=up)


def _set_camera(ps, camera, fit_points: np.ndarray | None, size) -> _View:
    """Point polyscope's camera as ``camera`` says and return the view."""
    camera = _check_camera(camera)
    if "fov" in camera:
        ps.set_vertical_fov_degrees(float(camera["fov"]))

    pts = fit_points
    if pts is None or len(pts) == 0:
        lo, hi = ps.get_bounding_box()
        pts = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) == 0:
        pts = np.zeros((1, 3))
    if not camera:  # "auto": the camera policy
        camera = upright_camera(pts)
    up = _unit(camera["up"], "up") if "up" in camera else upright_up(pts)

    if "position" in camera:
        position = np.asarray(camera["position"], dtype=float).reshape(3)
        if "target" in camera:
            target = np.asarray(camera["target"], dtype=float).reshape(3)
        else:
            target = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
        view = _View(position, target, up)
    else:
        if "direction" in camera:
            to_camera = _unit(camera["direction"], "direction")
        else:
            to_camera = _view_direction(up, float(camera.get("azimuth", _AZIMUTH)),
                                        float(camera.get("elevation", _ELEVATION)))
        if "target" in camera:  # fit the distance around a given target
            target = np.asarray(camera["target"], dtype=float).reshape(3)
            pts = np.vstack([pts, 2 * target - pts])  # symmetric about target, so it stays centred
        view = _fit_camera(pts, to_camera, up, ps.get_vertical_fov_degrees(), size[0] / size[1])
    ps.look_at_dir(view.eye, view.target, view.up)
    return view
