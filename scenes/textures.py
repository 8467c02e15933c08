"""Leaf texture sets: procedural and deterministic from a seed, or loaded from files.

A set holds what the thesis acquires per leaf (Kusternig 2009, section 3.2, Fig. 3.3/3.4): for each
side of the leaf (front = adaxial, the side the quad's normal points to; back = abaxial) an albedo
map with alpha, a tangent-space normal map and a translucency colour map, plus one thickness map
shared by both sides.

Maps (attributes of :class:`LeafTextureSet`)
--------------------------------------------
* ``albedo`` / ``back_albedo``: H x W x 4, linear diffuse reflectance RGB in [0, 1] plus the alpha
  mask (1 = leaf). The alpha channel is the leaf's silhouette and is the same on both sides.
* ``normal`` / ``back_normal``: H x W x 3, tangent-space unit normals stored as raw signed components
  (not remapped to [0, 1]). Front: x along +u, y along +v, z out of the front side (the quad's
  normal N). Back: x along +u, y along +v (the very same texture axes: the back face of the quad uses
  the same UVs and nothing is mirrored), z out of the *back* side (-N). A renderer shading the back
  face therefore uses ``n_world = x T + y B - z N`` with the front's tangent T and bitangent B.
* ``translucency`` / ``back_translucency``: H x W x 3, diffuse transmittance colour in [0, 1] (what
  the back-lit photograph of section 3.2.1 measures), for light leaving the front / the back side.
  Per texel, ``albedo + translucency <= 1`` on either side (no energy is created).
* ``thickness``: H x W, millimetres, 0 where alpha is 0.

``albedo``, ``normal`` and ``translucency`` are the FRONT side (the names of generator version 1);
:meth:`LeafTextureSet.side` returns either side as a :class:`LeafSide`.

Storage convention: arrays are images, row 0 at the top. Texture coordinate v grows upward, so
``v = 1`` is row 0 and ``v = 0`` the last row; the leaf's petiole sits at ``(u, v) = (0.5, 0)``, the
bottom middle of the image. Renderers flip rows when uploading (see :func:`uv_rows`).

Files
-----
A photographed or scanned set dropped into a folder, read by :func:`load_leaf_textures` and written by
:func:`save_leaf_textures`:

Required (the front side and the shared thickness):

* ``albedo.exr`` (RGBA, linear) or ``albedo.png`` (sRGB colour, linear alpha); RGB only means alpha = 1.
* ``normal.exr``: RGB = the signed x, y, z of the front normal.
* ``translucency.exr`` (RGB, linear) or ``translucency.png`` (sRGB).
* ``thickness.exr``: channel Y, millimetres.

Optional (the back side, same (u, v) texture space as the front, nothing mirrored):

* ``back_albedo.exr`` or ``back_albedo.png``: RGB; an alpha channel in it is ignored (the front's
  alpha is the silhouette of both sides).
* ``back_normal.exr``: RGB = the signed x, y, z of the back normal (axes above).
* ``back_translucency.exr`` or ``back_translucency.png``.

Every back file is optional: when one is missing, that back map is a copy of the front map (the
set then behaves as the two-sided single-map set of generator version 1). All maps must have the same
size; a NaN or infinite texel, an albedo or translucency outside [0, 1], a normal that is not unit
length, or ``albedo + translucency > 1`` is a :class:`~scenes.errors.CanopyError` naming the file.
``preview_*.png`` files are written for looking at and never read.

Procedural sets
---------------
:func:`generate_leaf_textures` makes one of :data:`LEAF_SPECIES`:

* ``maple``: a broad, five-lobed (palmate) leaf, Acer platanoides-like: five primary veins radiating
  from the top of the petiole, secondary veins towards the lobe margins, a reticulate network of
  tertiary and finer veins.
* ``beech``: an elongated ovate leaf, Fagus sylvatica-like: a midrib with 8 pairs of straight,
  parallel (pinnate) secondary veins, each ending in a small marginal tooth.
* ``broadleaf``: the generic ovate leaf of generator version 1 (same outline and vein layout:
  midrib and 7 pairs of lateral veins at 45 degrees), kept as a species of its own because it is the
  default of the ``leaf`` scene and of the tree definitions; it now has a back side and fine veins.

The generator builds the leaf's geometry in millimetres: the texture square is mapped onto the
species' nominal quad of ``size_mm = (width, length)`` (:data:`LEAF_SPECIES_SIZE_MM`; 3:4 like the
project's leaf quads), so one texel is ``width / W`` mm along u and ``length / H`` mm along v. The
front surface height ``H_front`` (mm, along +N) and the back surface height ``H_back`` (mm, along
-N, outward from the back) satisfy ``H_front + H_back = thickness``: veins are grooves on the front
and ridges on the back, thicker than the lamina. Normals are the exact geometric normals of these
height fields (section 3.2.2 derives them from the scanned surfaces), with no exaggeration:

    n = normalize(-dH/dx, -dH/dy, 1),   dH/dx = (H[r, c+1] - H[r, c-1]) / (2 * du_mm),
                                        dH/dy = (H[r-1, c] - H[r+1, c]) / (2 * dv_mm)

i.e. a height difference per texel is divided by the texel pitch: the height-to-normal scale is
``1 / du_mm`` texel/mm along u and ``1 / dv_mm`` along v (one-sided differences at the image border).
For maple and broadleaf at 1024 x 1024 (90 x 120 mm) that is 11.4 texel/mm along u and 8.5 along v;
for beech (75 x 100 mm) 13.7 and 10.2. :func:`leaf_geometry` returns these height fields, the vein
strength and mask and the texel size (for tests, parallax or thickness-based translucency).

Magnitudes: lamina 0.14-0.17 mm thick; primary veins add up to 0.2-0.25 mm (clipped to 0.4 mm),
secondaries ~0.08 mm, the reticulate tertiary and finer veins 0.03 / 0.012 mm, and "risps" (fine
Gaussian noise, ~0.5 mm correlation) a few micrometres; the front is sunk by half the extra vein
thickness, the rest protrudes on the back. Vein profiles narrower than the texel grid are widened to
a 0.5-texel Gaussian with their cross-section area kept, as a down-sampled scan would be. Colours:
front lamina green reflectance ~0.11, back (paler, lower-contrast spongy mesophyll) ~0.17, veins
lighter on both sides; green diffuse transmittance ~0.11 in the lamina, attenuated as
``exp(-2.5 / mm * extra thickness)`` on the veins; the back translucency equals the front's
(reciprocity). The layout (outline, veins) depends on (seed, species) only; the fine noise also on
the resolution.
"""

