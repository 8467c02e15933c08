"""A recursive tree generator after Weber & Penn 1995, producing what the thesis assumes of XFrog.

Kusternig 2009 expects a tree generator's output (sections 5.3.2-5.3.4, 6.2.1):

* every branch is its own tapered cylinder, *not* welded to its parent ("the individual cylinders are
  usually not interconnected", section 5.3.2), with a circular base ring at its thicker end (the "base
  point" is that ring's centre, section 5.3.3);
* children start on their parent's surface, so their geometry touches the parent's (section 5.3.4);
* exactly four hierarchy levels: 0 trunk, 1 main branches, 2 sub-branches, 3 twigs, most branches being
  twigs (about 1200 of 1500 in the thesis's XFrog tree, section 5.3.4);
* leaves are individual textured quads on the twigs (section 6.2.1).

Geometry (metres, right-handed, Y up)
-------------------------------------
A branch of level ``k`` is a polyline of ``segments`` equal-length segments whose direction turns at the
joints (Weber & Penn's nCurve/nCurveBack/nCurveV). Around each of its ``segments + 1`` ring centres
sit ``sides + 1`` vertices (the last duplicates the first with u = 1: a UV seam). The radius falls
linearly from the base radius to ``base * (1 - taper)`` at the tip. Both ends are open (no caps): the
base is a circular border at the thicker end, as section 5.3.3 uses to find it. Texture coordinates:
u = angle / 2 pi around the branch, v = arc length / (2 pi base radius) along it, so (T, B, N) =
(around, along, outward) is right-handed and never flipped (section 6.2.2); the stored tangents have
w = +1. Normals tilt along the axis by the taper's slope.

A child starts from an interior ring ``i`` of its parent (centre ``c``, parent radius ``r``, ring frame
``(t, u, v)``): with rotation ``phi`` around and down angle ``theta`` from the parent's axis,
``n = cos(phi) u + sin(phi) v``, base point ``c + r n`` (on the parent's surface) and initial direction
``cos(theta) t + sin(theta) n``.

Leaves follow :mod:`scenes.scene`'s convention: the petiole is the middle of the quad's lower edge, uv
(0.5, 0); the leaf's axis (+v) points from the petiole to the tip; tangent = cross(axis, normal).

Determinism: all randomness comes from one ``numpy.random.default_rng(seed)`` drawn in a fixed order,
so the same parameters give the same bytes.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from scenes.errors import CanopyError
from scenes.mesh import Mesh, merge_meshes
from scenes.npz import load_npz, save_npz
from scenes.trees.params import SHAPES, LeafParams, LevelParams, TreeParams

__all__ = ["Tree", "TreeGroundTruth", "build_tree", "shape_ratio", "leaf_quad_arrays", "GENERATOR_VERSION"]

#: bump when the same parameters would give different geometry (cache keys)
GENERATOR_VERSION = 1

_UP = np.array([0.0, 1.0, 0.0])


# --------------------------------------------------------------------------------------------------
# ground truth

@dataclass
class TreeGroundTruth:
    """What the generator knows about the tree it built (the data section 5.3.4 says a custom generator
    can store directly instead of recovering it from the mesh).

    Branches (``B`` of them, ids 0..B-1 in level order; the trunk is branch 0; a parent's id is smaller
    than its children's):

    branch_id, parent_id, level : (B,) int32. ``parent_id`` is -1 for the trunk.
    base_point : (B, 3) float64, metres: the centre of the base ring (on the parent's surface).
    tip_point : (B, 3) float64, metres: the centre of the tip ring.
    axis : (B, 3) float64, unit: direction of the straight chord from base point to tip point (the
        principal axis of section 5.3.3).
    direction : (B, 3) float64, unit: the initial direction at the base (the first segment's).
    length : (B,) float64, metres: arc length along the (bent) axis polyline.
    base_radius, tip_radius : (B,) float64, metres.
    attach_ring : (B,) int32: index of the parent's ring the branch starts from (-1 for the trunk).
    axis_points : (P, 3) float64 and axis_offsets : (B + 1,) int64: branch ``b``'s ring centres, base to
        tip, are ``axis_points[axis_offsets[b]:axis_offsets[b + 1]]``.

    Leaves (``L``, ids 0..L-1 as in the leaf mesh's ``leaf_id``):

    leaf_twig : (L,) int32, the twig's branch id. leaf_petiole : (L, 3) float64, metres.
    leaf_axis, leaf_normal : (L, 3) float64, unit. leaf_width, leaf_length : (L,) float64, metres.
    """

    branch_id: np.ndarray
    parent_id: np.ndarray
    level: np.ndarray
    base_point: np.ndarray
    tip_point: np.ndarray
    axis: np.ndarray
    direction: np.ndarray
    length: np.ndarray
    base_radius: np.ndarray
    tip_radius: np.ndarray
    attach_ring: np.ndarray
    axis_points: np.ndarray
    axis_offsets: np.ndarray
    leaf_twig: np.ndarray
    leaf_petiole: np.ndarray
    leaf_axis: np.ndarray
    leaf_normal: np.ndarray
    leaf_width: np.ndarray
    leaf_length: np.ndarray

    @property
    def n_branches(self) -> int:
        return int(self.branch_id.shape[0])

    @property
    def n_leaves(self) -> int:
        return int(self.leaf_twig.shape[0])

    def branch_axis(self, b: int) -> np.ndarray:
        """Ring centres of branch ``b``, base to tip, (segments + 1, 3) metres."""
        return self.axis_points[self.axis_offsets[b]:self.axis_offsets[b + 1]]

    def level_counts(self) -> tuple[int, ...]:
        return tuple(int(x) for x in np.bincount(self.level, minlength=4))

    def save(self, path: str | os.PathLike) -> Path:
        """Write all arrays to an ``.npz`` file (atomically)."""
        return save_npz(self, path, version=GENERATOR_VERSION)

    @classmethod
    def load(cls, path: str | os.PathLike) -> "TreeGroundTruth":
        """Read a file written by :meth:`save`; a missing or incomplete file raises CanopyError."""
        return cls(**load_npz(cls, path, what="tree ground-truth file", create="write it with TreeGroundTruth.save",
                              fix="regenerate it with TreeGroundTruth.save"))


@dataclass
class Tree:
    """A generated tree: separate branch and leaf meshes (the OBJ groups ``branches`` and ``leaves`` of
    thesis section 6.2.1) and the ground truth.

    ``branches`` carries ``branch_id`` and ``level`` per vertex (``leaf_id`` = -1); ``leaves`` carries
    ``leaf_id`` and, in ``branch_id``, the twig it grows on (``level`` = -1). Both have tangents.
    """

    params: TreeParams
    branches: Mesh
    leaves: Mesh
    truth: TreeGroundTruth

    def mesh(self) -> Mesh:
        """Branches and leaves in one mesh (branch vertices first)."""
        return merge_meshes([self.branches, self.leaves], name=self.params.name)

    def counts(self) -> dict:
        """Triangles, vertices, leaves, branches and branches per level."""
        return {
            "triangles": self.branches.triangle_count + self.leaves.triangle_count,
            "vertices": self.branches.vertex_count + self.leaves.vertex_count,
            "leaves": self.truth.n_leaves,
            "branches": self.truth.n_branches,
            "branches_per_level": self.truth.level_counts(),
        }


# --------------------------------------------------------------------------------------------------
# small vector helpers

def _normalize(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, 1e-300)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.sum(a * b, axis=-1, keepdims=True)


def _rotate(vec: np.ndarray, axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rodrigues: rotate ``vec`` (n, 3) about unit ``axis`` (n, 3) by ``angle`` (n,) radians."""
    c = np.cos(angle)[:, None]
    s = np.sin(angle)[:, None]
    return vec * c + np.cross(axis, vec) * s + axis * _dot(axis, vec) * (1.0 - c)


def _horizontal_perpendicular(d: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to ``d`` (n, 3) and to +Y (falls back to +X for vertical ``d``)."""
    u = np.cross(d, _UP)
    small = np.linalg.norm(u, axis=1) < 1e-6
    if np.any(small):
        u[small] = np.cross(d[small], np.array([1.0, 0.0, 0.0]))
    return _normalize(u)


def shape_ratio(shape: str, ratio: np.ndarray) -> np.ndarray:
    """Weber & Penn's ShapeRatio (their section 4.3): relative main-branch length at ``ratio`` =
    (trunk length - offset) / (trunk length - bare base length), 1 at the crown's base, 0 at the top.
    Floored at 0.05 so that no branch has zero length."""
    r = np.clip(np.asarray(ratio, dtype=np.float64), 0.0, 1.0)
    if shape == "conical":
        out = 0.2 + 0.8 * r
    elif shape == "spherical":
        out = 0.2 + 0.8 * np.sin(np.pi * r)
    elif shape == "hemispherical":
        out = 0.2 + 0.8 * np.sin(0.5 * np.pi * r)
    elif shape == "cylindrical":
        out = np.ones_like(r)
    elif shape == "tapered-cylindrical":
        out = 0.5 + 0.5 * r
    elif shape == "flame":
        out = np.where(r <= 0.7, r / 0.7, (1.0 - r) / 0.3)
    elif shape == "inverse-conical":
        out = 1.0 - 0.8 * r
    elif shape == "tend-flame":
        out = np.where(r <= 0.7, 0.5 + 0.5 * r / 0.7, 0.5 + 0.5 * (1.0 - r) / 0.3)
    else:
        raise CanopyError(f"unknown tree shape '{shape}'; use one of {', '.join(SHAPES)}")
    return np.maximum(out, 0.05)


# --------------------------------------------------------------------------------------------------
# branches, one level at a time

@dataclass
class _Level:
    """All branches of one level (same segments and sides), as (n, ...) arrays."""

    level: int
    ids: np.ndarray          # (n,) branch ids
    parent: np.ndarray       # (n,) parent branch ids (-1 for the trunk)
    attach_ring: np.ndarray  # (n,)
    base: np.ndarray         # (n, 3) base point
    points: np.ndarray       # (n, G+1, 3) ring centres
    seg_dir: np.ndarray      # (n, G, 3) segment directions
    seg_u: np.ndarray        # (n, G, 3) segment frames (u, v, dir) right-handed
    seg_v: np.ndarray
    ring_t: np.ndarray       # (n, G+1, 3) ring frames (u, v, t) right-handed
    ring_u: np.ndarray
    ring_v: np.ndarray
    arc: np.ndarray          # (n, G+1) arc length of each ring from the base, metres
    radius: np.ndarray       # (n, G+1) metres
    length: np.ndarray       # (n,) metres
    phi0: np.ndarray         # (n,) starting rotation for the children / leaves, radians
    lv: LevelParams

    @property
    def n(self) -> int:
        return int(self.ids.shape[0])


def _grow(base: np.ndarray, d0: np.ndarray, length: np.ndarray, r_base: np.ndarray, lv: LevelParams,
          rng: np.random.Generator) -> dict:
    """Axis polylines of ``n`` branches: W&P curvature at each of the ``segments - 1`` joints.

    Joint ``j`` turns the direction about the segment frame's ``u`` (the horizontal perpendicular at the
    base, so positive curve bends towards +Y) by ``curve/segments`` (or the nCurveBack split) plus
    uniform +-curve_var/segments, and about ``v`` by uniform +-curve_var/segments (degrees).
    """
    n, g = base.shape[0], lv.segments
    joint = np.arange(1, g)
    if lv.curve_back == 0.0:
        step = np.full(g - 1, lv.curve / g)
    else:
        step = np.where(joint < g / 2.0, lv.curve / (g / 2.0), lv.curve_back / (g / 2.0))
    rand = rng.uniform(-1.0, 1.0, size=(n, max(g - 1, 0), 2))
    var = np.radians(lv.curve_var / g)
    d = _normalize(d0)
    u = _horizontal_perpendicular(d)
    v = np.cross(d, u)
    dirs, us, vs = [d], [u], [v]
    for j in range(g - 1):
        au = np.radians(step[j]) + var * rand[:, j, 0]
        av = var * rand[:, j, 1]
        angle = np.hypot(au, av)
        axis = (au[:, None] * u + av[:, None] * v) / np.maximum(angle, 1e-300)[:, None]
        d, u, v = (_rotate(x, axis, angle) for x in (d, u, v))
        dirs.append(d), us.append(u), vs.append(v)
    seg_dir, seg_u, seg_v = (np.stack(x, axis=1) for x in (dirs, us, vs))
    seg_len = length / g
    points = np.concatenate([base[:, None, :], base[:, None, :] + np.cumsum(seg_dir * seg_len[:, None, None], axis=1)],
                            axis=1)

    def ring(seg: np.ndarray) -> np.ndarray:
        out = np.empty((n, g + 1, 3))
        out[:, 0], out[:, g] = seg[:, 0], seg[:, -1]
        out[:, 1:g] = seg[:, :-1] + seg[:, 1:]
        return out

    ring_t = _normalize(ring(seg_dir))
    ring_u = ring(seg_u)
    ring_u = _normalize(ring_u - _dot(ring_u, ring_t) * ring_t)
    ring_v = np.cross(ring_t, ring_u)
    frac = np.arange(g + 1) / g
    return dict(points=points, seg_dir=seg_dir, seg_u=seg_u, seg_v=seg_v, ring_t=ring_t, ring_u=ring_u,
                ring_v=ring_v, arc=frac[None, :] * length[:, None],
                radius=r_base[:, None] * (1.0 - lv.taper * frac[None, :]))


def _trunk(params: TreeParams, rng: np.random.Generator) -> _Level:
    lv = params.levels[0]
    tilt = np.radians(lv.down_angle + lv.down_angle_var * rng.uniform(-1.0, 1.0, 1))
    azimuth = rng.uniform(0.0, 2.0 * np.pi, 1)
    d0 = np.stack([np.sin(tilt) * np.cos(azimuth), np.cos(tilt), np.sin(tilt) * np.sin(azimuth)], axis=1)
    length = lv.length * (1.0 + lv.length_var * rng.uniform(-1.0, 1.0, 1))
    r_base = lv.radius_ratio * length
    base = np.zeros((1, 3))
    geo = _grow(base, d0, length, r_base, lv, rng)
    return _Level(level=0, ids=np.zeros(1, np.int64), parent=np.full(1, -1, np.int64),
                  attach_ring=np.full(1, -1, np.int64), base=base, length=length,
                  phi0=rng.uniform(0.0, 2.0 * np.pi, 1), lv=lv, **geo)


def _children(parent: _Level, k: int, params: TreeParams, first_id: int, rng: np.random.Generator) -> _Level:
    """Level ``k``: ``count`` children per parent, each from an interior ring of its parent."""
    lv = params.levels[k]
    c, g = lv.count, parent.lv.segments
    n = parent.n * c
    pidx = np.repeat(np.arange(parent.n), c)
    j = np.tile(np.arange(c), parent.n).astype(np.float64)
    frac = lv.start + (1.0 - lv.start) * (j + 0.5 + 0.3 * rng.uniform(-1.0, 1.0, n)) / c
    ring = np.clip(np.rint(frac * g), 1, g - 1).astype(np.int64)
    phi = parent.phi0[pidx] + np.radians(lv.rotate) * j + np.radians(lv.rotate_var) * rng.uniform(-1.0, 1.0, n)
    theta = np.radians(np.clip(lv.down_angle + lv.down_angle_var * rng.uniform(-1.0, 1.0, n), 0.0, 180.0))
    centre = parent.points[pidx, ring]
    t, u, v = parent.ring_t[pidx, ring], parent.ring_u[pidx, ring], parent.ring_v[pidx, ring]
    r_parent = parent.radius[pidx, ring]
    radial = np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v
    d0 = np.cos(theta)[:, None] * t + np.sin(theta)[:, None] * radial
    base = centre + r_parent[:, None] * radial
    offset = parent.arc[pidx, ring]
    lp = parent.length[pidx]
    if k == 1:  # W&P: main branches follow the tree's shape over the crown
        ratio = (lp - offset) / np.maximum(lp * (1.0 - lv.start), 1e-12)
        length = lp * lv.length * shape_ratio(params.shape, ratio)
    else:       # W&P: length_child_max * (length_parent - 0.6 * offset)
        length = lv.length * (lp - 0.6 * offset)
    length = length * (1.0 + lv.length_var * rng.uniform(-1.0, 1.0, n))
    r_base = lv.radius_ratio * r_parent
    geo = _grow(base, d0, length, r_base, lv, rng)
    return _Level(level=k, ids=first_id + np.arange(n, dtype=np.int64), parent=parent.ids[pidx],
                  attach_ring=ring, base=base, length=length, phi0=rng.uniform(0.0, 2.0 * np.pi, n),
                  lv=lv, **geo)


def _ring_template(g: int, s: int) -> np.ndarray:
    """Triangles of one (g segments x s sides) tube with (s + 1) vertices per ring, CCW from outside."""
    i, k = np.meshgrid(np.arange(g), np.arange(s), indexing="ij")
    a = (i * (s + 1) + k).ravel()
    b, c, d = a + 1, a + s + 2, a + s + 1
    return np.stack([np.stack([a, b, c], 1), np.stack([a, c, d], 1)], axis=1).reshape(-1, 3)


def _level_mesh(lvl: _Level, vertex_offset: int) -> dict:
    """Vertex arrays of all tubes of one level (see the module docstring for the UV layout)."""
    s = lvl.lv.sides
    ang = 2.0 * np.pi * np.arange(s + 1) / s
    cos, sin = np.cos(ang)[None, None, :, None], np.sin(ang)[None, None, :, None]
    u, v, t = lvl.ring_u[:, :, None, :], lvl.ring_v[:, :, None, :], lvl.ring_t[:, :, None, :]
    radial = cos * u + sin * v                                            # (n, G+1, S+1, 3)
    positions = lvl.points[:, :, None, :] + lvl.radius[:, :, None, None] * radial
    slope = (lvl.radius[:, 0] - lvl.radius[:, -1]) / lvl.length           # taper: normals lean to the tip
    normals = _normalize(radial + slope[:, None, None, None] * t)
    tangent = -sin * u + cos * v
    n, rings = lvl.n, lvl.points.shape[1]
    uv_u = np.broadcast_to(ang[None, None, :] / (2.0 * np.pi), (n, rings, s + 1))
    uv_v = np.broadcast_to((lvl.arc / (2.0 * np.pi * lvl.radius[:, :1]))[:, :, None], (n, rings, s + 1))
    per = rings * (s + 1)
    template = _ring_template(rings - 1, s)
    indices = template[None, :, :] + (vertex_offset + per * np.arange(n))[:, None, None]
    return dict(
        positions=positions.reshape(-1, 3), normals=normals.reshape(-1, 3),
        uvs=np.stack([uv_u, uv_v], axis=-1).reshape(-1, 2),
        tangents=np.concatenate([tangent, np.ones(tangent.shape[:-1] + (1,))], axis=-1).reshape(-1, 4),
        indices=indices.reshape(-1, 3),
        branch_id=np.repeat(lvl.ids, per), level=np.full(n * per, lvl.level),
    )


# --------------------------------------------------------------------------------------------------
# leaves

def leaf_quad_arrays(petiole: np.ndarray, axis: np.ndarray, normal: np.ndarray, width: np.ndarray,
                     length: np.ndarray) -> dict:
    """Vectorised :func:`scenes.scene.leaf_quads_mesh`: the same corners, UVs, triangles and tangents.

    Inputs are (L, 3) and (L,) arrays (metres); ``normal`` is the front side, ``axis`` is made
    perpendicular to it. UV (0, 0) is the lower-left corner, the petiole is at (0.5, 0), triangles
    (0, 1, 2) and (0, 2, 3) per leaf, tangent = cross(axis, normal) with w = +1 (never flipped).
    """
    nrm = _normalize(np.asarray(normal, dtype=np.float64))
    b = np.asarray(axis, dtype=np.float64)
    b = _normalize(b - _dot(b, nrm) * nrm)
    t = np.cross(b, nrm)
    cu = np.array([0.0, 1.0, 1.0, 0.0])
    cv = np.array([0.0, 0.0, 1.0, 1.0])
    w = np.asarray(width, dtype=np.float64)[:, None, None]
    ln = np.asarray(length, dtype=np.float64)[:, None, None]
    positions = (np.asarray(petiole, dtype=np.float64)[:, None, :] + (cu - 0.5)[None, :, None] * w * t[:, None, :]
                 + cv[None, :, None] * ln * b[:, None, :])
    count = positions.shape[0]
    quad = np.array([[0, 1, 2], [0, 2, 3]])
    indices = quad[None, :, :] + 4 * np.arange(count)[:, None, None]
    return dict(
        positions=positions.reshape(-1, 3),
        normals=np.repeat(nrm, 4, axis=0),
        uvs=np.tile(np.stack([cu, cv], axis=1), (count, 1)),
        tangents=np.concatenate([np.repeat(t, 4, axis=0), np.ones((4 * count, 1))], axis=1),
        indices=indices.reshape(-1, 3),
    )


def _leaves(twigs: _Level, lp: LeafParams, rng: np.random.Generator) -> dict:
    """``per_twig`` leaves on every twig, spread from ``start`` to the tip, rotating by ``rotate``."""
    m, g = lp.per_twig, twigs.lv.segments
    n = twigs.n * m
    tw = np.repeat(np.arange(twigs.n), m)
    j = np.tile(np.arange(m), twigs.n).astype(np.float64)
    frac = lp.start + (1.0 - lp.start) * (j + 0.5 + 0.3 * rng.uniform(-1.0, 1.0, n)) / m
    x = frac * g
    seg = np.clip(np.floor(x), 0, g - 1).astype(np.int64)
    f = (x - seg)[:, None]
    point = twigs.points[tw, seg] * (1.0 - f) + twigs.points[tw, seg + 1] * f
    d, u, v = twigs.seg_dir[tw, seg], twigs.seg_u[tw, seg], twigs.seg_v[tw, seg]
    r = twigs.radius[tw, 0] * (1.0 - twigs.lv.taper * frac)
    phi = twigs.phi0[tw] + np.radians(lp.rotate) * j + np.radians(lp.rotate_var) * rng.uniform(-1.0, 1.0, n)
    radial = np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v
    size = 1.0 + lp.size_var * rng.uniform(-1.0, 1.0, n)
    length, width = lp.length * size, lp.width * size
    petiole = point + (r + lp.stalk * length)[:, None] * radial
    theta = np.radians(np.clip(lp.angle + lp.angle_var * rng.uniform(-1.0, 1.0, n), 0.0, 180.0))
    axis = np.cos(theta)[:, None] * d + np.sin(theta)[:, None] * radial
    n0 = np.cos(theta)[:, None] * radial - np.sin(theta)[:, None] * d      # in the (twig, radial) plane
    n0 = n0 * np.where(n0[:, 1:2] < 0.0, -1.0, 1.0)                        # the upper side is the front
    nrm = (1.0 - lp.up) * n0 + lp.up * _UP
    nrm = nrm - _dot(nrm, axis) * axis
    norm = np.linalg.norm(nrm, axis=1, keepdims=True)
    nrm = np.where(norm > 1e-6, nrm / np.maximum(norm, 1e-300), n0)
    twist = np.radians(lp.twist_var) * rng.uniform(-1.0, 1.0, n)
    nrm = _normalize(nrm * np.cos(twist)[:, None] + np.cross(axis, nrm) * np.sin(twist)[:, None])
    quads = leaf_quad_arrays(petiole, axis, nrm, width, length)
    quads.update(leaf_id=np.repeat(np.arange(n), 4), branch_id=np.repeat(twigs.ids[tw], 4),
                 level=np.full(4 * n, -1))
    truth = dict(leaf_twig=twigs.ids[tw].astype(np.int32), leaf_petiole=petiole, leaf_axis=axis,
                 leaf_normal=nrm, leaf_width=width, leaf_length=length)
    return {"mesh": quads, "truth": truth}


# --------------------------------------------------------------------------------------------------

def build_tree(params: TreeParams) -> Tree:
    """Grow the tree of ``params`` (Weber & Penn 1995, reduced to thesis section 5.3's four levels).

    Returns the branch mesh (one open tapered tube per branch, not welded), the leaf mesh (one quad per
    leaf) and the :class:`TreeGroundTruth`. Deterministic in ``params`` (including ``params.seed``).
    """
    params.validate(f"tree '{params.name}'")
    rng = np.random.default_rng(params.seed)
    levels = [_trunk(params, rng)]
    next_id = 1
    for k in range(1, 4):
        levels.append(_children(levels[-1], k, params, next_id, rng))
        next_id += levels[-1].n
    leaves = _leaves(levels[3], params.leaves, rng)

    parts, offset = [], 0
    for lvl in levels:
        part = _level_mesh(lvl, offset)
        offset += part["positions"].shape[0]
        parts.append(part)
    cat = {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
    n_vertices = cat["positions"].shape[0]
    branches = Mesh(positions=cat["positions"], normals=cat["normals"], uvs=cat["uvs"], indices=cat["indices"],
                    tangents=cat["tangents"], branch_id=cat["branch_id"], leaf_id=np.full(n_vertices, -1),
                    level=cat["level"], name=f"{params.name}/branches")
    lm = leaves["mesh"]
    leaf_mesh = Mesh(positions=lm["positions"], normals=lm["normals"], uvs=lm["uvs"], indices=lm["indices"],
                     tangents=lm["tangents"], branch_id=lm["branch_id"], leaf_id=lm["leaf_id"], level=lm["level"],
                     name=f"{params.name}/leaves")

    def col(attr: str) -> np.ndarray:
        return np.concatenate([getattr(lvl, attr) for lvl in levels])

    rings = np.concatenate([np.full(lvl.n, lvl.points.shape[1], np.int64) for lvl in levels])
    base = col("base")
    tip = np.concatenate([lvl.points[:, -1] for lvl in levels])
    radius_base = np.concatenate([lvl.radius[:, 0] for lvl in levels])
    radius_tip = np.concatenate([lvl.radius[:, -1] for lvl in levels])
    truth = TreeGroundTruth(
        branch_id=col("ids").astype(np.int32), parent_id=col("parent").astype(np.int32),
        level=np.concatenate([np.full(lvl.n, lvl.level, np.int32) for lvl in levels]),
        base_point=base, tip_point=tip, axis=_normalize(tip - base),
        direction=np.concatenate([lvl.seg_dir[:, 0] for lvl in levels]),
        length=col("length"), base_radius=radius_base, tip_radius=radius_tip,
        attach_ring=col("attach_ring").astype(np.int32),
        axis_points=np.concatenate([lvl.points.reshape(-1, 3) for lvl in levels]),
        axis_offsets=np.concatenate([[0], np.cumsum(rings)]).astype(np.int64),
        **leaves["truth"],
    )
    return Tree(params=params, branches=branches, leaves=leaf_mesh, truth=truth)
