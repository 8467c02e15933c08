"""The one triangle-mesh structure that both renderers draw.

Attributes are per vertex (one index per triangle corner, as a GPU wants it; thesis section 6.2.4).
Units are metres in a right-handed, Y-up world. Texture coordinates follow the OpenGL/OBJ convention:
``v`` grows upward in the image, so ``(0, 0)`` is the image's bottom-left corner (see
:mod:`scenes.textures` for how texture arrays are stored).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from scenes.errors import CanopyError

__all__ = ["Mesh", "merge_meshes", "compute_tangents"]


@dataclass
class Mesh:
    """Triangles with per-vertex attributes.

    positions : (N, 3) float32, metres.
    normals : (N, 3) float32, unit length, pointing out of the front side.
    uvs : (N, 2) float32.
    indices : (M, 3) uint32, counter-clockwise seen from the front side.
    tangents : (N, 4) float32 or None: tangent (direction of increasing u) and, in w, the handedness
        sign of the bitangent ``B = w * cross(N, T)`` (Lengyel's convention; thesis section 6.2.2).
    branch_id, leaf_id : (N,) int32 or None; -1 where the vertex is not on a branch / leaf.
    level : (N,) int32 or None; hierarchy level of the vertex's branch (0 = trunk .. 3 = twigs), -1 for
        leaves.
    """

    positions: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray
    indices: np.ndarray
    tangents: np.ndarray | None = None
    branch_id: np.ndarray | None = None
    leaf_id: np.ndarray | None = None
    level: np.ndarray | None = None
    name: str = field(default="mesh")

    def __post_init__(self) -> None:
        self.positions = np.ascontiguousarray(self.positions, dtype=np.float32).reshape(-1, 3)
        self.normals = np.ascontiguousarray(self.normals, dtype=np.float32).reshape(-1, 3)
        self.uvs = np.ascontiguousarray(self.uvs, dtype=np.float32).reshape(-1, 2)
        self.indices = np.ascontiguousarray(self.indices, dtype=np.uint32).reshape(-1, 3)
        if self.tangents is not None:
            self.tangents = np.ascontiguousarray(self.tangents, dtype=np.float32).reshape(-1, 4)
        for attr in ("branch_id", "leaf_id", "level"):
            value = getattr(self, attr)
            if value is not None:
                setattr(self, attr, np.ascontiguousarray(value, dtype=np.int32).reshape(-1))

    @property
    def vertex_count(self) -> int:
        return int(self.positions.shape[0])

    @property
    def triangle_count(self) -> int:
        return int(self.indices.shape[0])

    def validate(self) -> "Mesh":
        """Raise :class:`CanopyError` for inconsistent sizes, non-finite values, out-of-range indices
        or degenerate (zero-area) triangles; return ``self``."""
        n = self.vertex_count
        if n == 0 or self.triangle_count == 0:
            raise CanopyError(f"mesh '{self.name}': empty (vertices={n}, triangles={self.triangle_count})")
        for attr in ("normals", "uvs", "tangents", "branch_id", "leaf_id", "level"):
            value = getattr(self, attr)
            if value is not None and value.shape[0] != n:
                raise CanopyError(f"mesh '{self.name}': {attr} has {value.shape[0]} rows for {n} vertices")
        for attr in ("positions", "normals", "uvs", "tangents"):
            value = getattr(self, attr)
            if value is not None and not np.all(np.isfinite(value)):
                raise CanopyError(f"mesh '{self.name}': {attr} holds NaN or infinite values; fix the source geometry")
        if int(self.indices.max()) >= n:
            raise CanopyError(f"mesh '{self.name}': triangle index {int(self.indices.max())} out of range for {n} vertices")
        p = self.positions.astype(np.float64)
        a, b, c = p[self.indices[:, 0]], p[self.indices[:, 1]], p[self.indices[:, 2]]
        area2 = np.linalg.norm(np.cross(b - a, c - a), axis=1)
        scale = max(float(np.ptp(p, axis=0).max()), 1e-12)
        bad = np.flatnonzero(area2 <= 1e-12 * scale * scale)
        if bad.size:
            raise CanopyError(f"mesh '{self.name}': {bad.size} degenerate (zero-area) triangle(s), first at "
                              f"triangle {int(bad[0])}; remove them from the source geometry")
        lengths = np.linalg.norm(self.normals, axis=1)
        if np.any(lengths < 1e-6):
            raise CanopyError(f"mesh '{self.name}': {int(np.sum(lengths < 1e-6))} zero-length normal(s); "
                              f"recompute normals")
        return self


def merge_meshes(meshes: list[Mesh], *, name: str = "merged") -> Mesh:
    """Concatenate meshes, offsetting indices. Optional attributes survive only if all have them."""
    if not meshes:
        raise CanopyError("merge_meshes: nothing to merge")
    offsets = np.cumsum([0] + [m.vertex_count for m in meshes[:-1]])

    def cat(attr: str):
        values = [getattr(m, attr) for m in meshes]
        return None if any(v is None for v in values) else np.concatenate(values)

    return Mesh(
        positions=np.concatenate([m.positions for m in meshes]),
        normals=np.concatenate([m.normals for m in meshes]),
        uvs=np.concatenate([m.uvs for m in meshes]),
        indices=np.concatenate([m.indices + np.uint32(o) for m, o in zip(meshes, offsets)]),
        tangents=cat("tangents"),
        branch_id=cat("branch_id"),
        leaf_id=cat("leaf_id"),
        level=cat("level"),
        name=name,
    )


def compute_tangents(mesh: Mesh) -> np.ndarray:
    """Per-vertex tangents (N, 4) from the texture coordinates, for meshes that carry none (OBJ imports).

    Lengyel's method (E. Lengyel, "Computing Tangent Space Basis Vectors for an Arbitrary Mesh", 2001;
    thesis section 3.3.1: T and B point along increasing u and v): per triangle, the surface directions
    of increasing u and v, ``T_f = (e1 dv2 - e2 dv1) / det`` and ``B_f = (e2 du1 - e1 du2) / det`` with
    ``det = du1 dv2 - du2 dv1``, are summed at its corners (unweighted, as Lengyel: each term is the
    world length per uv unit, so triangles with the same uv-to-world scale count alike). Each vertex's
    sum is made perpendicular to its normal (Gram-Schmidt) and normalised, and ``w = sign((N x T) . B)``
    records the handedness (``B = w N x T``, :class:`Mesh`). Triangles with a degenerate uv mapping
    (``det = 0``) add nothing; a vertex left without a tangent gets any unit vector perpendicular to its
    normal, ``w = +1``.
    """
    p = mesh.positions.astype(np.float64)
    uv = mesh.uvs.astype(np.float64)
    nrm = mesh.normals.astype(np.float64)
    nrm = nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-30)
    i0, i1, i2 = mesh.indices[:, 0], mesh.indices[:, 1], mesh.indices[:, 2]
    e1, e2 = p[i1] - p[i0], p[i2] - p[i0]
    d1, d2 = uv[i1] - uv[i0], uv[i2] - uv[i0]
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    ok = np.abs(det) > 1e-20
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)[:, None]
    t_face = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) * inv
    b_face = (e2 * d1[:, 0:1] - e1 * d2[:, 0:1]) * inv
    n = mesh.vertex_count
    t_sum, b_sum = np.zeros((n, 3)), np.zeros((n, 3))
    for corner in (i0, i1, i2):
        np.add.at(t_sum, corner, t_face)
        np.add.at(b_sum, corner, b_face)
    t = t_sum - nrm * np.sum(nrm * t_sum, axis=1, keepdims=True)
    length = np.linalg.norm(t, axis=1)
    bad = length < 1e-12
    if np.any(bad):  # any perpendicular vector
        a = np.where(np.abs(nrm[bad, 0:1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
        t[bad] = np.cross(a, nrm[bad])
        length[bad] = np.linalg.norm(t[bad], axis=1)
    t /= length[:, None]
    w = np.where(np.sum(np.cross(nrm, t) * b_sum, axis=1) < 0.0, -1.0, 1.0)
    return np.hstack([t, w[:, None]]).astype(np.float32)
