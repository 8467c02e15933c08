"""Levels of detail of one tree: stochastic simplification of the foliage and pruning of the thinnest
branch levels (thesis section 7.2; Cook, Halstead, Planck & Ryu 2007).

Level ``L0`` is the full tree. A coarser level keeps a seeded random subset of the leaves and, from
some level on, drops the thinnest branch levels (twigs first):

* **Which leaves** (Cook et al. 2007, section 3.1, "stochastic pruning"): every leaf gets one seeded
  uniform rank; level ``k`` keeps the leaves whose rank is below its keep fraction ``u_k``. The kept
  sets are therefore nested (a leaf kept at ``L2`` is kept at ``L1``), which is what lets a dithered
  cross-fade between two levels look like leaves fading out rather than different leaves swapping.
* **Area** (section 3.2): the kept leaves are scaled about their petiole by ``s = sqrt(A / A_kept)``
  (``A``: the total leaf area of ``L0``, ``A_kept``: that of the kept leaves before scaling), so the
  level's total leaf area equals ``L0``'s exactly (area scales with ``s^2``). Cook et al. scale by
  ``1/sqrt(u)``, which preserves the area in expectation; the measured ratio preserves it exactly.
* **Contrast** (section 3.3): with ``u`` times as many leaves, each pixel averages ``u`` times as many
  of them, so the variance of pixel colours grows by ``1/u``; the level's per-leaf colours are pulled
  towards the mean by ``sqrt(u)``: ``c' = mean + sqrt(u) (c - mean)``. :attr:`LodLevel.contrast` is
  that factor; the leaf shaders apply it to reflectance and transmittance (``lib/lod_dither.glsl``).
  (The paper's text could not be retrieved with the search tool here; this is the variance argument
  the research notes record, with no per-pixel refinement.)
* **Hierarchy, AO and animation data**: kept vertices keep their ``branch_id``, ``leaf_id`` and
  ``level`` values (not renumbered), so every per-branch and per-leaf table of ``L0`` stays valid;
  :meth:`LodLevel.vertex_subset` restricts ``L0``'s per-vertex arrays (AO, animation weights) to the
  level. Leaves of a pruned twig keep the twig as their branch: they move with it though it is not drawn.

Everything here is NumPy on a :class:`scenes.assets.TreeAsset`; no GL.

References
----------
Cook, R. L., Halstead, J., Planck, M., Ryu, D. (2007). Stochastic Simplification of Aggregate Detail.
    ACM Transactions on Graphics 26(3) (SIGGRAPH), article 79.
Kusternig, A. (2009). Real-Time Rendering of Dynamic Vegetation. Diploma thesis, TU Wien, section 7.2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scenes.assets import TreeAsset
from scenes.errors import CanopyError
from scenes.mesh import Mesh

__all__ = ["LodSpec", "LodLevel", "DEFAULT_LODS", "simplify_tree", "lod_chain", "leaf_area", "leaf_ranks"]

_MESH_FIELDS = ("positions", "normals", "uvs", "tangents", "branch_id", "leaf_id", "level")


@dataclass(frozen=True)
class LodSpec:
    """One level: ``keep`` the fraction of leaves kept (0, 1]; ``max_branch_level``: the deepest branch
    level drawn (3 = twigs, all of them; 2 prunes the twigs; 1 keeps trunk and first-level branches)."""

    keep: float = 1.0
    max_branch_level: int = 3

    def validate(self) -> "LodSpec":
        if not 0.0 < float(self.keep) <= 1.0:
            raise CanopyError(f"LOD keep fraction {self.keep}: use a value in (0, 1]")
        if not 0 <= int(self.max_branch_level) <= 3:
            raise CanopyError(f"LOD max_branch_level {self.max_branch_level}: use 0 (trunk) to 3 (twigs)")
        return self


#: L0 (full) .. L3: half, a quarter and a tenth of the leaves; twigs pruned from L2, level-2 branches at L3
DEFAULT_LODS = (LodSpec(1.0, 3), LodSpec(0.5, 3), LodSpec(0.25, 2), LodSpec(0.1, 1))


@dataclass
class LodLevel:
    """One level of detail of a tree.

    asset: the level's geometry (instances empty). spec: its :class:`LodSpec`.
    branch_vertices, leaf_vertices: indices of ``L0``'s branch / leaf vertices the level keeps, in the
        level's vertex order (``L0`` per-vertex data ``x`` becomes ``x[branch_vertices]``).
    kept_leaves: the ``L0`` leaf ids kept. area_scale: ``s^2``, the factor on each kept leaf's area.
    contrast: ``sqrt(u)`` (u: the kept fraction of leaf area before scaling; module docstring).
    """

    asset: TreeAsset
    spec: LodSpec
    branch_vertices: np.ndarray
    leaf_vertices: np.ndarray
    kept_leaves: np.ndarray
    area_scale: float
    contrast: float

    @property
    def triangles(self) -> int:
        return int(self.asset.branches.triangle_count + self.asset.leaves.triangle_count)

    def vertex_subset(self, branch_values: np.ndarray | None, leaf_values: np.ndarray | None
                      ) -> tuple[np.ndarray | None, np.ndarray | None]:
        """``L0``'s per-vertex arrays (first axis: vertices) restricted to this level."""
        b = None if branch_values is None else np.asarray(branch_values)[self.branch_vertices]
        lv = None if leaf_values is None else np.asarray(leaf_values)[self.leaf_vertices]
        return b, lv


