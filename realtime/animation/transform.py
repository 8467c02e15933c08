"""The per-vertex animation of thesis 5.5 in NumPy: the reference that ``animate.glsl`` must match.

Per vertex the runtime knows its rest position, normal, tangent (and for leaves texture coordinates),
its branch index and four hierarchy weights (:mod:`realtime.animation.hierarchy`), and per tree the
branch data texture, the motion textures (:mod:`realtime.animation.motion`) and the uniforms of
:class:`AnimationParams`. Nothing depends on earlier frames (5.5).

Branches (5.5.1), per level k = 3 (twigs) down to 0 (trunk), for levels with weight ``x > 0``:

1. Motion-texture lookup at ``start + (time + phase) * speed_k * speed_scale * dir_k`` (one random
   start and a per-branch speed per branch; ``dir_k`` has an irrational slope), bilinear with
   wrap-around, done by hand from four texel fetches so that every GPU filters identically.
2. Amplitudes along r and s (fractions of the branch length L)::

       A_r = a_b (amplitude_k * wind_strength * strength_gain_k * R + dot(W, r))
       A_s = a_b (amplitude_k * wind_strength * strength_gain_k * G + dot(W, s))

   (``a_b``: the branch's length relative to its level's mean, thesis 5.3.8; ``W``: directional wind
   in object space, its length the added deflection; wind strength's influence doubles per level).
3. Beam bend (5.2): deflection vector ``A = A_r r + A_s s`` times the fitted shape
   ``u(x) = c2 x^2 + c4 x^4`` (Eq. 5.3). Length correction (5.2.2): the point slides back along the
   sheared curve to ``xi`` where the curve's arc length is ``x`` again
   (:func:`realtime.animation.beam.corrected_parameter`, two Newton steps). The axis point
   ``C = B + x L t`` moves to ``C' = B + L (xi t + u(xi) A)``; the vertex, its normal and tangent
   rotate about it with the bend, from ``t`` to the bent tangent ``(t + u'(xi) A) / S``,
   ``S = sqrt(1 + |u'(xi) A|^2)``: ``p' = C' + R (p - C)``. Applying twigs first and the trunk last
   makes every finer level ride rigidly on its parent (children inherit the parent's weight at their
   base, so they rotate and translate with that point).

Leaves (5.5.2), after their twig's motion: the 3D leaf noise is read at
``p * leaf_noise_scale + (time + phase) * leaf_velocity`` (the noise drifts through the crown with the
wind; positions already moved by the branches decorrelate neighbours); R and G rotate the leaf about
its normal and tangent (lateral motion of the tip along tangent and normal), B twists it about its
axis (torsion around the petiole); the pivot is the petiole ``p - (u - 0.5) w T - v l B`` from the
texture coordinates and the tree's mean leaf size ``(w, l)``; angles scale with wind strength.

``simplified`` (Table 6.1): positions only, no length correction, no rotations: ``p += L u(x) A`` per
level, and leaves move their vertices only.

References
----------
Kusternig, A. (2009). Real-Time Rendering of Dynamic Vegetation. Diploma thesis, TU Wien, sections 5.2,
    5.5 (Figs. 5.11-5.12) and Table 6.1.
Habel, R., Kusternig, A., Wimmer, M. (2009). Physically Guided Animation of Trees. Computer Graphics
    Forum 28(2).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from realtime.animation.hierarchy import TEXTURE_ROWS, AnimationData
from realtime.animation.motion import MotionTextures, sample_bilinear, sample_trilinear
from scenes.errors import CanopyError

__all__ = ["AnimationParams", "animate", "animate_branches", "animate_leaves", "rotate_bend", "rotate_vector",
           "UNIFORM_NAMES", "DEFAULT_LEAF_DRIFT"]

#: the leaf noise drifts along this object-space direction when there is no directional wind
DEFAULT_LEAF_DRIFT = (0.6, 0.0, 0.8)

#: AnimationParams field -> GLSL uniform (derived uniforms are computed by AnimationParams.uniforms)
UNIFORM_NAMES = {
    "time": "u_time", "phase": "u_phase", "amplitude": "u_amplitude", "frequency": "u_speed",
    "wind": "u_wind", "wind_strength": "u_wind_strength", "strength_gain": "u_strength_gain",
    "leaf_amplitude": "u_leaf_amplitude", "leaf_torsion": "u_leaf_torsion", "leaf_frequency": "u_leaf_velocity",
    "leaf_noise_scale": "u_leaf_noise_scale", "leaf_size": "u_leaf_size", "simplified": "u_simplified",
    "levels": "u_levels",
}


@dataclass
class AnimationParams:
    """The artist's parameter set of thesis 5.5.3 (all runtime uniforms of ``animate.glsl``).

    time, phase : seconds (``u_time``, ``u_phase``: the per-tree offset of 5.5.3).
    amplitude : (4,) turbulent tip deflection per unit noise, fraction of the branch length, per level
        (``u_amplitude``; falls with the level, 5.5.1).
    frequency : (4,) Hz at which each level's motion texture plays its resonance (``u_speed`` holds the
        derived trajectory speed, texture widths per second). Doubling per level is the thesis's
        default; :meth:`for_tree` uses Coder's f0 of the tree's mean branch lengths instead (which
        nearly doubles per level too).
    wind : (3,) directional wind in object space (``u_wind``); its length is the added deflection
        (fraction of L) of a branch across it (5.5.1).
    wind_strength : turbulent wind strength (``u_wind_strength``); its influence on level k is
        ``strength_gain[k]`` times larger (``u_strength_gain``, default 1, 2, 4, 8: factor 2 per level).
    leaf_amplitude, leaf_torsion : radians per unit noise at wind strength 1 (lateral, torsion).
    leaf_frequency : texture widths per second the leaf noise drifts (``u_leaf_velocity`` holds the
        vector along the wind, or :data:`DEFAULT_LEAF_DRIFT` without wind).
    leaf_noise_scale : texture widths per metre (``u_leaf_noise_scale``).
    leaf_size : (2,) mean leaf width and length, metres (``u_leaf_size``; the torsion pivot).
    simplified : positions only, no length correction (``u_simplified``; Table 6.1).
    levels : hierarchy levels evaluated, 1..4 (``u_levels``; scalable complexity, 5.5.4).
    """

    time: float = 0.0
    phase: float = 0.0
    amplitude: tuple = (0.04, 0.03, 0.02, 0.015)
    frequency: tuple = (0.8, 1.6, 3.2, 6.4)
    wind: tuple = (0.0, 0.0, 0.0)
    wind_strength: float = 0.5
    strength_gain: tuple = (1.0, 2.0, 4.0, 8.0)
    leaf_amplitude: float = 0.3
    leaf_torsion: float = 0.4
    leaf_frequency: float = 1.0
    leaf_noise_scale: float = 0.5
    leaf_size: tuple = (0.065, 0.09)
    simplified: bool = False
    levels: int = 4

    @classmethod
    def for_tree(cls, data: AnimationData, motion: MotionTextures, **overrides) -> "AnimationParams":
        """Defaults for a tree: Coder's resonance per level (``motion.f0``) and the mean leaf size."""
        values = dict(frequency=tuple(float(f) for f in motion.f0))
        if data.n_leaves and np.all(data.leaf_size > 0):
            values["leaf_size"] = tuple(float(v) for v in data.leaf_size)
        values.update(overrides)
        return cls(**values)

    def at(self, time: float) -> "AnimationParams":
        return replace(self, time=float(time))

    def validate(self) -> "AnimationParams":
        for name in ("amplitude", "frequency", "strength_gain"):
            if np.asarray(getattr(self, name)).shape != (4,):
                raise CanopyError(f"AnimationParams.{name} needs 4 values, one per hierarchy level")
        if np.asarray(self.wind).shape != (3,) or np.asarray(self.leaf_size).shape != (2,):
            raise CanopyError("AnimationParams.wind needs 3 values and leaf_size 2")
        if not 1 <= int(self.levels) <= 4:
            raise CanopyError(f"AnimationParams.levels must be 1..4 (got {self.levels})")
        return self

    def leaf_velocity(self) -> np.ndarray:
        """Drift of the leaf noise, texture widths per second (object space)."""
        w = np.asarray(self.wind, dtype=np.float64)
        n = np.linalg.norm(w)
        d = w / n if n > 0 else np.asarray(DEFAULT_LEAF_DRIFT) / np.linalg.norm(DEFAULT_LEAF_DRIFT)
        return self.leaf_frequency * d

    def uniforms(self, motion: MotionTextures) -> dict:
        """GLSL uniform name -> value (floats / tuples), including the derived ones."""
        return {"u_time": float(self.time), **self.static_uniforms(motion)}

    def static_uniforms(self, motion: MotionTextures) -> dict:
        """:meth:`uniforms` without ``u_time``: what stays put from frame to frame while the parameters
        do (the renderer computes it once per parameter set, :meth:`realtime.animation.runtime.TreeAnimation.bind`)."""
        self.validate()
        return {
            "u_phase": float(self.phase),
            "u_amplitude": tuple(float(v) for v in self.amplitude),
            "u_speed": tuple(float(v) for v in motion.speed(self.frequency)),
            "u_wind": tuple(float(v) for v in self.wind), "u_wind_strength": float(self.wind_strength),
            "u_strength_gain": tuple(float(v) for v in self.strength_gain),
            "u_trajectory": [tuple(float(c) for c in d) for d in motion.directions],
            "u_leaf_amplitude": float(self.leaf_amplitude), "u_leaf_torsion": float(self.leaf_torsion),
            "u_leaf_velocity": tuple(float(v) for v in self.leaf_velocity()),
            "u_leaf_noise_scale": float(self.leaf_noise_scale),
            "u_leaf_size": tuple(float(v) for v in self.leaf_size),
            "u_simplified": int(bool(self.simplified)), "u_levels": int(self.levels),
        }