from __future__ import annotations

import hashlib
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from scenes.errors import CanopyError
from scenes.imageio import read_exr, read_image, write_exr, write_png

__all__ = ["LeafTextureSet", "LeafSide", "LeafGeometry", "generate_leaf_textures", "leaf_geometry",
           "load_leaf_textures", "save_leaf_textures", "texture_set_for", "uv_rows", "LEAF_SPECIES",
           "LEAF_SPECIES_SIZE_MM", "GENERATOR_VERSION", "normals_from_height"]

#: 2: species (maple, beech, broadleaf), back side, millimetre geometry, fine veins.
GENERATOR_VERSION = 2

#: the procedural species, in the order :func:`generate_leaf_textures` documents them
LEAF_SPECIES = ("maple", "beech", "broadleaf")

_MAPS = ("albedo", "normal", "translucency", "back_albedo", "back_normal", "back_translucency", "thickness")
_MAX_THICKNESS_MM = 5.0  # anything thicker is a unit mistake (micrometres?), not a leaf
_NORMAL_TOLERANCE = 0.01


class LeafSide(NamedTuple):
    """The three per-side maps of one side of a leaf."""

    albedo: np.ndarray
    normal: np.ndarray
    translucency: np.ndarray

    @property
    def alpha(self) -> np.ndarray:
        return self.albedo[..., 3]


@dataclass(eq=False)
class LeafTextureSet:
    """One leaf's maps (see the module docstring). ``albedo``, ``normal``, ``translucency``: front side.

    The ``back_*`` maps default to copies of the front maps; ``back_albedo``'s alpha must equal the
    front's. ``size_mm`` is the nominal (width, length) of the texture square in millimetres when known
    (procedural sets), else None; it is metadata only (not stored in files, not part of :meth:`digest`).
    """

    albedo: np.ndarray
    normal: np.ndarray
    thickness: np.ndarray
    translucency: np.ndarray
    name: str = "leaf"
    back_albedo: np.ndarray | None = None
    back_normal: np.ndarray | None = None
    back_translucency: np.ndarray | None = None
    size_mm: tuple[float, float] | None = field(default=None)

    def __post_init__(self) -> None:
        for key in ("albedo", "normal", "translucency"):
            if getattr(self, "back_" + key) is None:
                setattr(self, "back_" + key, np.array(getattr(self, key), copy=True))

    @property
    def resolution(self) -> tuple[int, int]:
        return int(self.albedo.shape[0]), int(self.albedo.shape[1])

    @property
    def alpha(self) -> np.ndarray:
        return self.albedo[..., 3]

    @property
    def front(self) -> LeafSide:
        return LeafSide(self.albedo, self.normal, self.translucency)

    @property
    def back(self) -> LeafSide:
        return LeafSide(self.back_albedo, self.back_normal, self.back_translucency)

    def side(self, which: str) -> LeafSide:
        """``"front"`` or ``"back"``."""
        if which not in ("front", "back"):
            raise CanopyError(f"leaf side '{which}' is unknown; use 'front' or 'back'")
        return self.front if which == "front" else self.back

    def validate(self, where: str = "leaf texture set", labels: dict[str, str] | None = None) -> "LeafTextureSet":
        """Raise :class:`CanopyError` for any inconsistent map; ``labels`` names maps (e.g. by file)."""
        labels = labels or {}

        def name(key: str) -> str:
            return labels.get(key, f"{key} map")

        h, w = self.albedo.shape[:2] if np.ndim(self.albedo) >= 2 else (0, 0)
        expected = {"albedo": (h, w, 4), "normal": (h, w, 3), "translucency": (h, w, 3), "back_albedo": (h, w, 4),
                    "back_normal": (h, w, 3), "back_translucency": (h, w, 3), "thickness": (h, w)}
        for key in _MAPS:
            value = np.asarray(getattr(self, key))
            if value.shape != expected[key]:
                raise CanopyError(f"{where}: {name(key)} has shape {value.shape}, expected {expected[key]} "
                                  f"(all maps one size, same as the front albedo {h}x{w})")
            _check_finite(value, f"{where}: {name(key)}")
        if h < 1 or w < 1:
            raise CanopyError(f"{where}: empty texture maps; every map needs at least 1x1 texels")
        inside = self.alpha > 0.5
        covered = self.alpha > 0.0
        for side in ("", "back_"):
            albedo, trans, normal = (getattr(self, side + k) for k in ("albedo", "translucency", "normal"))
            if albedo[..., :3].min() < 0 or albedo[..., :3].max() > 1:
                raise CanopyError(f"{where}: {name(side + 'albedo')} outside [0, 1] (range {albedo[..., :3].min():.3g}"
                                  f"..{albedo[..., :3].max():.3g}); albedo is a linear reflectance")
            if trans.min() < 0 or trans.max() > 1:
                raise CanopyError(f"{where}: {name(side + 'translucency')} outside [0, 1]; it is a transmittance")
            total = albedo[..., :3] + trans
            if np.any(total[inside] > 1.0 + 1e-4):
                raise CanopyError(f"{where}: {name(side + 'albedo')} + {name(side + 'translucency')} exceeds 1 "
                                  f"(max {total[inside].max():.3f}; creates energy); scale the maps down")
            length = np.linalg.norm(normal, axis=-1)
            bad = covered & (np.abs(length - 1.0) > _NORMAL_TOLERANCE)
            if np.any(bad):
                raise CanopyError(f"{where}: {name(side + 'normal')} is not unit length on the leaf (|n| from "
                                  f"{length[covered].min():.3f} to {length[covered].max():.3f}); store signed "
                                  f"components (2 c - 1 for a [0, 1]-encoded map), normalised")
            if np.any(normal[..., 2][covered] <= 0.0):
                raise CanopyError(f"{where}: {name(side + 'normal')} points into the leaf (z <= 0) on some texels; "
                                  f"z is out of that side of the leaf")
        if self.alpha.min() < 0 or self.alpha.max() > 1:
            raise CanopyError(f"{where}: alpha of {name('albedo')} outside [0, 1]")
        if not np.allclose(self.back_albedo[..., 3], self.alpha, atol=1e-6):
            raise CanopyError(f"{where}: alpha of {name('back_albedo')} differs from the front's; one silhouette "
                              f"for both sides (copy the front alpha)")
        if self.thickness.min() < 0:
            raise CanopyError(f"{where}: {name('thickness')} negative; thickness is in millimetres, >= 0")
        if self.thickness.max() > _MAX_THICKNESS_MM:
            raise CanopyError(f"{where}: {name('thickness')} up to {self.thickness.max():.3g} mm; leaves are "
                              f"0.1-0.5 mm thick, store millimetres")
        return self

    def digest(self) -> str:
        h = hashlib.sha256()
        for key in _MAPS:
            h.update(np.ascontiguousarray(getattr(self, key), dtype=np.float32).tobytes())
        return h.hexdigest()[:16]


