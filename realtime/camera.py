"""View and projection matrices (OpenGL conventions: right-handed eye space looking down -z,
clip-space depth in [-1, 1]). Matrices are numpy float64, column vectors (``clip = P @ V @ p``).
"""

from __future__ import annotations

import math

import numpy as np

from scenes.scene import Camera

__all__ = ["look_at", "perspective", "orthographic", "view_projection"]


def look_at(eye, target, up) -> np.ndarray:
    """World -> eye matrix for a camera at ``eye`` looking at ``target``."""
    eye = np.asarray(eye, dtype=np.float64)
    f = np.asarray(target, dtype=np.float64) - eye
    f /= np.linalg.norm(f)
    s = np.cross(f, np.asarray(up, dtype=np.float64))
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective(fov_y_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    """The OpenGL perspective projection (gluPerspective) for a full vertical field of view."""
    f = 1.0 / math.tan(math.radians(fov_y_deg) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0] = f / aspect
    m[1, 1] = f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def orthographic(width: float, height: float, near: float, far: float) -> np.ndarray:
    """The OpenGL orthographic projection (glOrtho) of a ``width`` x ``height`` window centred on the
    view axis."""
    m = np.eye(4)
    m[0, 0] = 2.0 / width
    m[1, 1] = 2.0 / height
    m[2, 2] = -2.0 / (far - near)
    m[2, 3] = -(far + near) / (far - near)
    return m


def view_projection(camera: Camera, *, near: float, far: float) -> np.ndarray:
    """``P @ V``: perspective, or orthographic when ``camera.ortho_size`` is set."""
    view = look_at(camera.position, camera.target, camera.up)
    if camera.ortho_size is not None:
        return orthographic(float(camera.ortho_size[0]), float(camera.ortho_size[1]), near, far) @ view
    return perspective(camera.fov_y_deg, camera.aspect, near, far) @ view

