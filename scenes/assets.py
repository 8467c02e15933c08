"""The geometry a scene draws: its trees (cached, instanced) and its loose leaf quads.

:func:`load_tree` turns a :class:`scenes.scene.TreeInstance` reference into a :class:`TreeAsset`:
a bundled tree name or a tree definition ``.toml`` is generated (through the asset cache, keyed by
the generator version and every parameter including the seed), an ``.obj`` file is imported
(:func:`scenes.obj.read_obj`). :func:`scene_assets` groups a scene's instances by tree, so renderers
upload each tree once and draw it once per instance (thesis section 6.4.1).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from scenes.cache import cache_key, cached_arrays
from scenes.errors import CanopyError
from scenes.mesh import Mesh
from scenes.scene import Scene, TreeInstance, leaf_quads_mesh

__all__ = ["TreeAsset", "load_tree", "scene_assets", "scene_info", "subtree"]

_MESH_FIELDS = ("positions", "normals", "uvs", "indices", "tangents", "branch_id", "leaf_id", "level")


@dataclass
class TreeAsset:
    """One tree's geometry (object space, metres) and, for generated trees, the ground truth."""

    name: str
    branches: Mesh
    leaves: Mesh
    truth: object | None = None  # scenes.trees.TreeGroundTruth for generated trees
    leaf_texture: str = "broadleaf"
    instances: list[np.ndarray] = field(default_factory=list)  # 4x4 object-to-world matrices

    def counts(self) -> dict:
        b, lv = self.branches, self.leaves
        out = {"triangles": b.triangle_count + lv.triangle_count, "vertices": b.vertex_count + lv.vertex_count}
        if self.truth is not None:
            out.update(leaves=self.truth.n_leaves, branches=self.truth.n_branches,
                       branches_per_level=list(self.truth.level_counts()))
        else:
            n_branches = int(b.branch_id.max()) + 1 if b.branch_id is not None and b.vertex_count else 0
            n_leaves = int(lv.leaf_id.max()) + 1 if lv.leaf_id is not None and lv.vertex_count else 0
            per_level = None
            if b.level is not None and b.branch_id is not None and b.vertex_count and b.level.min() >= 0:
                ids, first = np.unique(b.branch_id, return_index=True)
                per_level = np.bincount(b.level[first], minlength=4)[:4].tolist()
            out.update(leaves=n_leaves, branches=n_branches, branches_per_level=per_level)
        return out

    def bbox(self) -> tuple[np.ndarray, np.ndarray]:
        """Object-space bounds (min, max), metres; computed once."""
        if getattr(self, "_bbox", None) is None:
            p = np.vstack([self.branches.positions, self.leaves.positions]).astype(np.float64)
            self._bbox = (p.min(axis=0), p.max(axis=0))
        return self._bbox

    def instance_corners(self) -> np.ndarray:
        """World-space corners of every instance's bounding box, (instances, 8, 3)."""
        lo, hi = self.bbox()
        corners = np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        return np.einsum("nij,kj->nki", np.stack(self.instances), corners)[..., :3]


def _mesh_arrays(prefix: str, mesh: Mesh) -> dict[str, np.ndarray]:
    return {f"{prefix}.{k}": getattr(mesh, k) for k in _MESH_FIELDS if getattr(mesh, k) is not None}


def _mesh_from(prefix: str, arrays: dict, name: str) -> Mesh:
    kw = {k: arrays.get(f"{prefix}.{k}") for k in _MESH_FIELDS}
    return Mesh(name=name, **kw)


def _generated(name_or_path: str) -> TreeAsset:
    from scenes.trees import GENERATOR_VERSION, TreeGroundTruth, build_tree, tree_params, tree_params_to_dict

    params = tree_params(name_or_path)
    key = cache_key("tree", GENERATOR_VERSION, tree_params_to_dict(params))

    def build() -> dict:
        tree = build_tree(params)
        arrays = _mesh_arrays("branches", tree.branches) | _mesh_arrays("leaves", tree.leaves)
        arrays |= {f"truth.{f.name}": getattr(tree.truth, f.name) for f in fields(TreeGroundTruth)}
        return arrays

    arrays, _ = cached_arrays("trees", f"{params.name}-{key}", build, version=GENERATOR_VERSION)
    truth = TreeGroundTruth(**{f.name: arrays[f"truth.{f.name}"] for f in fields(TreeGroundTruth)})
    return TreeAsset(name=params.name, branches=_mesh_from("branches", arrays, f"{params.name}/branches"),
                     leaves=_mesh_from("leaves", arrays, f"{params.name}/leaves"), truth=truth,
                     leaf_texture=params.leaves.texture)