def _check_finite(value: np.ndarray, what: str) -> None:
    finite = np.isfinite(value)
    if not np.all(finite):
        bad = np.argwhere(~finite)[0]
        raise CanopyError(f"{what} holds {int((~finite).sum())} NaN or infinite value(s) (first at row {bad[0]}, "
                          f"column {bad[1] if len(bad) > 1 else 0}); re-export the texture")


def uv_rows(image: np.ndarray) -> np.ndarray:
    """Rows reordered so that row 0 is v = 0 (what OpenGL's ``texture()`` and Mitsuba expect)."""
    return np.ascontiguousarray(image[::-1])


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


# ----------------------------------------------------------------------------------------------------
# procedural building blocks (shared with scenes.bark)


def _smoothstep(e0, e1, x):
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _noise(rng: np.random.Generator, shape: tuple[int, int], sigma_rows: float, sigma_cols: float) -> np.ndarray:
    """Periodic Gaussian-filtered white noise (zero mean, unit std) with the given std in texels."""
    white = rng.standard_normal(shape)
    spec = np.fft.rfft2(white)
    fy = np.fft.fftfreq(shape[0])[:, None]
    fx = np.fft.rfftfreq(shape[1])[None, :]
    spec *= np.exp(-2.0 * np.pi ** 2 * ((fy * sigma_rows) ** 2 + (fx * sigma_cols) ** 2))
    spec[0, 0] = 0.0
    out = np.fft.irfft2(spec, s=shape)
    return (out / (out.std() + 1e-12)).astype(np.float32)