def _triangle_areas(positions: np.ndarray, indices: np.ndarray) -> np.ndarray:
    p = positions.astype(np.float64)
    a, b, c = p[indices[:, 0]], p[indices[:, 1]], p[indices[:, 2]]
    return 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)


def leaf_area(mesh: Mesh) -> np.ndarray:
    """Area of each leaf (m^2), indexed by ``leaf_id`` (0 .. max id): the sum of its triangles' areas."""
    if mesh.triangle_count == 0:
        return np.zeros(0)
    if mesh.leaf_id is None:
        raise CanopyError(f"mesh '{mesh.name}': no leaf ids; LOD needs a generated tree or leaf ids per vertex")
    tri_leaf = mesh.leaf_id[mesh.indices[:, 0]]
    return np.bincount(tri_leaf, weights=_triangle_areas(mesh.positions, mesh.indices), minlength=int(mesh.leaf_id.max()) + 1)


def leaf_ranks(n_leaves: int, *, seed: int) -> np.ndarray:
    """One seeded uniform number in [0, 1) per leaf: level ``k`` keeps the leaves ranked below ``u_k``."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), 0x10D])).random(int(n_leaves))


def _select(mesh: Mesh, vertex_keep: np.ndarray, name: str) -> tuple[Mesh, np.ndarray]:
    """The triangles whose three vertices are kept, over the kept vertices (attributes carried over)."""
    kept = np.flatnonzero(vertex_keep)
    new_index = np.full(mesh.vertex_count, -1, np.int64)
    new_index[kept] = np.arange(len(kept))
    tri = mesh.indices[vertex_keep[mesh.indices].all(axis=1)]
    out = {k: (getattr(mesh, k)[kept] if getattr(mesh, k) is not None else None) for k in _MESH_FIELDS}
    return Mesh(indices=new_index[tri], name=name, **out), kept


def _petioles(asset: TreeAsset, n_leaves: int) -> np.ndarray:
    """Each leaf's scaling centre: the petiole of the generator's ground truth, else the leaf's centroid."""
    truth = asset.truth
    if truth is not None and getattr(truth, "leaf_petiole", None) is not None and len(truth.leaf_petiole) == n_leaves:
        return np.asarray(truth.leaf_petiole, np.float64)
    lv = asset.leaves
    counts = np.bincount(lv.leaf_id, minlength=n_leaves).astype(np.float64)
    sums = np.stack([np.bincount(lv.leaf_id, weights=lv.positions[:, i].astype(np.float64), minlength=n_leaves)
                     for i in range(3)], axis=1)
    return sums / np.maximum(counts, 1.0)[:, None]


