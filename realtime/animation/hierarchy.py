"""Animation data from tree geometry alone (thesis section 5.3).

Input is what a user's OBJ gives: the branch mesh and the leaf mesh, positions, texture coordinates and
triangles only (no branch ids, levels or joints). Output is :class:`AnimationData`: per-branch data, the
hierarchy, per-vertex weights and the branch data texture the runtime (``animate.glsl``) reads.

Steps (thesis 5.3.2-5.3.7)
--------------------------
1. **Branch identification** (5.3.2): vertices closer than 1e-6 of the tree's size are welded (UV seams,
   split normals), then each connected component of the triangle graph is one branch.
2. **Per-branch data** (5.3.3): the boundary loops of a branch are found from its edges used by one
   triangle only; the widest loop is the base ring, its centre the *base point*; the loop farthest from
   it is the tip ring (without one, the farthest vertex). The principal axis ``t`` and length ``L`` are
   the vector base point -> tip point; base and tip radius are the rings' mean vertex distances from
   their centres (the thesis takes the largest vertex-pair distance at the base; the mean radius is
   exact for every polygon, also odd-sided ones); taper ``alpha = r_tip / r_base``; ``r`` is the
   direction base point -> the base ring's first vertex, made orthogonal to ``t``; ``s = t x r``.
   A closed component (no boundary) falls back to its principal component.
3. **Hierarchy** (5.3.4): branches are sorted by base radius, thickest first (the trunk, level 0). The
   parent of each branch is the branch of the vertex nearest to its base point among the vertices of
   the branches already assigned (the thicker ones; strictly thicker, by 0.1 %, because siblings
   grown from one parent ring have equal radii and would otherwise adopt each other); level = parent
   level + 1, at most 3 (4 levels): deeper branches adopt their parent's level and move rigidly with
   it (they read their nearest non-adopted ancestor's column and inherit its weights).
4. **Per-vertex weights** (5.3.5-5.3.6): a vertex's own weight is its normalised position along its
   branch, ``x = clip(((p - base) . t) / L, 0, 1)``; the weights of all coarser levels are inherited
   from the parent at the base point. ``weights="interpolate"`` (default) evaluates the parent's linear
   weight field at the base point, i.e. the bilinear/barycentric interpolation of the parent's vertex
   weights that section 5.3.6 asks for when a child starts mid-segment; ``weights="nearest"`` takes the
   nearest parent vertex's weights (the thesis's XFrog/natFX case, children starting at segment
   edges). Unused levels get weight 0.
5. **Leaves** (5.3.7): each connected component of the leaf mesh is one leaf; an affine fit of position
   against texture coordinates gives its petiole (uv (0.5, 0), the convention of
   :mod:`scenes.trees.generator`) and its size; the leaf inherits branch index and weights from a
   twig (a branch without children), evaluated at the petiole as in step 4. ``leaf_host="vertex"`` is
   the thesis's rule, the twig of the nearest twig vertex; ``"axis"`` (default) picks, among the twigs
   owning the 16 nearest twig vertices, the one whose tapered axis passes closest to the petiole (twig
   vertices sit only at its few rings, so in a dense crown another twig's ring is often nearer:
   98.0 % vs 99.0 % of tree-dense's leaves on their true twig).
6. **Noise offsets** (5.3.3, 5.5.1): a uniform random start point in the motion texture per branch
   from ``numpy.random.default_rng(seed)``; per-branch amplitude ``L / mean L of its level`` and speed
   ``(L / mean L)^-0.59`` (thesis 5.3.8 and 5.4.3 with Coder's ``f ~ L^-0.59``).

Branch data texture (thesis 5.3.9, Fig. 5.8 and Table 5.1)
----------------------------------------------------------
An RGBA float32 texture, one column per branch (``W = min(B, 4096)`` columns; branch ``b`` is column
``b % W`` of block ``b // W``; blocks of :data:`TEXTURE_ROWS` rows are stacked vertically). Like
Fig. 5.8, each column holds the data of the branch *and of all its ancestors*, one block of five rows
per hierarchy level ``k`` = 0..3, so that a vertex reads only its own branch's column:

======  =====================================  ========================================================
row     RGB                                    A
======  =====================================  ========================================================
5k + 0  base point of the level-k ancestor, m  its length L, m
5k + 1  principal axis t (unit)                c2 (Eq. 5.3)
5k + 2  deflection axis r (unit)               c4 (Eq. 5.3)
5k + 3  deflection axis s = t x r (unit)       amplitude scale L / mean L of level k
5k + 4  noise start (R, G in [0, 1)), speed    index of the level-k ancestor (float; -1 if unused)
        scale (L / mean L)^-0.59 (B)
20      level, parent index (-1: trunk),       base radius, m
        taper alpha
======  =====================================  ========================================================

Rows of unused levels (deeper than the branch) are zero, with index -1. Per vertex the runtime needs
the branch index (float) and the four weights (vec4): :attr:`AnimationData.vertex_branch` and
:attr:`AnimationData.vertex_weights` (Table 5.1's per-vertex data); per tree the motion textures and
the uniforms of :class:`realtime.animation.transform.AnimationParams`.

Caching: :func:`animation_data_key` is a content hash of the inputs and options; :meth:`AnimationData.save`
and :meth:`AnimationData.load` write and read an ``.npz`` atomically. Wiring them into an asset cache is
left to the caller.

References
----------
Kusternig, A. (2009). Real-Time Rendering of Dynamic Vegetation. Diploma thesis, TU Wien, section 5.3
    (Figs. 5.5-5.8, Table 5.1).
Habel, R., Kusternig, A., Wimmer, M. (2009). Physically Guided Animation of Trees. Computer Graphics
    Forum 28(2).
Coder, K. D. (2000). Trees and Wind Forces. University of Georgia, Warnell School of Forest Resources.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from realtime.animation.beam import ALPHA_MIN, fit
from scenes.errors import CanopyError
from scenes.mesh import Mesh
from scenes.npz import load_npz, save_npz

__all__ = ["AnimationData", "compute_animation_data", "animation_data_key", "branch_data_texture",
           "texel_coordinates", "weld", "mesh_components", "ANIMATION_DATA_VERSION", "TEXTURE_ROWS",
           "MAX_TEXTURE_WIDTH", "MAX_LEVELS", "CODER_EXPONENT"]

#: bump when the same inputs would give different data (cache keys)
ANIMATION_DATA_VERSION = 1
#: rows of one block of the branch data texture (5 per level and one info row)
TEXTURE_ROWS = 21
#: columns of the branch data texture (the thesis's GPUs allowed 8192; 4096 fits everything since)
MAX_TEXTURE_WIDTH = 4096
#: hierarchy levels (thesis 5.3.4: they fit one vec4 attribute)
MAX_LEVELS = 4
#: Coder's resonance frequency exponent, f0 = 2.55 L^-0.59 (thesis 5.4.2)
CODER_EXPONENT = -0.59

_WELD_RELATIVE = 1e-6
_THICKER = 1e-3


# --------------------------------------------------------------------------------------------------
# the result

@dataclass
class AnimationData:
    """Everything section 5.3 precomputes for one tree (metres, object space).

    Branches (``B``; ids in thickness order: the trunk is 0 and a parent's id is smaller than its
    children's):

    parent, level : (B,) int32 (parent -1 for the trunk; level 0..3).
    adopted : (B,) bool: deeper than 4 levels; moves rigidly with its parent.
    base_point, tip_point : (B, 3) float64, metres. axis, r, s : (B, 3) unit (t, r, s of Fig. 5.5).
    length : (B,) metres (base point to tip point). base_radius, tip_radius : (B,) metres.
    alpha, c2, c4 : (B,) taper and the Eq. 5.3 coefficients (tip deflection 1).
    noise_offset : (B, 2) in [0, 1): start point in the motion texture. amplitude_scale, speed_scale : (B,).
    ancestors : (B, 4) int32: the branch's ancestor of each level (itself at its level), -1 below.
    level_length, level_radius : (4,) mean length and base radius per level, metres (0 where empty).

    Branch-mesh vertices (``N``, in the mesh's order):

    vertex_branch : (N,) int32: the branch whose column the vertex reads (its own, or for adopted
        branches the nearest non-adopted ancestor). vertex_weights : (N, 4) float32.
    component : (N,) int32: the branch each vertex's connected component became.

    Leaves (``F`` leaves, ``M`` leaf-mesh vertices; empty without a leaf mesh):

    leaf_branch : (F,) int32 (the twig, as a column index). leaf_petiole : (F, 3) metres.
    leaf_width, leaf_length : (F,) metres. leaf_of_vertex : (M,) int32.
    leaf_vertex_branch : (M,) int32. leaf_vertex_weights : (M, 4) float32.
    leaf_size : (2,) mean leaf width and length, metres (the runtime's torsion pivot, 5.5.2).

    texture : (H, W, 4) float32: the branch data texture (module docstring). seed : the noise seed.
    """

    parent: np.ndarray
    level: np.ndarray
    adopted: np.ndarray
    base_point: np.ndarray
    tip_point: np.ndarray
    axis: np.ndarray
    r: np.ndarray
    s: np.ndarray
    length: np.ndarray
    base_radius: np.ndarray
    tip_radius: np.ndarray
    alpha: np.ndarray
    c2: np.ndarray
    c4: np.ndarray
    noise_offset: np.ndarray
    amplitude_scale: np.ndarray
    speed_scale: np.ndarray
    ancestors: np.ndarray
    level_length: np.ndarray
    level_radius: np.ndarray
    vertex_branch: np.ndarray
    vertex_weights: np.ndarray
    component: np.ndarray
    leaf_branch: np.ndarray
    leaf_petiole: np.ndarray
    leaf_width: np.ndarray
    leaf_length: np.ndarray
    leaf_of_vertex: np.ndarray
    leaf_vertex_branch: np.ndarray
    leaf_vertex_weights: np.ndarray
    leaf_size: np.ndarray
    texture: np.ndarray
    seed: int

    @property
    def n_branches(self) -> int:
        return int(self.parent.shape[0])

    @property
    def n_leaves(self) -> int:
        return int(self.leaf_branch.shape[0])

    def level_counts(self) -> tuple[int, ...]:
        return tuple(int(c) for c in np.bincount(self.level, minlength=MAX_LEVELS))

    def save(self, path: str | os.PathLike) -> Path:
        """Write all arrays to an ``.npz`` file (atomically: never a half-written cache entry)."""
        return save_npz(self, path, version=ANIMATION_DATA_VERSION)

    @classmethod
    def load(cls, path: str | os.PathLike) -> "AnimationData":
        """Read a file written by :meth:`save`; a missing, stale or incomplete file raises CanopyError."""
        values = load_npz(cls, path, what="animation-data file", create="compute it with compute_animation_data",
                          fix="delete it to recompute", version=ANIMATION_DATA_VERSION)
        values["seed"] = int(values["seed"])
        return cls(**values)


# --------------------------------------------------------------------------------------------------
# topology helpers

def weld(positions: np.ndarray, *, tolerance: float | None = None) -> np.ndarray:
    """Weld labels (N,) int: vertices closer than ``tolerance`` (default 1e-6 of the bounding box
    diagonal, metres) share a label (transitively). Labels are 0..K-1."""
    p = np.asarray(positions, dtype=np.float64)
    n = p.shape[0]
    if tolerance is None:
        tolerance = _WELD_RELATIVE * max(float(np.linalg.norm(np.ptp(p, axis=0))), 1e-12)
    pairs = cKDTree(p).query_pairs(r=tolerance, output_type="ndarray")
    if pairs.size == 0:
        return np.arange(n)
    graph = coo_matrix((np.ones(len(pairs), np.int8), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    return connected_components(graph, directed=False)[1]


def mesh_components(indices: np.ndarray, labels: np.ndarray) -> tuple[int, np.ndarray]:
    """Connected components of the triangle graph over welded vertex ``labels``: (count, label of
    each welded vertex)."""
    n = int(labels.max()) + 1
    tri = labels[np.asarray(indices, dtype=np.int64)]
    a = np.concatenate([tri[:, 0], tri[:, 1]])
    b = np.concatenate([tri[:, 1], tri[:, 2]])
    graph = coo_matrix((np.ones(a.shape[0], np.int8), (a, b)), shape=(n, n))
    return connected_components(graph, directed=False)


def _boundary_edges(tri: np.ndarray, n: int) -> np.ndarray:
    """Edges (E, 2) used by exactly one triangle of ``tri`` (welded ids)."""
    e = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    e = np.sort(e, axis=1)
    e = e[e[:, 0] != e[:, 1]]
    key = e[:, 0].astype(np.int64) * n + e[:, 1]
    uniq, counts = np.unique(key, return_counts=True)
    once = uniq[counts == 1]
    return np.stack([once // n, once % n], axis=1)


def _normalize(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-300)


def _any_perpendicular(t: np.ndarray) -> np.ndarray:
    helper = np.where(np.abs(t[:, :1]) < 0.9, np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]]))
    return _normalize(np.cross(t, helper))


# --------------------------------------------------------------------------------------------------
# step 2: per-branch geometry

@dataclass
class _Branches:
    count: int
    base: np.ndarray
    tip: np.ndarray
    r_hint: np.ndarray
    base_radius: np.ndarray
    tip_radius: np.ndarray


def _branch_geometry(p: np.ndarray, wl: np.ndarray, comp_w: np.ndarray, n_comp: int, tri_w: np.ndarray,
                     first_vertex: np.ndarray) -> _Branches:
    """Base/tip rings of every component (``p``: welded positions, ``comp_w``: component per welded
    vertex, ``tri_w``: triangles in welded ids, ``first_vertex``: lowest original index per welded id)."""
    nw = p.shape[0]
    edges = _boundary_edges(tri_w, nw)
    base = np.zeros((n_comp, 3))
    tip = np.zeros((n_comp, 3))
    r_hint = np.zeros((n_comp, 3))
    base_radius = np.zeros(n_comp)
    tip_radius = np.zeros(n_comp)
    have_base = np.zeros(n_comp, bool)
    have_tip = np.zeros(n_comp, bool)
    if edges.size:
        graph = coo_matrix((np.ones(len(edges), np.int8), (edges[:, 0], edges[:, 1])), shape=(nw, nw))
        _, loop_label = connected_components(graph, directed=False)
        on = np.zeros(nw, bool)
        on[edges.ravel()] = True
        verts = np.flatnonzero(on)
        loops, loop_of = np.unique(loop_label[verts], return_inverse=True)
        n_loops = loops.shape[0]
        cnt = np.bincount(loop_of, minlength=n_loops).astype(np.float64)
        centre = np.stack([np.bincount(loop_of, p[verts, i], n_loops) for i in range(3)], axis=1) / cnt[:, None]
        radius = np.bincount(loop_of, np.linalg.norm(p[verts] - centre[loop_of], axis=1), n_loops) / cnt
        loop_comp = np.zeros(n_loops, np.int64)
        loop_comp[loop_of] = comp_w[verts]
        # the first (lowest original index) vertex of each loop: the r direction
        order_in_loop = np.lexsort((first_vertex[verts], loop_of))
        first_w = np.empty(n_loops, np.int64)
        starts = np.searchsorted(loop_of[order_in_loop], np.arange(n_loops))
        first_w[:] = verts[order_in_loop[starts]]
        # base loop: widest per component
        order = np.lexsort((-radius, loop_comp))
        lc = loop_comp[order]
        head = np.r_[True, lc[1:] != lc[:-1]]
        b_loop = order[head]
        comps = lc[head]
        base[comps] = centre[b_loop]
        base_radius[comps] = radius[b_loop]
        r_hint[comps] = p[first_w[b_loop]] - centre[b_loop]
        have_base[comps] = True
        # tip loop: the other loop farthest from the base point
        dist = np.linalg.norm(centre - base[loop_comp], axis=1)
        dist[b_loop] = -1.0
        order = np.lexsort((-dist, loop_comp))
        lc = loop_comp[order]
        head = np.r_[True, lc[1:] != lc[:-1]]
        t_loop = order[head]
        ok = dist[t_loop] >= 0.0
        tip[lc[head][ok]] = centre[t_loop[ok]]
        tip_radius[lc[head][ok]] = radius[t_loop[ok]]
        have_tip[lc[head][ok]] = True
    # fallbacks: closed components (principal component) and capped tips (farthest vertex)
    need = np.flatnonzero(~have_base | ~have_tip)
    if need.size:
        by_comp = np.argsort(comp_w, kind="stable")
        bounds = np.searchsorted(comp_w[by_comp], np.arange(n_comp + 1))
        for c in need:
            idx = by_comp[bounds[c]:bounds[c + 1]]
            q = p[idx]
            if not have_base[c]:
                mean = q.mean(axis=0)
                _, _, vt = np.linalg.svd(q - mean, full_matrices=False)
                a = vt[0]
                proj = (q - mean) @ a
                span = max(float(proj.max() - proj.min()), 1e-12)
                ends = [proj <= proj.min() + 0.05 * span, proj >= proj.max() - 0.05 * span]
                rad = [float(np.mean(np.linalg.norm((q[e] - mean) - np.outer(proj[e], a), axis=1))) for e in ends]
                bi = int(np.argmax(rad))
                base[c] = q[ends[bi]].mean(axis=0)
                base_radius[c] = rad[bi]
                r_hint[c] = q[ends[bi]][0] - base[c]
            if not have_tip[c]:
                far = idx[np.argmax(np.linalg.norm(q - base[c], axis=1))]
                tip[c] = p[far]
                axis = _normalize((tip[c] - base[c])[None])[0]
                proj = (q - base[c]) @ axis
                near_tip = proj >= 0.9 * proj.max()
                perp = (q[near_tip] - base[c]) - np.outer(proj[near_tip], axis)
                tip_radius[c] = float(np.mean(np.linalg.norm(perp, axis=1)))
    return _Branches(n_comp, base, tip, r_hint, base_radius, tip_radius)


# --------------------------------------------------------------------------------------------------
# step 3: hierarchy

def _assign_parents(p: np.ndarray, owner: np.ndarray, base: np.ndarray, radius: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Parent of each branch (ids are thickness ranks) and the vertex that decided it: the branch of
    the nearest vertex of a thicker branch to the base point (thesis 5.3.4). ``owner``: branch of each
    welded vertex; ``radius``: base radii (non-increasing in id).

    "Thicker" is strict (base radius larger by more than 0.1 %, above the estimate's float32 noise):
    siblings starting from the same parent ring have equal radii, and one's base ring is often closer
    to the other's base point than the parent's vertices are. A branch without a strictly thicker one
    falls back to all branches of smaller id.
    """
    n = base.shape[0]
    parent = np.full(n, -1, np.int64)
    nearest = np.full(n, -1, np.int64)
    tree = cKDTree(p)
    owner_radius = radius[owner]
    limit = radius * (1.0 + _THICKER)
    strict = np.ones(n, bool)
    strict[0] = False
    strict[1:] = radius[0] > limit[1:]
    todo = np.arange(1, n)
    k = 32
    while todo.size and k <= 1024:
        kk = min(k, p.shape[0])
        _, idx = tree.query(base[todo], k=kk)
        idx = idx.reshape(len(todo), kk)
        valid = np.where(strict[todo][:, None], owner_radius[idx] > limit[todo][:, None], owner[idx] < todo[:, None])
        found = valid.any(axis=1)
        first = np.argmax(valid, axis=1)
        nearest[todo[found]] = idx[found, first[found]]
        todo = todo[~found]
        k *= 4
    for b in todo:  # brute force for the few left
        cand = np.flatnonzero(owner_radius > limit[b]) if strict[b] else np.flatnonzero(owner < b)
        nearest[b] = cand[np.argmin(np.linalg.norm(p[cand] - base[b], axis=1))]
    parent[1:] = owner[nearest[1:]]
    return parent, nearest


# --------------------------------------------------------------------------------------------------

def compute_animation_data(branches: Mesh, leaves: Mesh | None = None, *, seed: int = 0,
                           weights: str = "interpolate", leaf_host: str = "axis") -> AnimationData:
    """Animation data of a tree from its branch mesh (and leaf mesh) geometry alone (thesis 5.3).

    Only ``positions``, ``indices`` and (for leaves) ``uvs`` are read; ``branch_id``/``level``
    attributes are ignored. ``seed`` drives the per-branch noise offsets; ``weights`` is
    ``"interpolate"`` or ``"nearest"`` (module docstring, step 4). Deterministic.
    """
    if weights not in ("interpolate", "nearest"):
        raise CanopyError(f"unknown weights mode '{weights}'; use 'interpolate' or 'nearest'")
    if leaf_host not in ("axis", "vertex"):
        raise CanopyError(f"unknown leaf_host mode '{leaf_host}'; use 'axis' or 'vertex'")
    pos = np.asarray(branches.positions, dtype=np.float64)
    if pos.shape[0] == 0 or branches.indices.shape[0] == 0:
        raise CanopyError(f"mesh '{branches.name}': no branch geometry to animate")
    weld_label = weld(pos)
    n_welded = int(weld_label.max()) + 1
    first_vertex = np.full(n_welded, pos.shape[0], np.int64)
    np.minimum.at(first_vertex, weld_label, np.arange(pos.shape[0]))
    welded_pos = pos[first_vertex]
    welded_tris = weld_label[np.asarray(branches.indices, dtype=np.int64)]
    n_comp, welded_component = mesh_components(branches.indices, weld_label)
    used = np.zeros(n_welded, bool)
    used[welded_tris.ravel()] = True
    if not used.all():  # vertices in no triangle join the nearest used vertex's component
        near = cKDTree(welded_pos[used]).query(welded_pos[~used])[1]
        welded_component[~used] = welded_component[np.flatnonzero(used)[near]]
        n_comp, welded_component = int(np.unique(welded_component).shape[0]), np.unique(welded_component, return_inverse=True)[1]
    geo = _branch_geometry(welded_pos, weld_label, welded_component, n_comp, welded_tris, first_vertex)

    # thickness order: new id = rank (thickest first; ties by component)
    order = np.lexsort((np.arange(n_comp), -geo.base_radius))
    rank = np.empty(n_comp, np.int64)
    rank[order] = np.arange(n_comp)
    base, tip = geo.base[order], geo.tip[order]
    base_radius, tip_radius = geo.base_radius[order], geo.tip_radius[order]
    owner = rank[welded_component]
    nb = n_comp

    axis_vec = tip - base
    length = np.linalg.norm(axis_vec, axis=1)
    if np.any(length <= 0.0):
        raise CanopyError(f"mesh '{branches.name}': {int(np.sum(length <= 0))} branch(es) of zero length; "
                          f"remove degenerate geometry")
    t = axis_vec / length[:, None]
    r = geo.r_hint[order]
    r = r - np.sum(r * t, axis=1, keepdims=True) * t
    bad = np.linalg.norm(r, axis=1) < 1e-9 * np.maximum(length, 1e-12)
    r[bad] = _any_perpendicular(t[bad])
    r = _normalize(r)
    s = np.cross(t, r)
    alpha = np.clip(tip_radius / np.maximum(base_radius, 1e-300), ALPHA_MIN, 1.0)
    c2, c4 = fit(alpha)

    parent, nearest = _assign_parents(welded_pos, owner, base, base_radius)
    level = np.zeros(nb, np.int64)
    adopted = np.zeros(nb, bool)
    for b in range(1, nb):                       # parents come first (thickness order)
        parent_level = level[parent[b]]
        adopted[b] = adopted[parent[b]] or parent_level + 1 >= MAX_LEVELS
        level[b] = parent_level if adopted[b] else parent_level + 1
    column = np.arange(nb)                       # the column a branch's vertices read
    for b in range(1, nb):
        if adopted[b]:
            column[b] = column[parent[b]]
    ancestors = np.full((nb, MAX_LEVELS), -1, np.int64)
    for b in range(nb):
        if b:
            ancestors[b] = ancestors[parent[b]]
        if not adopted[b]:
            ancestors[b, level[b]] = b

    def own_x(points: np.ndarray, br: np.ndarray) -> np.ndarray:
        return np.clip(np.sum((points - base[br]) * t[br], axis=1) / length[br], 0.0, 1.0)

    # inherited weights at each branch's base point (thesis 5.3.6)
    inherit = np.zeros((nb, MAX_LEVELS))
    x_at_base = np.zeros(nb)
    if nb > 1:
        pb = parent[1:]
        x_at_base[1:] = (own_x(base[1:], pb) if weights == "interpolate" else own_x(welded_pos[nearest[1:]], pb))
    for b in range(1, nb):
        pb = parent[b]
        inherit[b] = inherit[pb]
        if not adopted[pb]:
            inherit[b, level[pb]] = x_at_base[b]

    # per-vertex weights
    vertex_owner = owner[weld_label]
    vertex_weights = inherit[vertex_owner].copy()
    x = own_x(pos, vertex_owner)
    own = ~adopted[vertex_owner]
    vertex_weights[own, level[vertex_owner[own]]] = x[own]

    # per-level statistics, per-branch scales and noise offsets
    level_length = np.zeros(MAX_LEVELS)
    level_radius = np.zeros(MAX_LEVELS)
    for k in range(MAX_LEVELS):
        m = (level == k) & ~adopted
        if m.any():
            level_length[k] = float(length[m].mean())
            level_radius[k] = float(base_radius[m].mean())
    mean_l = np.where(level_length[level] > 0, level_length[level], length)
    amplitude_scale = length / mean_l
    speed_scale = amplitude_scale ** CODER_EXPONENT
    noise_offset = np.random.default_rng(seed).random((nb, 2))

    leaf = _leaf_data(leaves, welded_pos, welded_branch=owner, parent=parent, base=base, t=t, length=length,
                      base_radius=base_radius, tip_radius=tip_radius, level=level, adopted=adopted,
                      inherit=inherit, column=column, weights=weights, leaf_host=leaf_host, welded_x=own_x)

    data = AnimationData(
        parent=parent.astype(np.int32), level=level.astype(np.int32), adopted=adopted, base_point=base,
        tip_point=tip, axis=t, r=r, s=s, length=length, base_radius=base_radius, tip_radius=tip_radius,
        alpha=alpha, c2=c2, c4=c4, noise_offset=noise_offset, amplitude_scale=amplitude_scale,
        speed_scale=speed_scale, ancestors=ancestors.astype(np.int32), level_length=level_length,
        level_radius=level_radius, vertex_branch=column[vertex_owner].astype(np.int32),
        vertex_weights=vertex_weights.astype(np.float32), component=vertex_owner.astype(np.int32),
        texture=np.zeros((1, 1, 4), np.float32),
        seed=int(seed), **leaf)
    data.texture = branch_data_texture(data)
    return data


def _leaf_data(leaves: Mesh | None, welded_pos, *, welded_branch, parent, base, t, length, base_radius, tip_radius, level, adopted,
               inherit, column, weights, leaf_host, welded_x) -> dict:
    empty = dict(leaf_branch=np.zeros(0, np.int32), leaf_petiole=np.zeros((0, 3)), leaf_width=np.zeros(0),
                 leaf_length=np.zeros(0), leaf_of_vertex=np.zeros(0, np.int32),
                 leaf_vertex_branch=np.zeros(0, np.int32), leaf_vertex_weights=np.zeros((0, 4), np.float32),
                 leaf_size=np.zeros(2))
    if leaves is None or leaves.vertex_count == 0:
        return empty
    leaf_pos = np.asarray(leaves.positions, dtype=np.float64)
    uv = np.asarray(leaves.uvs, dtype=np.float64)
    leaf_weld_label = weld(leaf_pos)
    n_leaf, leaf_welded_component = mesh_components(leaves.indices, leaf_weld_label)
    # triangles' vertices only: stray vertices join their weld partner's component anyway
    leaf_id = leaf_welded_component[leaf_weld_label]
    # affine fit p = p0 + u a + v b per leaf (normal equations summed per leaf)
    basis = np.stack([np.ones(leaf_pos.shape[0]), uv[:, 0], uv[:, 1]], axis=1)
    ata = np.zeros((n_leaf, 3, 3))
    atb = np.zeros((n_leaf, 3, 3))
    for i in range(3):
        for j in range(3):
            ata[:, i, j] = np.bincount(leaf_id, basis[:, i] * basis[:, j], n_leaf)
            atb[:, i, j] = np.bincount(leaf_id, basis[:, i] * leaf_pos[:, j], n_leaf)
    det = np.linalg.det(ata)
    ok = np.abs(det) > 1e-12 * np.maximum(np.abs(ata[:, 0, 0]), 1.0) ** 3
    coef = np.zeros((n_leaf, 3, 3))
    if ok.any():
        coef[ok] = np.linalg.solve(ata[ok], atb[ok])
    count = np.maximum(np.bincount(leaf_id, minlength=n_leaf), 1)
    centroid = np.stack([np.bincount(leaf_id, leaf_pos[:, j], n_leaf) for j in range(3)], axis=1) / count[:, None]
    petiole = np.where(ok[:, None], coef[:, 0] + 0.5 * coef[:, 1], centroid)
    width = np.where(ok, np.linalg.norm(coef[:, 1], axis=1), 0.0)
    leaf_len = np.where(ok, np.linalg.norm(coef[:, 2], axis=1), 0.0)

    # hosts: vertices of twigs (branches without children); all branches if none
    has_child = np.zeros(base.shape[0], bool)
    has_child[parent[parent >= 0]] = True
    host_ok = ~has_child[welded_branch]
    if not host_ok.any():
        host_ok[:] = True
    host_idx = np.flatnonzero(host_ok)
    host_tree = cKDTree(welded_pos[host_idx])
    near = host_idx[host_tree.query(petiole)[1]]
    host = welded_branch[near]
    if leaf_host == "axis" and host_idx.size:
        # among the twigs owning the 16 nearest twig vertices, the one whose tapered axis (a cone from
        # base point to tip point) is closest to the petiole
        kk = min(16, host_idx.size)
        cand = welded_branch[host_idx[host_tree.query(petiole, k=kk)[1].reshape(-1, kk)]]
        rel = petiole[:, None, :] - base[cand]
        xc = np.clip(np.sum(rel * t[cand], axis=2) / length[cand], 0.0, 1.0)
        foot = base[cand] + (xc * length[cand])[..., None] * t[cand]
        rad = base_radius[cand] * (1.0 - xc) + tip_radius[cand] * xc
        gap = np.linalg.norm(petiole[:, None, :] - foot, axis=2) - rad
        host = cand[np.arange(cand.shape[0]), np.argmin(gap, axis=1)]
    leaf_weights = inherit[host].copy()
    xs = welded_x(petiole if weights == "interpolate" else welded_pos[near], host)
    own = ~adopted[host]
    leaf_weights[own, level[host[own]]] = xs[own]
    size = np.array([float(width[ok].mean()) if ok.any() else 0.0, float(leaf_len[ok].mean()) if ok.any() else 0.0])
    return dict(leaf_branch=column[host].astype(np.int32), leaf_petiole=petiole, leaf_width=width,
                leaf_length=leaf_len, leaf_of_vertex=leaf_id.astype(np.int32),
                leaf_vertex_branch=column[host][leaf_id].astype(np.int32),
                leaf_vertex_weights=leaf_weights[leaf_id].astype(np.float32), leaf_size=size)


# --------------------------------------------------------------------------------------------------
# the branch data texture

def texel_coordinates(branch, row, width: int) -> tuple[np.ndarray, np.ndarray]:
    """(column, texel row) of ``row`` (0..20) of ``branch`` in a texture ``width`` columns wide."""
    branch = np.asarray(branch, dtype=np.int64)
    return branch % width, (branch // width) * TEXTURE_ROWS + row


def branch_data_texture(data: AnimationData) -> np.ndarray:
    """The (H, W, 4) float32 branch data texture of the module docstring (thesis Fig. 5.8)."""
    nb = data.n_branches
    width = min(nb, MAX_TEXTURE_WIDTH)
    blocks = -(-nb // width)
    tex = np.zeros((blocks * TEXTURE_ROWS, width, 4), np.float32)
    ids = np.arange(nb)
    col, blk = ids % width, (ids // width) * TEXTURE_ROWS
    for k in range(MAX_LEVELS):
        a = data.ancestors[:, k].astype(np.int64)
        used = a >= 0
        au = a[used]
        c, b0 = col[used], blk[used] + 5 * k
        tex[b0 + 0, c, :3] = data.base_point[au]
        tex[b0 + 0, c, 3] = data.length[au]
        tex[b0 + 1, c, :3] = data.axis[au]
        tex[b0 + 1, c, 3] = data.c2[au]
        tex[b0 + 2, c, :3] = data.r[au]
        tex[b0 + 2, c, 3] = data.c4[au]
        tex[b0 + 3, c, :3] = data.s[au]
        tex[b0 + 3, c, 3] = data.amplitude_scale[au]
        tex[b0 + 4, c, :2] = data.noise_offset[au]
        tex[b0 + 4, c, 2] = data.speed_scale[au]
        tex[blk + 5 * k + 4, col, 3] = a
    tex[blk + 20, col, 0] = data.level
    tex[blk + 20, col, 1] = data.parent
    tex[blk + 20, col, 2] = data.alpha
    tex[blk + 20, col, 3] = data.base_radius
    return tex


def animation_data_key(branches: Mesh, leaves: Mesh | None = None, *, seed: int = 0,
                       weights: str = "interpolate") -> str:
    """A cache key (hex SHA-256) of everything :func:`compute_animation_data` reads and its options."""
    h = hashlib.sha256()
    h.update(f"canopy-animation-data v{ANIMATION_DATA_VERSION} seed={int(seed)} weights={weights}".encode())
    for mesh in (branches, leaves):
        if mesh is None:
            h.update(b"none")
            continue
        for arr in (mesh.positions, mesh.indices, mesh.uvs):
            a = np.ascontiguousarray(arr)
            h.update(str(a.shape).encode() + a.dtype.str.encode())
            h.update(a.tobytes())
    return h.hexdigest()
