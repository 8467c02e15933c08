"""The volume leaf's closed NumPy mesh in millimetres (:mod:`reference.leaf`, "Mesh construction").

The surfaces' heights (:func:`volume_leaf_heights`: a procedural set's exact geometry, a normal map
integrated after Frankot & Chellappa 1988, or a symmetric slab) and the watertight, outward-oriented
triangle mesh built from them on a cell grid (:func:`volume_leaf_mesh`). No Mitsuba here.
"""

from __future__ import annotations

import numpy as np

from scenes.errors import CanopyError
from scenes.mesh import Mesh
from scenes.scene import LeafQuad
from scenes.textures import LeafGeometry, LeafTextureSet, leaf_geometry

__all__ = ["volume_leaf_mesh", "volume_leaf_heights", "height_from_normals", "leaf_size_mm", "front_faces",
           "DEFAULT_GRID", "DEFAULT_SIZE_MM", "MIN_THICKNESS_MM"]

DEFAULT_GRID = 256
#: (width, length) used when a texture set does not know its size (a loaded set): the default leaf
#: quad of :class:`scenes.scene.LeafQuad`, as the HL2 bake (``realtime.translucency.bake.texel_size_mm``)
DEFAULT_SIZE_MM = (1000.0 * LeafQuad().width, 1000.0 * LeafQuad().length)
#: the thinnest the volume gets at a grid corner (mm): far above the ray-offset epsilon (<= 6 um)
MIN_THICKNESS_MM = 0.02


# ----------------------------------------------------------------------------------------------------
# heights


def leaf_size_mm(textures: LeafTextureSet) -> tuple[float, float]:
    """``textures.size_mm`` or :data:`DEFAULT_SIZE_MM`."""
    size = getattr(textures, "size_mm", None)
    if size is None:
        return DEFAULT_SIZE_MM
    w, h = (float(x) for x in size)
    if not (np.isfinite(w) and np.isfinite(h) and w > 0 and h > 0):
        raise CanopyError(f"texture set '{textures.name}': size_mm = {size} must be two positive millimetre values")
    return w, h