# --------------------------------------------------------------------------------------------------

def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.sum(a * b, axis=-1, keepdims=True)


def rotate_bend(v: np.ndarray, t: np.ndarray, g: np.ndarray, stretch: np.ndarray) -> np.ndarray:
    """Rotate ``v`` (n, 3) in the plane of the unit axis ``t`` and the slope vector ``g`` (n, 3, normal
    to t) by the angle whose tangent is ``|g|``: t goes to ``(t + g) / stretch``, ``stretch =
    sqrt(1 + |g|^2)`` (n, 1). Written without normalising ``g`` (exact at g = 0)."""
    gs = g / stretch
    cm1 = -_dot(g, g) / (stretch * (stretch + 1.0))          # cos - 1
    tv = _dot(t, v)
    gv = _dot(gs, v)
    return v + tv * (cm1 * t + gs) - gv * t - (stretch / (stretch + 1.0)) * gv * gs


def rotate_vector(v: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Rodrigues rotation of ``v`` (n, 3) by the rotation vector ``omega`` (n, 3, radians)."""
    a = np.linalg.norm(omega, axis=-1, keepdims=True)
    half = 0.5 * a
    small = a < 1e-6
    sa = np.where(small, 1.0, np.sin(a) / np.where(small, 1.0, a))
    sh = np.where(small, 1.0, np.sin(half) / np.where(small, 1.0, half))
    k2 = 0.5 * sh * sh                                        # (1 - cos a) / a^2
    c1 = np.cross(omega, v)
    return v + sa * c1 + k2 * np.cross(omega, c1)


def _stretch(y, amp, c2, c4):
    g = amp * y * (2.0 * c2 + 4.0 * c4 * y * y)
    return np.sqrt(1.0 + g * g)


def _fetch(texture: np.ndarray, branch: np.ndarray, row: int) -> np.ndarray:
    width = texture.shape[1]
    return texture[(branch // width) * TEXTURE_ROWS + row, branch % width].astype(np.float64)


def animate_branches(positions, normals, tangents, branch, weights, texture: np.ndarray, motion: MotionTextures,
                     params: AnimationParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Animated (positions, normals, tangents) of branch-hierarchy vertices, float64 (tangent w kept).

    ``branch`` (n,) column index, ``weights`` (n, 4), ``texture`` the branch data texture."""
    p = np.array(positions, dtype=np.float64).reshape(-1, 3)
    n = np.array(normals, dtype=np.float64).reshape(-1, 3)
    tg = np.array(tangents, dtype=np.float64).reshape(-1, 4)
    b = np.rint(np.asarray(branch, dtype=np.float64)).astype(np.int64).reshape(-1)
    w = np.asarray(weights, dtype=np.float64).reshape(-1, 4)
    params.validate()
    time = float(params.time) + float(params.phase)
    speed = motion.speed(params.frequency)
    wind = np.asarray(params.wind, dtype=np.float64)
    for k in range(int(params.levels) - 1, -1, -1):
        sel = np.flatnonzero(w[:, k] > 0.0)
        if sel.size == 0:
            continue
        bk = b[sel]
        x = w[sel, k][:, None]
        q0, q1, q2, q3, q4 = (_fetch(texture, bk, 5 * k + i) for i in range(5))
        base, length = q0[:, :3], q0[:, 3:4]
        t, c2 = q1[:, :3], q1[:, 3:4]
        r, c4 = q2[:, :3], q2[:, 3:4]
        s, amp_b = q3[:, :3], q3[:, 3:4]
        uv = q4[:, :2] + (time * speed[k] * q4[:, 2:3]) * motion.directions[k][None, :]
        noise = sample_bilinear(motion.textures[k], uv)
        turb = float(params.amplitude[k]) * float(params.wind_strength) * float(params.strength_gain[k])
        ar = amp_b * (turb * noise[:, 0:1] + r @ wind[:, None])
        as_ = amp_b * (turb * noise[:, 1:2] + s @ wind[:, None])
        a_vec = ar * r + as_ * s
        if params.simplified:
            p[sel] += length * a_vec * (x * x * (c2 + c4 * x * x))
            continue
        a_len = np.linalg.norm(a_vec, axis=1, keepdims=True)
        y = x
        for _ in range(2):
            arc = y / 6.0 * (1.0 + 4.0 * _stretch(0.5 * y, a_len, c2, c4) + _stretch(y, a_len, c2, c4))
            y = np.maximum(y - (arc - x) / _stretch(y, a_len, c2, c4), 0.0)
        u = y * y * (c2 + c4 * y * y)
        du = y * (2.0 * c2 + 4.0 * c4 * y * y)
        g = a_vec * du
        stretch = np.sqrt(1.0 + _dot(g, g))
        rest = base + x * length * t
        bent = base + length * (y * t + a_vec * u)
        p[sel] = bent + rotate_bend(p[sel] - rest, t, g, stretch)
        n[sel] = rotate_bend(n[sel], t, g, stretch)
        tg[sel, :3] = rotate_bend(tg[sel, :3], t, g, stretch)
    return p, n, tg


def animate_leaves(positions, normals, tangents, uvs, branch, weights, texture: np.ndarray, motion: MotionTextures,
                   params: AnimationParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Animated leaf vertices: their twig's hierarchy motion, then the leaf's own (thesis 5.5.2)."""
    if motion.leaf is None:
        raise CanopyError("these motion textures have no leaf noise; build them with leaf_size > 0")
    p, n, tg = animate_branches(positions, normals, tangents, branch, weights, texture, motion, params)
    uv = np.asarray(uvs, dtype=np.float64).reshape(-1, 2)
    time = float(params.time) + float(params.phase)
    bit = tg[:, 3:4] * np.cross(n, tg[:, :3])
    pivot = (p - (uv[:, 0:1] - 0.5) * float(params.leaf_size[0]) * tg[:, :3]
             - uv[:, 1:2] * float(params.leaf_size[1]) * bit)
    coords = p * float(params.leaf_noise_scale) + time * params.leaf_velocity()[None, :]
    m = sample_trilinear(motion.leaf, coords)
    g = float(params.wind_strength)
    omega = g * (float(params.leaf_amplitude) * (m[:, 0:1] * n + m[:, 1:2] * tg[:, :3])
                 + float(params.leaf_torsion) * m[:, 2:3] * bit)
    p = pivot + rotate_vector(p - pivot, omega)
    if not params.simplified:
        n = rotate_vector(n, omega)
        tg[:, :3] = rotate_vector(tg[:, :3], omega)
    return p, n, tg


def animate(mesh, data: AnimationData, motion: MotionTextures, params: AnimationParams, *, leaves: bool = False
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Animate a whole :class:`scenes.mesh.Mesh` (the branch mesh, or with ``leaves=True`` the leaf mesh)
    with the per-vertex data of ``data``. Returns float64 (positions, normals, tangents)."""
    tangents = mesh.tangents if mesh.tangents is not None else np.zeros((mesh.vertex_count, 4), np.float32)
    if leaves:
        return animate_leaves(mesh.positions, mesh.normals, tangents, mesh.uvs, data.leaf_vertex_branch,
                              data.leaf_vertex_weights, data.texture, motion, params)
    return animate_branches(mesh.positions, mesh.normals, tangents, data.vertex_branch, data.vertex_weights,
                            data.texture, motion, params)