def _voronoi_edges(px: np.ndarray, py: np.ndarray, cell: tuple[float, float], rng: np.random.Generator, *,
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


@dataclass
class _Stroke:
    """A vein as a polyline in mm with a Gaussian cross-section: half-width ``sigma`` and extra
    thickness ``amp`` (mm) per point, and an order weight for the vein-strength field."""

    points: np.ndarray
    sigma: np.ndarray
    amp: np.ndarray
    weight: float


class _Grid:
    """Texel centres in millimetres: x across the blade (0 at the midline), y from the quad's bottom edge."""

    def __init__(self, n: int, width_mm: float, length_mm: float):
        self.n = n
        self.du, self.dv = width_mm / n, length_mm / n
        self.width, self.length = width_mm, length_mm
        self.x = ((np.arange(n) + 0.5) * self.du - 0.5 * width_mm)[None, :].astype(np.float32)
        self.y = (length_mm - (np.arange(n) + 0.5) * self.dv)[:, None].astype(np.float32)
        self.blur = 0.5 * max(self.du, self.dv)  # band limit: a Gaussian of 0.5 texel std

    def rows(self, y0: float, y1: float) -> slice:
        a = int(np.floor((self.length - y1) / self.dv))
        b = int(np.ceil((self.length - y0) / self.dv)) + 1
        return slice(max(a, 0), min(b, self.n))

    def cols(self, x0: float, x1: float) -> slice:
        a = int(np.floor((x0 + 0.5 * self.width) / self.du))
        b = int(np.ceil((x1 + 0.5 * self.width) / self.du)) + 1
        return slice(max(a, 0), min(b, self.n))


def _rasterise(strokes: list[_Stroke], grid: _Grid, thick: np.ndarray, strength: np.ndarray) -> None:
    """Max-combine the strokes' Gaussian profiles into ``thick`` (mm) and ``strength`` (0..1), in place.

    Each profile is widened to at least the texel band limit with its area kept (a down-sampled vein
    gets wider and lower, as a filtered scan would).
    """
    for s in strokes:
        for k in range(len(s.points) - 1):
            a, b = s.points[k], s.points[k + 1]
            sa, sb, aa, ab = s.sigma[k], s.sigma[k + 1], s.amp[k], s.amp[k + 1]
            reach = 3.5 * np.sqrt(max(sa, sb) ** 2 + grid.blur ** 2)
            rs = grid.rows(min(a[1], b[1]) - reach, max(a[1], b[1]) + reach)
            cs = grid.cols(min(a[0], b[0]) - reach, max(a[0], b[0]) + reach)
            if rs.start >= rs.stop or cs.start >= cs.stop:
                continue
            dx = grid.x[:, cs] - a[0]
            dy = grid.y[rs, :] - a[1]
            e = b - a
            t = np.clip((dx * e[0] + dy * e[1]) / max(float(e @ e), 1e-12), 0.0, 1.0)
            d2 = (dx - t * e[0]) ** 2 + (dy - t * e[1]) ** 2
            sig = sa + t * (sb - sa)
            sig_eff2 = sig * sig + grid.blur ** 2
            keep = sig / np.sqrt(sig_eff2)
            prof = np.exp(-0.5 * d2 / sig_eff2) * keep
            amp = (aa + t * (ab - aa)) * prof
            np.maximum(thick[rs, cs], amp, out=thick[rs, cs])
            np.maximum(strength[rs, cs], s.weight * prof, out=strength[rs, cs])


def _bezier(p0, p1, p2, m: int = 10) -> np.ndarray:
    t = np.linspace(0.0, 1.0, m)[:, None]
    return (1 - t) ** 2 * p0 + 2 * (1 - t) * t * p1 + t ** 2 * p2


def _march(start, direction, bend, inside_fn, *, step: float, max_len: float, stop_fn=None) -> np.ndarray:
    """Points of a gently curving vein from ``start`` until it leaves the blade (one step beyond)."""
    pts = [np.asarray(start, float)]
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    p = pts[0]
    length = 0.0
    while length < max_len:
        ang = bend * step
        c, s = np.cos(ang), np.sin(ang)
        d = np.array([c * d[0] - s * d[1], s * d[0] + c * d[1]])
        p = p + step * d
        length += step
        pts.append(p)
        if not inside_fn(p[0], p[1]) or (stop_fn is not None and stop_fn(p)):
            break
    return np.array(pts)


def _taper(points: np.ndarray, start: float, end: float, power: float = 1.0) -> np.ndarray:
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    s = s / max(s[-1], 1e-9)
    return end + (start - end) * (1.0 - s) ** power


# ----------------------------------------------------------------------------------------------------
# species


@dataclass(frozen=True)
class _Species:
    name: str
    size_mm: tuple[float, float]          # (width, length) of the texture square
    lamina_mm: float                      # thickness of the lamina between veins
    groove: float                         # front groove depth / extra vein thickness
    tertiary_cell_mm: float               # areole size of the reticulate tertiary veins
    front: tuple[float, float, float]     # lamina albedo, front
    back: tuple[float, float, float]      # lamina albedo, back (lighter, paler)
    vein_front: tuple[float, float, float]
    vein_back: tuple[float, float, float]
    trans: tuple[float, float, float]     # lamina translucency
    trans_vein: tuple[float, float, float]
    petiole: tuple[float, float, float]


_SPECIES = {
    "maple": _Species("maple", (90.0, 120.0), 0.16, 0.5, 4.0,
                      front=(0.045, 0.105, 0.022), back=(0.090, 0.160, 0.058),
                      vein_front=(0.100, 0.160, 0.045), vein_back=(0.170, 0.215, 0.100),
                      trans=(0.042, 0.112, 0.012), trans_vein=(0.075, 0.125, 0.030),
                      petiole=(0.120, 0.095, 0.035)),
    "beech": _Species("beech", (75.0, 100.0), 0.14, 0.5, 3.0,
                      front=(0.050, 0.115, 0.024), back=(0.100, 0.170, 0.068),
                      vein_front=(0.105, 0.165, 0.050), vein_back=(0.175, 0.220, 0.110),
                      trans=(0.048, 0.122, 0.015), trans_vein=(0.080, 0.130, 0.035),
                      petiole=(0.090, 0.110, 0.040)),
    "broadleaf": _Species("broadleaf", (90.0, 120.0), 0.17, 0.5, 4.5,
                          front=(0.055, 0.125, 0.030), back=(0.100, 0.175, 0.065),
                          vein_front=(0.130, 0.190, 0.070), vein_back=(0.180, 0.225, 0.105),
                          trans=(0.050, 0.110, 0.015), trans_vein=(0.070, 0.115, 0.032),
                          petiole=(0.100, 0.140, 0.050)),
}

#: nominal (width, length) in mm of the quad each procedural species' texture square is made for
LEAF_SPECIES_SIZE_MM = {k: v.size_mm for k, v in _SPECIES.items()}


def _wrap(angle):
    """Angle wrapped into [-pi, pi)."""
    return np.mod(angle + np.pi, 2.0 * np.pi) - np.pi


def _species(species: str) -> _Species:
    if species not in _SPECIES:
        raise CanopyError(f"unknown leaf species '{species}'; known: {', '.join(LEAF_SPECIES)}")
    return _SPECIES[species]


def _petiole_distance(grid: _Grid, top: float, hw_bottom: float, hw_top: float) -> np.ndarray:
    """Signed distance (mm, > 0 inside) of the petiole, a tapered strip from below the quad to ``top``."""
    yc = np.clip(grid.y, -1.0, top)
    t = (yc + 1.0) / (top + 1.0)
    hw = hw_bottom + t * (hw_top - hw_bottom)
    along = np.maximum(grid.y - top, 0.0) + np.maximum(-1.0 - grid.y, 0.0)  # beyond either end
    return np.minimum(hw - np.abs(grid.x), hw - along)


class _Layout(NamedTuple):
    blade_fn: object            # (x, y) mm -> raw implicit value, > 0 inside the blade
    strokes: list               # primary and secondary veins
    petiole_top: float          # y (mm) where the petiole joins the blade
    petiole_hw: tuple           # petiole half-width at the bottom and the top (mm)


def _maple_layout(sp: _Species, rng: np.random.Generator) -> _Layout:
    w, length = sp.size_mm
    top = 0.22 * length + rng.uniform(-1.5, 1.5)  # the petiole meets the blade here
    centre = np.array([rng.uniform(-0.5, 0.5), top])
    # lobes: direction (radians from +x), length (mm), angular sharpness
    spread = np.radians(rng.uniform(44.0, 49.0))
    basal = np.radians(rng.uniform(12.0, 18.0))
    angles = np.array([np.pi / 2, np.pi / 2 - spread, np.pi / 2 + spread, -basal, np.pi + basal])
    angles += np.radians(rng.uniform(-2.0, 2.0, 5))
    lengths = np.array([0.98 * (length - top), 0.64 * w, 0.64 * w, 0.37 * w, 0.37 * w])
    lengths *= rng.uniform(0.95, 1.0, 5)
    # keep every lobe tip inside the quad (2 mm margin)
    for k in range(5):
        d = np.array([np.cos(angles[k]), np.sin(angles[k])])
        lim = [((0.5 * w - 2.0) - centre[0] * np.sign(d[0])) / abs(d[0]) if abs(d[0]) > 1e-6 else np.inf,
               ((length - 2.0 - top) / d[1]) if d[1] > 1e-6 else ((top - 3.0) / -d[1] if d[1] < -1e-6 else np.inf)]
        lengths[k] = min(lengths[k], *lim)
    tau = np.array([0.24, 0.24, 0.24, 0.28, 0.28])  # pointed tips
    body = np.array([0.54, 0.54, 0.54, 0.58, 0.58])  # broad lobes
    sinus = 0.33 * w
    teeth_n = rng.integers(5, 8)
    phases = rng.uniform(0, 2 * np.pi, 3)

    def radius(theta):
        r = np.zeros_like(theta)
        for k in range(5):
            delta = np.abs(_wrap(theta - angles[k]))
            shape = 0.45 * np.exp(-delta / tau[k]) + 0.55 * np.exp(-(delta / body[k]) ** 2)
            # coarse marginal teeth, pointing towards the lobe tip
            tooth = 1.0 + 0.05 * (1.0 - np.mod(delta / body[k] * teeth_n / 2.0, 1.0)) ** 2 * (delta < 1.5 * body[k])
            r = np.maximum(r, (sinus * 0.35 + (lengths[k] - sinus * 0.35) * shape) * tooth)
        wobble = 1.0 + 0.015 * (np.sin(3 * theta + phases[0]) + np.sin(7 * theta + phases[1])
                                + np.sin(13 * theta + phases[2]))
        down = np.abs(_wrap(theta + np.pi / 2))
        notch = 1.0 - 0.55 * np.exp(-(down / 0.45) ** 2)  # cordate base around the petiole
        return np.maximum(r, sinus * notch) * wobble

    def blade(x, y):
        dx, dy = x - centre[0], y - centre[1]
        return radius(np.arctan2(dy, dx)) - np.sqrt(dx * dx + dy * dy)

    def inside(x, y):
        return float(blade(np.asarray(x), np.asarray(y))) > 0.0

    strokes = []
    tips = centre + lengths[:, None] * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    for k in range(5):
        main = lengths[k]
        mid = centre + 0.5 * (tips[k] - centre) + rng.normal(0, 0.015 * main, 2)
        pts = _bezier(centre, mid, tips[k], 12)
        base_amp = 0.20 if k < 3 else 0.15
        strokes.append(_Stroke(pts, _taper(pts, 0.75, 0.18), _taper(pts, base_amp, 0.03), 1.0))
        # secondary veins, alternating sides, towards the margin and the lobe tip
        d = (tips[k] - centre) / np.linalg.norm(tips[k] - centre)
        normal_dir = np.array([-d[1], d[0]])
        n_sec = int(np.clip(main / 7.5, 3, 12))
        fr = np.linspace(0.16, 0.86, n_sec) + rng.uniform(-0.02, 0.02, n_sec)
        neighbours = np.abs(_wrap(angles - angles[k]))
        half_gap = 0.5 * np.sort(neighbours)[1]
        for j, f in enumerate(fr):
            side = 1.0 if (j + k) % 2 == 0 else -1.0
            idx = int(np.clip(round(f * (len(pts) - 1)), 0, len(pts) - 1))
            start = pts[idx]
            ang = np.radians(rng.uniform(48.0, 58.0))
            direction = np.cos(ang) * d + side * np.sin(ang) * normal_dir
            bend = -side * np.radians(rng.uniform(0.3, 0.8))  # curve towards the tip (per mm)

            def leaves_sector(p, k=k, half_gap=half_gap):
                a = np.arctan2(p[1] - centre[1], p[0] - centre[0])
                return abs(_wrap(a - angles[k])) > 0.95 * half_gap

            line = _march(start, direction, bend, inside, step=1.5, max_len=0.6 * main, stop_fn=leaves_sector)
            if len(line) < 3:
                continue
            strokes.append(_Stroke(line, _taper(line, 0.30, 0.10), _taper(line, 0.075, 0.015), 0.8))
    # the petiole carries the primaries' thickness down to the bottom edge
    pet = np.array([[centre[0], top], [0.0, top * 0.5], [0.0, -1.0]])
    strokes.append(_Stroke(pet, np.array([0.9, 0.9, 0.9]), np.array([0.25, 0.25, 0.25]), 1.0))
    return _Layout(blade, strokes, top, (1.3, 1.6))


def _pinnate_layout(sp: _Species, rng: np.random.Generator) -> _Layout:
    w, length = sp.size_mm
    if sp.name == "beech":
        y0, y1 = 0.09 * length, 0.985 * length
        half = 0.5 * 0.69 * w * rng.uniform(0.97, 1.0)
        n_pairs = 8
        sec_angle = (38.0, 44.0)
        teeth = 0.035

        def profile(t):
            t = np.clip(t, 0.0, 1.0)
            s = np.maximum(np.sin(np.pi * t ** 0.78), 0.0) ** 0.55 * (1.0 - 0.12 * t)
            return s * (1.0 - 0.55 * np.exp(-((1.0 - t) / 0.07) ** 2))  # acuminate tip

        first, last = 0.08, 0.86
    else:  # broadleaf, the outline of generator version 1 in mm
        y0, y1 = 0.10 * length, 0.97 * length
        half = 0.46 * w
        n_pairs = 7
        sec_angle = (44.0, 46.0)
        teeth = 0.0

        def profile(t):
            t = np.clip(t, 0.0, 1.0)
            return np.maximum(np.sin(np.pi * t), 0.0) ** 0.75 * (1.0 - 0.35 * t)

        first, last = 0.06 / 0.87, 1.0 - 0.12 / 0.87
    ph = rng.uniform(0.0, 1.0)
    bend = rng.uniform(-0.02, 0.02) * w

    def midline(y):
        t = np.clip((y - y0) / (y1 - y0), 0.0, 1.0)
        return bend * np.sin(np.pi * t)

    def base_hw(y):
        t = (y - y0) / (y1 - y0)
        wob = 1.0 + 0.04 * np.sin(2 * np.pi * (3.0 * np.clip(t, 0, 1) + ph))
        return np.where((t > 0) & (t < 1), half * profile(t) * wob, -1.0)

    def blade0(x, y):
        return base_hw(y) - np.abs(x - midline(y))

    def inside0(x, y):
        return float(blade0(np.asarray(x), np.asarray(y))) > 0.0

    strokes = []
    mid_y = np.linspace(-1.0, y1, 16)
    mid = np.stack([midline(mid_y), mid_y], axis=1)
    s_mid = np.clip(_taper(mid, 0.70, 0.15), 0.15, None)
    a_mid = _taper(mid, 0.22, 0.03)
    strokes.append(_Stroke(mid, s_mid, a_mid, 1.0))
    ends = {1.0: [], -1.0: []}
    starts = y0 + (y1 - y0) * (np.linspace(first, last, n_pairs) + rng.uniform(-0.012, 0.012, n_pairs))
    for k, ys in enumerate(starts):
        for side in (1.0, -1.0):
            yk = ys + (rng.uniform(-0.25, 0.25) * (y1 - y0) / n_pairs if sp.name == "beech" else 0.0)
            ang = np.radians(rng.uniform(*sec_angle))
            direction = np.array([side * np.sin(ang), np.cos(ang)])
            curve = -side * np.radians(0.6 if sp.name == "beech" else 0.0)
            line = _march([midline(yk), yk], direction, curve, inside0, step=1.5, max_len=w)
            if len(line) < 3:
                continue
            amp0 = 0.085 * (1.0 - 0.45 * k / n_pairs)
            strokes.append(_Stroke(line, _taper(line, 0.32, 0.11), _taper(line, amp0, 0.015), 0.8))
            ends[side].append(line[-2, 1])
    tooth_sigma = 1.2

    def hw_side(y, side):
        hw = base_hw(y)
        if teeth > 0:
            bump = np.zeros_like(np.asarray(y, float))
            for ye in ends[side]:
                bump = np.maximum(bump, np.exp(-0.5 * ((y - ye) / tooth_sigma) ** 2))
            hw = hw * (1.0 + teeth * bump)
        return hw

    def blade(x, y):
        xm = x - midline(y)
        right = hw_side(y, 1.0) - np.abs(xm)
        left = hw_side(y, -1.0) - np.abs(xm)
        return np.where(xm >= 0, right, left)

    return _Layout(blade, strokes, y0 + 1.0, (1.0, 1.3))


# ----------------------------------------------------------------------------------------------------
# geometry and maps


@dataclass(eq=False)
class LeafGeometry:
    """The millimetre geometry a procedural set is derived from (see the module docstring).

    ``front_height`` / ``back_height``: H x W, mm, outward from each side (their sum is the unclipped
    thickness); ``thickness``: H x W, mm, inside the leaf (0 where alpha is 0); ``veins``: H x W vein
    strength in [0, 1] (1 on the midrib/primaries, 0.8 secondaries, 0.4 tertiaries, 0.15 finer);
    ``vein_mask``: veins > 0.5 inside the leaf; ``alpha``: the silhouette; ``texel_mm``: (du, dv).
    """

    front_height: np.ndarray
    back_height: np.ndarray
    thickness: np.ndarray
    veins: np.ndarray
    vein_mask: np.ndarray
    alpha: np.ndarray
    texel_mm: tuple[float, float]
    size_mm: tuple[float, float]
    margin_mm: np.ndarray = field(repr=False, default=None)     # signed distance to the outline (> 0 inside)
    petiole: np.ndarray = field(repr=False, default=None)       # petiole mask (0..1)
    noise: dict = field(repr=False, default_factory=dict)       # colour noise fields


def _seed_sequence(seed: int, species: str, *extra: int) -> np.random.SeedSequence:
    if int(seed) != seed or seed < 0:
        raise CanopyError(f"leaf texture seed {seed!r} must be a non-negative integer")
    return np.random.SeedSequence([int(seed), zlib.crc32(species.encode()), GENERATOR_VERSION, *extra])


def leaf_geometry(*, seed: int = 1, resolution: int = 1024, species: str = "broadleaf") -> LeafGeometry:
    """The height fields, thickness and vein mask behind :func:`generate_leaf_textures` (same arguments).

    The leaf's layout (outline, veins) depends on (seed, species) only; the fine noise also on the
    resolution.
    """
    sp = _species(species)
    if int(resolution) != resolution or resolution < 4:
        raise CanopyError(f"leaf texture resolution {resolution} is too small; use at least 4")
    n = int(resolution)
    layout_rng = np.random.default_rng(_seed_sequence(seed, species, 0))
    noise_rng = np.random.default_rng(_seed_sequence(seed, species, 1, n))
    grid = _Grid(n, *sp.size_mm)
    layout = _maple_layout(sp, layout_rng) if species == "maple" else _pinnate_layout(sp, layout_rng)

    # silhouette: implicit blade function -> signed distance in texels -> anti-aliased alpha
    xx = np.broadcast_to(grid.x, (n, n))
    yy = np.broadcast_to(grid.y, (n, n))
    f = layout.blade_fn(xx, yy)
    gr, gc = np.gradient(f)
    blade_px = f / np.maximum(np.sqrt(gr * gr + gc * gc), 1e-6)      # texels, > 0 inside
    pet_mm = _petiole_distance(grid, layout.petiole_top, *layout.petiole_hw)
    pet_px = pet_mm / max(grid.du, grid.dv)
    signed_px = np.maximum(blade_px, pet_px)
    alpha = _smoothstep(-0.75, 0.75, signed_px)
    margin_mm = blade_px * min(grid.du, grid.dv)
    petiole = _smoothstep(-0.75, 0.75, pet_px) * (1.0 - _smoothstep(-0.75, 0.75, blade_px))

    # veins: primaries and secondaries (strokes), tertiary and finer reticulate networks (Voronoi)
    extra = np.zeros((n, n), np.float32)
    strength = np.zeros((n, n), np.float32)
    _rasterise(layout.strokes, grid, extra, strength)
    warp = 0.25 * sp.tertiary_cell_mm
    wx = _noise(noise_rng, (n, n), 3.0 / grid.dv, 3.0 / grid.du) * warp
    wy = _noise(noise_rng, (n, n), 3.0 / grid.dv, 3.0 / grid.du) * warp
    in_blade = _smoothstep(0.0, 1.5, margin_mm)
    for cell, sigma, amp, weight in ((sp.tertiary_cell_mm, 0.12, 0.030, 0.4),
                                     (0.32 * sp.tertiary_cell_mm, 0.06, 0.012, 0.15)):
        edge, _ = _voronoi_edges(xx + wx, yy + wy, (cell, cell), layout_rng,
                                 bounds=(-0.5 * grid.width, 0.0, 0.5 * grid.width, grid.length))
        sig_eff2 = sigma ** 2 + grid.blur ** 2
        prof = np.exp(-0.5 * edge * edge / sig_eff2) * (sigma / np.sqrt(sig_eff2)) * in_blade
        np.maximum(extra, amp * prof, out=extra)
        np.maximum(strength, weight * prof, out=strength)

    # surfaces (mm): mid-surface camber, lamina thickness with risps, grooves on the front
    fine = _noise(noise_rng, (n, n), max(0.35 / grid.dv, 0.6), max(0.35 / grid.du, 0.6))
    camber = 0.25 * _noise(noise_rng, (n, n), 12.0 / grid.dv, 12.0 / grid.du)
    risps = 0.004 * _noise(noise_rng, (n, n), max(0.5 / grid.dv, 0.6), max(0.5 / grid.du, 0.6))
    thick_full = sp.lamina_mm * (1.0 + 0.035 * fine) + extra
    thick_full = np.clip(thick_full, 0.1, 0.4)
    front_h = camber + risps - sp.groove * extra
    back_h = thick_full - front_h
    thickness = np.where(alpha > 0.0, thick_full, 0.0)
    noise = {"coarse": _noise(noise_rng, (n, n), 8.0 / grid.dv, 8.0 / grid.du),
             "mid": _noise(noise_rng, (n, n), 2.0 / grid.dv, 2.0 / grid.du), "fine": fine}
    return LeafGeometry(front_height=front_h.astype(np.float32), back_height=back_h.astype(np.float32),
                        thickness=thickness.astype(np.float32), veins=strength.astype(np.float32),
                        vein_mask=(strength > 0.5) & (alpha > 0.5), alpha=alpha.astype(np.float32),
                        texel_mm=(grid.du, grid.dv), size_mm=sp.size_mm, margin_mm=margin_mm,
                        petiole=petiole, noise=noise)


def generate_leaf_textures(*, seed: int = 1, resolution: int = 1024, species: str = "broadleaf") -> LeafTextureSet:
    """A procedural leaf of one of :data:`LEAF_SPECIES`, both sides, deterministic for (seed, resolution,
    species).

    Physically plausible magnitudes: thickness 0.1-0.4 mm, thicker along the veins (lamina 0.14-0.17 mm);
    green reflectance about 0.10-0.12 on the front and 0.16-0.18 on the paler, lower-contrast back; green
    diffuse transmittance about 0.11 (leaves transmit up to 20 %, thesis section 1.2), less through the
    thick primary veins; reflectance + transmittance below 1 everywhere. The back translucency equals the
    front's (reciprocity of diffuse transmission; the thesis notes transmittance is nearly identical for
    both sides). Normals are the geometric normals of the height fields (module docstring).
    """
    sp = _species(species)
    geo = leaf_geometry(seed=seed, resolution=resolution, species=species)
    du, dv = geo.texel_mm
    normal = normals_from_height(geo.front_height, du, dv)
    back_normal = normals_from_height(geo.back_height, du, dv)

    colour_rng = np.random.default_rng(_seed_sequence(seed, species, 2))
    tint = (1.0 + colour_rng.uniform(-0.05, 0.05, 3)).astype(np.float32)
    coarse, mid, fine = (geo.noise[k][..., None] for k in ("coarse", "mid", "fine"))
    veins = geo.veins[..., None]
    pet = geo.petiole[..., None]
    margin = np.exp(-np.clip(geo.margin_mm, 0.0, None) / 0.6)[..., None] * (1.0 - pet)
    extra = (geo.thickness - sp.lamina_mm).clip(0.0, None)[..., None]

    def rgb(colour):
        return np.asarray(colour, np.float32)

    def lamina(colour, contrast):
        return rgb(colour) * tint * (1.0 + contrast * (0.10 * coarse + 0.05 * mid + 0.03 * fine))

    def mix(a, b, t):
        return a + (rgb(b) - a) * t

    yellowed = rgb([0.085, 0.115, 0.030])
    front = mix(mix(lamina(sp.front, 1.0), sp.vein_front, veins), yellowed, 0.35 * margin)
    front = mix(front, sp.petiole, pet)
    back = mix(mix(lamina(sp.back, 0.5), sp.vein_back, veins), yellowed * 1.3, 0.25 * margin)
    back = mix(back, rgb(sp.petiole) * 1.25, pet)
    # translucency: paler (less chlorophyll) in the veins, Beer-Lambert attenuated with the extra thickness
    trans = mix(lamina(sp.trans, 0.8), sp.trans_vein, veins) * np.exp(-2.5 * extra)
    trans = mix(trans, rgb(sp.petiole) * 0.4, pet)
    alpha = geo.alpha[..., None]
    albedo = np.concatenate([np.clip(front, 0.0, 1.0), alpha], axis=-1).astype(np.float32)
    back_albedo = np.concatenate([np.clip(back, 0.0, 1.0), alpha], axis=-1).astype(np.float32)
    trans = np.clip(trans, 0.0, 1.0).astype(np.float32)
    return LeafTextureSet(albedo=albedo, normal=normal, thickness=geo.thickness, translucency=trans,
                          back_albedo=back_albedo, back_normal=back_normal, back_translucency=trans.copy(),
                          name=f"{species}-s{seed}-r{resolution}", size_mm=sp.size_mm).validate()


# ----------------------------------------------------------------------------------------------------
# files

_FILES = {"albedo": ("albedo.exr", "albedo.png"), "normal": ("normal.exr",), "thickness": ("thickness.exr",),
          "translucency": ("translucency.exr", "translucency.png"),
          "back_albedo": ("back_albedo.exr", "back_albedo.png"), "back_normal": ("back_normal.exr",),
          "back_translucency": ("back_translucency.exr", "back_translucency.png")}
_CHANNELS = {"albedo": (3, 4), "normal": (3,), "translucency": (3,), "back_albedo": (3, 4), "back_normal": (3,),
             "back_translucency": (3,)}


def load_leaf_textures(directory: str | Path) -> LeafTextureSet:
    """Read a texture set from a folder (file names in the module docstring; back files optional)."""
    directory = Path(directory)
    if not directory.is_dir():
        raise CanopyError(f"{directory}: leaf texture folder not found; fix leaf_textures.directory or set procedural = true")
    maps: dict[str, np.ndarray] = {}
    labels: dict[str, str] = {}
    for key, names in _FILES.items():
        path = next((directory / n for n in names if (directory / n).is_file()), None)
        if path is None:
            if key.startswith("back_"):
                continue
            raise CanopyError(f"{directory / names[0]}: missing leaf texture '{key}'; add it or set procedural = true")
        img = read_exr(path, channels=("Y",))[..., 0] if key == "thickness" else read_image(path)
        _check_finite(img, str(path))
        if key in _CHANNELS and img.shape[-1] not in _CHANNELS[key]:
            raise CanopyError(f"{path}: {img.shape[-1]} channel(s); the {key} map needs "
                              f"{' or '.join(map(str, _CHANNELS[key]))} (RGB{'A' if 4 in _CHANNELS[key] else ''})")
        maps[key] = img
        labels[key] = str(path)
    albedo = maps["albedo"]
    if albedo.shape[-1] == 3:
        albedo = np.concatenate([albedo, np.ones_like(albedo[..., :1])], axis=-1)
    back_albedo = maps.get("back_albedo")
    if back_albedo is not None:
        if back_albedo.shape[:2] != albedo.shape[:2]:
            raise CanopyError(f"{labels['back_albedo']}: size {back_albedo.shape[1]}x{back_albedo.shape[0]} differs "
                              f"from {labels['albedo']} ({albedo.shape[1]}x{albedo.shape[0]}); one size for all maps")
        back_albedo = np.concatenate([back_albedo[..., :3], albedo[..., 3:4]], axis=-1)
    ts = LeafTextureSet(albedo=albedo, normal=maps["normal"], thickness=maps["thickness"],
                        translucency=maps["translucency"], name=directory.name, back_albedo=back_albedo,
                        back_normal=maps.get("back_normal"), back_translucency=maps.get("back_translucency"))
    for key in ("albedo", "normal", "translucency"):
        labels.setdefault("back_" + key, f"back {key} (copied from {labels[key]})")
    return ts.validate(str(directory), labels)


def save_leaf_textures(textures: LeafTextureSet, directory: str | Path, *, previews: bool = True,
                       back: bool = True) -> Path:
    """Write the set as EXR files (and sRGB PNG previews) that :func:`load_leaf_textures` reads back.

    ``back = False`` leaves the back files out (the loaded set's back side then copies the front).
    """
    directory = Path(directory)
    sides = [("", textures.front)] + ([("back_", textures.back)] if back else [])
    for prefix, side in sides:
        write_exr(directory / f"{prefix}albedo.exr", side.albedo)
        write_exr(directory / f"{prefix}normal.exr", side.normal)
        write_exr(directory / f"{prefix}translucency.exr", side.translucency)
    write_exr(directory / "thickness.exr", textures.thickness, channels=("Y",))
    if previews:
        for prefix, side in sides:
            write_png(directory / f"preview_{prefix}albedo.png", side.albedo)
            write_png(directory / f"preview_{prefix}normal.png", 0.5 * side.normal + 0.5, encode_srgb=False)
            write_png(directory / f"preview_{prefix}translucency.png", np.clip(side.translucency * 5, 0, 1))
        write_png(directory / "preview_thickness.png", textures.thickness / 0.4, encode_srgb=False)
    return directory


_MAPS = ("albedo", "normal", "thickness", "translucency", "back_albedo", "back_normal", "back_translucency")


def texture_set_for(spec, base_dir: str | Path = ".", *, cache: bool = True) -> LeafTextureSet:
    """Materialise a :class:`scenes.scene.TextureSetSpec`.

    Procedural sets go through the asset cache (:mod:`scenes.cache`), keyed by the generator version,
    species, seed and resolution; a corrupt entry is detected by its checksum and regenerated.
    """
    if spec.procedural:
        def build() -> dict:
            ts = generate_leaf_textures(seed=spec.seed, resolution=spec.resolution, species=spec.species)
            out = {k: getattr(ts, k) for k in _MAPS}
            out["size_mm"] = np.asarray(ts.size_mm if ts.size_mm is not None else (np.nan, np.nan), np.float64)
            return out

        if not cache:
            arrays = build()
        else:
            from scenes.cache import cache_key, cached_arrays

            key = cache_key("leaf-textures", GENERATOR_VERSION, spec.species, spec.seed, spec.resolution)
            arrays, _ = cached_arrays("textures", f"{spec.species}-{spec.resolution}-{key}", build,
                                      version=GENERATOR_VERSION, required=(*_MAPS, "size_mm"))
        size = tuple(float(x) for x in arrays["size_mm"])
        return LeafTextureSet(**{k: np.asarray(arrays[k]) for k in _MAPS},
                              name=f"{spec.species}-s{spec.seed}-r{spec.resolution}",
                              size_mm=None if np.isnan(size[0]) else size)
    if not spec.directory:
        raise CanopyError("leaf_textures: procedural = false needs directory = 'path/to/set'")
    path = Path(spec.directory)
    if not path.is_absolute():
        path = Path(base_dir) / path
    return load_leaf_textures(path)