def height_from_normals(normal: np.ndarray, texel_mm: tuple[float, float],
                        weight: np.ndarray | None = None) -> np.ndarray:
    """Height (mm, H x W) whose central-difference normals best match ``normal`` (H x W x 3, tangent
    space: x = +u = columns, y = +v = up the image) in least squares (Frankot & Chellappa 1988, solved
    in Fourier space with the central-difference operator, slopes padded flat by a quarter of the size
    so the periodic solve does not wrap round). Mean 0 over ``weight > 0`` (all texels if None)."""
    n = np.asarray(normal, dtype=np.float64)
    du, dv = float(texel_mm[0]), float(texel_mm[1])
    nz = np.maximum(n[..., 2], 1e-3)
    p = -n[..., 0] / nz  # dH/dx
    q = -n[..., 1] / nz  # dH/dy (y up = rows decreasing)
    h, w = p.shape
    ph, pw = max(h // 4, 1), max(w // 4, 1)
    p = np.pad(p, ((ph, ph), (pw, pw)))
    q = np.pad(q, ((ph, ph), (pw, pw)))
    H, W = p.shape
    Dx = 1j * np.sin(2.0 * np.pi * np.fft.fftfreq(W))[None, :] / du
    Dy = -1j * np.sin(2.0 * np.pi * np.fft.fftfreq(H))[:, None] / dv
    denom = np.abs(Dx) ** 2 + np.abs(Dy) ** 2
    num = np.conj(Dx) * np.fft.fft2(p) + np.conj(Dy) * np.fft.fft2(q)
    ok = denom > 1e-12
    height = np.real(np.fft.ifft2(np.where(ok, num / np.where(ok, denom, 1.0), 0.0)))[ph:ph + h, pw:pw + w]
    sel = np.ones_like(height, bool) if weight is None else np.asarray(weight) > 0
    return height - (height[sel].mean() if sel.any() else height.mean())


def _procedural_geometry(textures: LeafTextureSet) -> LeafGeometry | None:
    """The exact :class:`LeafGeometry` of a procedural set, or None when ``textures`` is not one."""
    origin = getattr(textures, "procedural", None)
    if origin is None or origin.resolution != textures.resolution[0] or origin.resolution != textures.resolution[1]:
        return None
    try:
        geo = leaf_geometry(seed=origin.seed, resolution=origin.resolution, species=origin.species)
    except CanopyError:
        return None
    if geo.thickness.shape != textures.thickness.shape or not np.allclose(geo.thickness, textures.thickness,
                                                                          atol=1e-5, rtol=0.0):
        return None
    return geo


def volume_leaf_heights(textures: LeafTextureSet, heights="auto") -> tuple[np.ndarray, np.ndarray, str]:
    """``(front_height, back_height, source)`` in mm (H x W, float64): the surfaces of the volume at
    texture resolution (module docstring, "Heights"); ``source`` says which rule gave them
    (``"procedural"``, ``"normal map"``, ``"symmetric"``, ``"given"``)."""
    thick = np.asarray(textures.thickness, dtype=np.float64)
    if isinstance(heights, LeafGeometry):
        f, b, source = heights.front_height, heights.back_height, "given"
    elif isinstance(heights, (tuple, list)) and len(heights) == 2:
        f, b, source = heights[0], heights[1], "given"
    elif heights == "symmetric":
        f, b, source = 0.5 * thick, 0.5 * thick, "symmetric"
    elif heights in ("auto", "normal map"):
        geo = _procedural_geometry(textures) if heights == "auto" else None
        if geo is not None:
            f, b, source = geo.front_height, geo.back_height, "procedural"
        else:
            w, length = leaf_size_mm(textures)
            rows, cols = textures.resolution
            f = height_from_normals(textures.normal, (w / cols, length / rows), weight=textures.alpha >= 0.5)
            b, source = thick - f, "normal map"
    else:
        raise CanopyError(f"volume leaf heights={heights!r} is unknown; use 'auto', 'normal map', 'symmetric', "
                          f"a LeafGeometry or a (front_height, back_height) pair in mm")
    f = np.asarray(f, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if f.shape != thick.shape or b.shape != thick.shape:
        raise CanopyError(f"volume leaf heights: shapes {f.shape} / {b.shape} differ from the thickness map's "
                          f"{thick.shape}; give H x W arrays in mm")
    if not (np.all(np.isfinite(f)) and np.all(np.isfinite(b))):
        raise CanopyError("volume leaf heights hold NaN or infinite values; give finite millimetres")
    return f, b, source


# ----------------------------------------------------------------------------------------------------
# mesh


def _grid_shape(grid) -> tuple[int, int]:
    if np.ndim(grid) == 0:
        rows = cols = int(grid)
    else:
        rows, cols = (int(x) for x in grid)
    if rows < 1 or cols < 1 or rows > 8192 or cols > 8192:
        raise CanopyError(f"volume leaf grid {grid!r} must be 1..8192 cells per side (default {DEFAULT_GRID})")
    return rows, cols


def _box_matrix(n_src: int, n_dst: int) -> np.ndarray:
    """(n_dst, n_src) area weights: destination cell i averages the source interval it covers."""
    edges_dst = np.arange(n_dst + 1) * (n_src / n_dst)
    lo = np.maximum(edges_dst[:-1, None], np.arange(n_src)[None, :])
    hi = np.minimum(edges_dst[1:, None], np.arange(n_src)[None, :] + 1.0)
    return np.clip(hi - lo, 0.0, None) / (n_src / n_dst)


def _fill_diagonals(inside: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """Fill cells until no 2 x 2 block is a bare diagonal pair (non-manifold corner)."""
    inside = inside.copy()
    while True:
        a, b = inside[:-1, :-1], inside[:-1, 1:]
        c, d = inside[1:, :-1], inside[1:, 1:]
        diag1 = a & d & ~b & ~c  # [[1, 0], [0, 1]]
        diag2 = b & c & ~a & ~d  # [[0, 1], [1, 0]]
        if not (diag1.any() or diag2.any()):
            return inside
        for i, j in np.argwhere(diag1):
            if not (inside[i, j] and inside[i + 1, j + 1] and not inside[i, j + 1] and not inside[i + 1, j]):
                continue
            if alpha[i, j + 1] >= alpha[i + 1, j]:
                inside[i, j + 1] = True
            else:
                inside[i + 1, j] = True
        for i, j in np.argwhere(diag2):
            if not (inside[i, j + 1] and inside[i + 1, j] and not inside[i, j] and not inside[i + 1, j + 1]):
                continue
            if alpha[i, j] >= alpha[i + 1, j + 1]:
                inside[i, j] = True
            else:
                inside[i + 1, j + 1] = True


def _vertex_normals(positions: np.ndarray, tris: np.ndarray) -> np.ndarray:
    p = positions.astype(np.float64)
    face = np.cross(p[tris[:, 1]] - p[tris[:, 0]], p[tris[:, 2]] - p[tris[:, 0]])  # area-weighted
    n = np.zeros_like(p)
    for k in range(3):
        np.add.at(n, tris[:, k], face)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)


def volume_leaf_mesh(textures: LeafTextureSet, *, grid=DEFAULT_GRID, heights="auto",
                     alpha_threshold: float = 0.5, name: str | None = None) -> Mesh:
    """The leaf as a closed, outward-oriented triangle mesh in millimetres (module docstring, "Mesh
    construction"). ``grid``: cells per side (int) or ``(rows, columns)``; ``heights``: see
    :func:`volume_leaf_heights`. The mesh's ``normals`` are outward shading normals."""
    rows, cols = _grid_shape(grid)
    width, length = leaf_size_mm(textures)
    alpha = np.asarray(textures.alpha, dtype=np.float64)
    H, W = alpha.shape
    front, back, _ = volume_leaf_heights(textures, heights)
    Ry, Rx = _box_matrix(H, rows), _box_matrix(W, cols)

    def box(a):
        return Ry @ a @ Rx.T

    cell_alpha = box(alpha)
    mask = (alpha >= alpha_threshold).astype(np.float64)
    wsum = box(mask)
    inside = cell_alpha >= alpha_threshold
    if not inside.any():
        raise CanopyError(f"texture set '{textures.name}': no cell of the {rows}x{cols} grid has alpha >= "
                          f"{alpha_threshold}; the leaf is empty (check the alpha mask)")
    inside = _fill_diagonals(inside, cell_alpha)
    safe = np.where(wsum > 0, wsum, 1.0)
    cf = np.where(wsum > 0, box(front * mask) / safe, box(front))
    cb = np.where(wsum > 0, box(back * mask) / safe, box(back))

    # corners: the mean over the adjacent inside cells
    ins = inside.astype(np.float64)
    pad = lambda a: np.pad(a, 1)  # noqa: E731
    cnt = np.zeros((rows + 1, cols + 1))
    sf = np.zeros_like(cnt)
    sb = np.zeros_like(cnt)
    pi, pf, pb = pad(ins), pad(cf * ins), pad(cb * ins)
    for di in (0, 1):
        for dj in (0, 1):
            sl = (slice(di, di + rows + 1), slice(dj, dj + cols + 1))
            cnt += pi[sl]
            sf += pf[sl]
            sb += pb[sl]
    used = cnt > 0
    kf = np.where(used, sf / np.maximum(cnt, 1), 0.0)
    kb = np.where(used, sb / np.maximum(cnt, 1), 0.0)
    short = np.maximum(MIN_THICKNESS_MM - (kf + kb), 0.0)
    kf += 0.5 * short
    kb += 0.5 * short

    # corner (i, j): x = -w/2 + j cw, y = +l/2 - i ch
    ii, jj = np.nonzero(used)
    vid = -np.ones((rows + 1, cols + 1), np.int64)
    vid[ii, jj] = np.arange(ii.size)
    cx = -0.5 * width + jj * (width / cols)
    cy = 0.5 * length - ii * (length / rows)
    uv = np.stack([jj / cols, 1.0 - ii / rows], axis=1)
    top = np.stack([cx, cy, kf[ii, jj]], axis=1)
    bot = np.stack([cx, cy, -kb[ii, jj]], axis=1)
    nv = ii.size

    ci, cj = np.nonzero(inside)
    a, b = vid[ci, cj], vid[ci + 1, cj]            # top-left, bottom-left
    c, d = vid[ci + 1, cj + 1], vid[ci, cj + 1]    # bottom-right, top-right
    tri_top = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    tri_bot = np.concatenate([np.stack([a, c, b], 1), np.stack([a, d, c], 1)]) + nv

    # boundary edges P -> Q, counter-clockwise round each inside cell (seen from +z)
    pin = np.pad(inside, 1)
    sides = (((0, -1), (0, 0), (1, 0)),    # left neighbour: top-left -> bottom-left
             ((1, 0), (1, 0), (1, 1)),     # bottom: bottom-left -> bottom-right
             ((0, 1), (1, 1), (0, 1)),     # right: bottom-right -> top-right
             ((-1, 0), (0, 1), (0, 0)))    # top: top-right -> top-left
    P, Q = [], []
    for (ni, nj), (pi_, pj), (qi, qj) in sides:
        out = ~pin[ci + 1 + ni, cj + 1 + nj]
        P.append(vid[ci[out] + pi_, cj[out] + pj])
        Q.append(vid[ci[out] + qi, cj[out] + qj])
    P, Q = np.concatenate(P), np.concatenate(Q)
    # wall quad: Pb, Qb, Qt, Pt with its own 4 vertices (flat normal)
    wall_pos = np.stack([bot[P], bot[Q], top[Q], top[P]], axis=1).reshape(-1, 3)
    wall_uv = np.stack([uv[P], uv[Q], uv[Q], uv[P]], axis=1).reshape(-1, 2)
    edge = top[Q, :2] - top[P, :2]
    wn = np.stack([edge[:, 1], -edge[:, 0], np.zeros(len(P))], axis=1)
    wn /= np.linalg.norm(wn, axis=1, keepdims=True)
    wall_nrm = np.repeat(wn, 4, axis=0)
    base = 2 * nv + 4 * np.arange(len(P))
    tri_wall = np.concatenate([np.stack([base, base + 1, base + 2], 1), np.stack([base, base + 2, base + 3], 1)])

    positions = np.concatenate([top, bot, wall_pos])
    n_top = _vertex_normals(np.concatenate([top, bot]), tri_top)[:nv]
    n_bot = _vertex_normals(np.concatenate([top, bot]), tri_bot)[nv:]
    normals = np.concatenate([n_top, n_bot, wall_nrm])
    uvs = np.concatenate([uv, uv, wall_uv])
    indices = np.concatenate([tri_top, tri_bot, tri_wall])
    return Mesh(positions=positions, normals=normals, uvs=uvs, indices=indices,
                name=name or f"{textures.name}/volume").validate()


def front_faces(mesh: Mesh) -> np.ndarray:
    """Boolean per triangle: a front face (geometric normal z > 0). Back faces have z < 0 and the
    vertical walls z = 0 exactly (their corners share x, y)."""
    p = mesh.positions.astype(np.float64)
    t = mesh.indices
    nz = np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]])[:, 2]
    return nz > 0
