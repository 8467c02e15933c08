"""Procedural texture toolkit shared by the leaf (:mod:`scenes.textures`) and bark (:mod:`scenes.bark`) generators.

Small pure functions over NumPy arrays: band-limited Gaussian noise, the distance to Voronoi cell
borders (Worley 1996, "A cellular texture basis function"), the GLSL ``smoothstep``, the exact
geometric normals of a height field (Kusternig 2009, section 3.2.2 derives leaf normals from scanned
surfaces the same way) and the finite-value check every texture loader runs.
"""

from __future__ import annotations

import numpy as np

from scenes.errors import CanopyError

__all__ = ["smoothstep", "noise", "voronoi_edges", "normals_from_height", "check_finite"]


def smoothstep(e0, e1, x):
    """Hermite step from 0 at ``e0`` to 1 at ``e1`` (GLSL ``smoothstep``), elementwise."""
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def noise(rng: np.random.Generator, shape: tuple[int, int], sigma_rows: float, sigma_cols: float) -> np.ndarray:
    """Periodic Gaussian-filtered white noise (zero mean, unit std) with the given std in texels."""
    white = rng.standard_normal(shape)
    spec = np.fft.rfft2(white)
    fy = np.fft.fftfreq(shape[0])[:, None]
    fx = np.fft.rfftfreq(shape[1])[None, :]
    spec *= np.exp(-2.0 * np.pi ** 2 * ((fy * sigma_rows) ** 2 + (fx * sigma_cols) ** 2))
    spec[0, 0] = 0.0
    out = np.fft.irfft2(spec, s=shape)
    return (out / (out.std() + 1e-12)).astype(np.float32)


def voronoi_edges(px: np.ndarray, py: np.ndarray, cell: tuple[float, float], rng: np.random.Generator, *,
                  count: tuple[int, int] | None = None, bounds: tuple[float, float, float, float] | None = None,
                  metric: tuple[float, float] = (1.0, 1.0), jitter: float = 0.85) -> tuple[np.ndarray, np.ndarray]:
    """Distance to the nearest Voronoi cell border, and the cell id, of jittered grid points.

    ``px``, ``py``: sample positions (any matching shapes, e.g. mm); ``cell``: grid cell size (x, y) in
    those units. Cells are the Voronoi cells of the metric ``|(dx * metric[0], dy * metric[1])|``:
    with ``cell[0] * metric[0] == cell[1] * metric[1]`` they are isotropic in the scaled space and
    stretched by the inverse metric in the units of ``px``, ``py`` (e.g. tall bark plates). The returned
    distance is measured in the units of ``px``, ``py`` to the bisector with the second-nearest point.
    Either ``count`` = (nx, ny): the pattern is periodic over nx x ny cells from the origin (tileable),
    or ``bounds`` = (x0, y0, x1, y1): the region holding feature points. Feature points are drawn from
    ``rng`` per cell, so the pattern does not depend on how finely it is sampled.
    """
    gx = (np.asarray(px) / cell[0]).astype(np.float32)
    gy = (np.asarray(py) / cell[1]).astype(np.float32)
    fx0, fy0 = np.floor(gx), np.floor(gy)
    ix, iy = fx0.astype(np.int32), fy0.astype(np.int32)
    rx, ry = gx - fx0, gy - fy0  # position inside the cell, [0, 1)
    if count is None:
        x0, y0 = int(np.floor(bounds[0] / cell[0])) - 1, int(np.floor(bounds[1] / cell[1])) - 1
        nx = int(np.ceil(bounds[2] / cell[0])) - x0 + 2
        ny = int(np.ceil(bounds[3] / cell[1])) - y0 + 2
    else:
        x0 = y0 = 0
        nx, ny = count
    jit = (0.5 + jitter * (rng.random((2, ny * nx)) - 0.5)).astype(np.float32)
    sx, sy = np.float32(cell[0] * metric[0]), np.float32(cell[1] * metric[1])  # cell size, metric units
    f1 = np.full(gx.shape, np.inf, np.float32)
    f2 = np.full(gx.shape, np.inf, np.float32)
    ax, ay, bx, by = (np.zeros(gx.shape, np.float32) for _ in range(4))
    ident = np.zeros(gx.shape, np.int32)
    for oy in (-1, 0, 1):
        for ox in (-1, 0, 1):
            if count is not None:
                flat = ((iy + oy) % ny) * nx + (ix + ox) % nx
            else:
                flat = np.clip(iy + (oy - y0), 0, ny - 1) * nx + np.clip(ix + (ox - x0), 0, nx - 1)
            fx = (np.take(jit[0], flat) + np.float32(ox) - rx) * sx  # feature - sample, metric units
            fy = (np.take(jit[1], flat) + np.float32(oy) - ry) * sy
            d2 = fx * fx + fy * fy
            first = d2 < f1
            second = ~first & (d2 < f2)
            bx = np.where(first, ax, np.where(second, fx, bx))
            by = np.where(first, ay, np.where(second, fy, by))
            f2 = np.where(first, f1, np.where(second, d2, f2))
            ax = np.where(first, fx, ax)
            ay = np.where(first, fy, ay)
            f1 = np.where(first, d2, f1)
            ident = np.where(first, flat, ident)
    ex, ey = bx - ax, by - ay
    sep = np.sqrt(ex * ex + ey * ey) + np.float32(1e-12)
    dist = (f2 - f1) / (2.0 * sep)  # to the bisector, metric units
    scale = np.sqrt((ex / sep * metric[0]) ** 2 + (ey / sep * metric[1]) ** 2)
    return dist / np.maximum(scale, 1e-12), ident


def normals_from_height(height_mm: np.ndarray, du_mm: float, dv_mm: float, *, wrap: bool = False) -> np.ndarray:
    """Unit tangent-space normals (x along +u, y along +v = up the image, z out) of a height field in mm.

    Central differences over the texel pitch ``du_mm`` (columns) and ``dv_mm`` (rows); ``wrap`` treats
    the image as periodic (tileable textures), else the border uses one-sided differences.
    """
    hgt = np.asarray(height_mm, dtype=np.float64)
    if wrap:
        dh_dx = (np.roll(hgt, -1, axis=1) - np.roll(hgt, 1, axis=1)) / (2.0 * du_mm)
        dh_dy = (np.roll(hgt, 1, axis=0) - np.roll(hgt, -1, axis=0)) / (2.0 * dv_mm)
    else:
        dh_dx = np.gradient(hgt, axis=1) / du_mm
        dh_dy = -np.gradient(hgt, axis=0) / dv_mm  # row index grows downward, v upward
    n = np.stack([-dh_dx, -dh_dy, np.ones_like(hgt)], axis=-1)
    n /= np.sqrt(np.einsum("...i,...i->...", n, n))[..., None]
    return n.astype(np.float32)


def check_finite(value: np.ndarray, what: str) -> None:
    """Raise :class:`CanopyError` naming ``what`` if ``value`` holds a NaN or an infinity."""
    finite = np.isfinite(value)
    if not np.all(finite):
        bad = np.argwhere(~finite)[0]
        raise CanopyError(f"{what} holds {int((~finite).sum())} NaN or infinite value(s) (first at row {bad[0]}, "
                          f"column {bad[1] if len(bad) > 1 else 0}); re-export the texture")