def subtree(asset: TreeAsset, root: int) -> TreeAsset:
    """Only branch ``root``, its descendants and their leaves (ids renumbered from 0)."""
    truth = asset.truth
    if truth is None:
        raise CanopyError(f"tree '{asset.name}': subtree needs a generated tree (OBJ imports have no hierarchy)")
    if not 0 <= root < truth.n_branches:
        raise CanopyError(f"tree '{asset.name}': subtree {root} out of range (0..{truth.n_branches - 1})")
    keep = np.zeros(truth.n_branches, bool)
    keep[root] = True
    for b in range(root + 1, truth.n_branches):  # parents have smaller ids than their children
        keep[b] = keep[truth.parent_id[b]] if truth.parent_id[b] >= 0 else False

    def select(mesh: Mesh, vertex_keep: np.ndarray, ids_attr: str, name: str) -> Mesh:
        new_index = np.cumsum(vertex_keep) - 1
        tri = mesh.indices[vertex_keep[mesh.indices].all(axis=1)]
        out = {k: (getattr(mesh, k)[vertex_keep] if getattr(mesh, k) is not None else None)
               for k in _MESH_FIELDS if k != "indices"}
        ids = out[ids_attr]
        if ids is not None:
            _, out[ids_attr] = np.unique(ids, return_inverse=True)
        return Mesh(indices=new_index[tri], name=name, **out)

    branches = select(asset.branches, keep[asset.branches.branch_id], "branch_id", f"{asset.name}#{root}/branches")
    leaves = select(asset.leaves, keep[asset.leaves.branch_id], "leaf_id", f"{asset.name}#{root}/leaves")
    return TreeAsset(name=f"{asset.name}#{root}", branches=branches, leaves=leaves, truth=None,
                     leaf_texture=asset.leaf_texture)


def load_tree(ref: TreeInstance | str, base_dir: str | Path = ".") -> TreeAsset:
    """The geometry of one tree reference (no instances attached)."""
    inst = ref if isinstance(ref, TreeInstance) else TreeInstance(tree=ref)
    name = inst.tree
    path = Path(name) if Path(name).is_absolute() else Path(base_dir) / name
    if name.lower().endswith(".obj"):
        from scenes.obj import read_obj

        branches, leaves = read_obj(path)
        asset = TreeAsset(name=path.stem, branches=branches, leaves=leaves)
    elif name.lower().endswith(".toml"):
        asset = _generated(str(path))
    else:
        asset = _generated(name)
    if inst.subtree >= 0:
        asset = subtree(asset, inst.subtree)
    return asset


def scene_assets(scene: Scene) -> list[TreeAsset]:
    """The scene's trees, one asset per distinct (tree, subtree) with its instance matrices; loose
    ``[[leaves]]`` come back as one extra asset without branches."""
    groups: dict[tuple[str, int], TreeAsset] = {}
    for inst in scene.trees:
        key = (inst.tree, inst.subtree)
        if key not in groups:
            groups[key] = load_tree(inst, scene.base_dir)
        groups[key].instances.append(inst.matrix())
    assets = list(groups.values())
    if scene.leaves:
        empty = Mesh(positions=np.zeros((0, 3)), normals=np.zeros((0, 3)), uvs=np.zeros((0, 2)),
                     indices=np.zeros((0, 3)), name="no-branches")
        assets.append(TreeAsset(name="leaves", branches=empty, leaves=leaf_quads_mesh(scene.leaves),
                                leaf_texture=scene.leaf_textures.species, instances=[np.eye(4)]))
    return assets


def scene_info(scene: Scene) -> dict:
    """Counts and bounds: ``triangles``, ``vertices``, ``leaves``, ``branches``, ``branches_per_level``
    (a list of 4), ``levels``, ``bbox`` (world-space min and max of the trees, metres), ``instances``,
    per tree; ``ground`` (:func:`scenes.ground.ground_info` plus its bbox; False without one; its
    triangles are not in ``triangles``) and, for forests, ``forest`` (the spec and the side in metres)."""
    assets = scene_assets(scene)
    totals = {"triangles": 0, "vertices": 0, "leaves": 0, "branches": 0}
    per_level = np.zeros(4, dtype=np.int64)
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    trees = []
    for a in assets:
        c = a.counts()
        n = len(a.instances)
        for k in totals:
            totals[k] += c[k] * n
        if c["branches_per_level"] is not None:
            per_level += np.asarray(c["branches_per_level"]) * n
        w = a.instance_corners().reshape(-1, 3)
        lo, hi = np.minimum(lo, w.min(axis=0)), np.maximum(hi, w.max(axis=0))
        trees.append({"name": a.name, "instances": n, **c})
    levels = int(np.count_nonzero(per_level))
    from scenes.ground import ground_info

    ground = ground_info(scene.ground)
    if scene.ground is not None:
        g = scene.ground_mesh().positions
        ground["bbox"] = [g.min(axis=0).tolist(), g.max(axis=0).tolist()]
    out = {"scene": scene.name, **totals, "branches_per_level": per_level.tolist(), "levels": levels,
           "bbox": [lo.tolist(), hi.tolist()], "instances": sum(len(a.instances) for a in assets), "trees": trees,
           "ground": ground}
    if scene.forest is not None:
        from dataclasses import asdict

        out["forest"] = {**asdict(scene.forest), "side_m": scene.forest.side}
    return out