def simplify_tree(asset: TreeAsset, spec: LodSpec, *, seed: int = 0, ranks: np.ndarray | None = None) -> LodLevel:
    """The level ``spec`` of ``asset`` (module docstring). ``ranks``: per-leaf ranks (default
    :func:`leaf_ranks` of ``seed``); pass the same ranks to every level of a chain for nested subsets."""
    spec = spec.validate()
    branches, leaves = asset.branches, asset.leaves
    # branches: prune the levels deeper than max_branch_level
    if branches.vertex_count and branches.level is not None:
        b_keep = branches.level <= int(spec.max_branch_level)
    else:
        b_keep = np.ones(branches.vertex_count, bool)
    new_branches, b_index = _select(branches, b_keep, f"{asset.name}@lod/branches")
    # leaves: the seeded subset, scaled about the petiole to the full area
    areas = leaf_area(leaves)
    n_leaves = len(areas)
    if ranks is None:
        ranks = leaf_ranks(n_leaves, seed=seed)
    ranks = np.asarray(ranks, np.float64)
    if len(ranks) != n_leaves:
        raise CanopyError(f"tree '{asset.name}': {len(ranks)} leaf ranks for {n_leaves} leaves")
    kept_leaves = np.flatnonzero(ranks < float(spec.keep)) if spec.keep < 1.0 else np.arange(n_leaves)
    if n_leaves and len(kept_leaves) == 0:   # keep at least one leaf: the area has to go somewhere
        kept_leaves = np.array([int(np.argmin(ranks))])
    total, kept_area = float(areas.sum()), float(areas[kept_leaves].sum()) if n_leaves else 0.0
    area_scale = total / kept_area if kept_area > 0 else 1.0
    if leaves.vertex_count:
        leaf_mask = np.zeros(n_leaves, bool)
        leaf_mask[kept_leaves] = True
        new_leaves, l_index = _select(leaves, leaf_mask[leaves.leaf_id], f"{asset.name}@lod/leaves")
        if area_scale != 1.0:
            centre = _petioles(asset, n_leaves)[new_leaves.leaf_id]
            s = np.sqrt(area_scale)
            new_leaves.positions = (centre + s * (new_leaves.positions.astype(np.float64) - centre)).astype(np.float32)
    else:
        new_leaves, l_index = leaves, np.zeros(0, np.int64)
    u = kept_area / total if total > 0 else 1.0
    level_asset = TreeAsset(name=f"{asset.name}@keep{spec.keep:g}-b{spec.max_branch_level}", branches=new_branches,
                            leaves=new_leaves, truth=asset.truth, leaf_texture=asset.leaf_texture)
    return LodLevel(asset=level_asset, spec=spec, branch_vertices=b_index, leaf_vertices=l_index,
                    kept_leaves=kept_leaves, area_scale=float(area_scale), contrast=float(np.sqrt(u)))


def lod_chain(asset: TreeAsset, specs=DEFAULT_LODS, *, seed: int = 0) -> list[LodLevel]:
    """Levels ``L0..Ln`` of ``asset`` with nested leaf subsets (one set of ranks for all levels)."""
    specs = [s.validate() for s in specs]
    keeps = [s.keep for s in specs]
    if any(b > a for a, b in zip(keeps, keeps[1:])):
        raise CanopyError(f"LOD keep fractions {keeps}: each level keeps at most as many leaves as the one before")
    ranks = leaf_ranks(len(leaf_area(asset.leaves)), seed=seed)
    return [simplify_tree(asset, s, ranks=ranks) for s in specs]
