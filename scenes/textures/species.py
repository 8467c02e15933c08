"""Procedural leaf species: outlines and vein layouts in millimetres (conventions: :mod:`scenes.textures`).

Each species (:data:`LEAF_SPECIES`) is a :class:`Species` record of sizes and colours and a layout
builder that draws, from a seeded generator, the blade's implicit outline function and its primary and
secondary veins as :class:`Stroke` polylines with Gaussian cross-sections (the leaf structure of
Kusternig 2009, section 1.2 and Fig. 3.3). :func:`rasterise` turns strokes into thickness and
vein-strength fields on a :class:`Grid` of texel centres.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from scenes.errors import CanopyError

__all__ = ["LEAF_SPECIES", "LEAF_SPECIES_SIZE_MM", "Species", "SPECIES", "species_by_name", "Stroke", "Grid",
           "Layout", "rasterise", "maple_layout", "pinnate_layout", "petiole_distance"]

#: the procedural species, in the order :func:`scenes.textures.generate_leaf_textures` documents them
LEAF_SPECIES = ("maple", "beech", "broadleaf")


@dataclass
class Stroke:
    """A vein as a polyline in mm with a Gaussian cross-section: half-width ``sigma`` and extra
    thickness ``amp`` (mm) per point, and an order weight for the vein-strength field."""

    points: np.ndarray
    sigma: np.ndarray
    amp: np.ndarray
    weight: float


class Grid:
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


def rasterise(strokes: list[Stroke], grid: Grid, thick: np.ndarray, strength: np.ndarray) -> None:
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


def bezier(p0, p1, p2, m: int = 10) -> np.ndarray:
    t = np.linspace(0.0, 1.0, m)[:, None]
    return (1 - t) ** 2 * p0 + 2 * (1 - t) * t * p1 + t ** 2 * p2


def march(start, direction, bend, inside_fn, *, step: float, max_len: float, stop_fn=None) -> np.ndarray:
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


def taper(points: np.ndarray, start: float, end: float, power: float = 1.0) -> np.ndarray:
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    s = s / max(s[-1], 1e-9)
    return end + (start - end) * (1.0 - s) ** power


@dataclass(frozen=True)
class Species:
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


SPECIES = {
    "maple": Species("maple", (90.0, 120.0), 0.16, 0.5, 4.0,
                      front=(0.045, 0.105, 0.022), back=(0.090, 0.160, 0.058),
                      vein_front=(0.100, 0.160, 0.045), vein_back=(0.170, 0.215, 0.100),
                      trans=(0.042, 0.112, 0.012), trans_vein=(0.075, 0.125, 0.030),
                      petiole=(0.120, 0.095, 0.035)),
    "beech": Species("beech", (75.0, 100.0), 0.14, 0.5, 3.0,
                      front=(0.050, 0.115, 0.024), back=(0.100, 0.170, 0.068),
                      vein_front=(0.105, 0.165, 0.050), vein_back=(0.175, 0.220, 0.110),
                      trans=(0.048, 0.122, 0.015), trans_vein=(0.080, 0.130, 0.035),
                      petiole=(0.090, 0.110, 0.040)),
    "broadleaf": Species("broadleaf", (90.0, 120.0), 0.17, 0.5, 4.5,
                          front=(0.055, 0.125, 0.030), back=(0.100, 0.175, 0.065),
                          vein_front=(0.130, 0.190, 0.070), vein_back=(0.180, 0.225, 0.105),
                          trans=(0.050, 0.110, 0.015), trans_vein=(0.070, 0.115, 0.032),
                          petiole=(0.100, 0.140, 0.050)),
}

#: nominal (width, length) in mm of the quad each procedural species' texture square is made for
LEAF_SPECIES_SIZE_MM = {k: v.size_mm for k, v in SPECIES.items()}


def wrap_angle(angle):
    """Angle wrapped into [-pi, pi)."""
    return np.mod(angle + np.pi, 2.0 * np.pi) - np.pi


def species_by_name(species: str) -> Species:
    if species not in SPECIES:
        raise CanopyError(f"unknown leaf species '{species}'; known: {', '.join(LEAF_SPECIES)}")
    return SPECIES[species]


def petiole_distance(grid: Grid, top: float, hw_bottom: float, hw_top: float) -> np.ndarray:
    """Signed distance (mm, > 0 inside) of the petiole, a tapered strip from below the quad to ``top``."""
    yc = np.clip(grid.y, -1.0, top)
    t = (yc + 1.0) / (top + 1.0)
    hw = hw_bottom + t * (hw_top - hw_bottom)
    along = np.maximum(grid.y - top, 0.0) + np.maximum(-1.0 - grid.y, 0.0)  # beyond either end
    return np.minimum(hw - np.abs(grid.x), hw - along)


class Layout(NamedTuple):
    blade_fn: object            # (x, y) mm -> raw implicit value, > 0 inside the blade
    strokes: list               # primary and secondary veins
    petiole_top: float          # y (mm) where the petiole joins the blade
    petiole_hw: tuple           # petiole half-width at the bottom and the top (mm)


def maple_layout(sp: Species, rng: np.random.Generator) -> Layout:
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
            delta = np.abs(wrap_angle(theta - angles[k]))
            shape = 0.45 * np.exp(-delta / tau[k]) + 0.55 * np.exp(-(delta / body[k]) ** 2)
            # coarse marginal teeth, pointing towards the lobe tip
            tooth = 1.0 + 0.05 * (1.0 - np.mod(delta / body[k] * teeth_n / 2.0, 1.0)) ** 2 * (delta < 1.5 * body[k])
            r = np.maximum(r, (sinus * 0.35 + (lengths[k] - sinus * 0.35) * shape) * tooth)
        wobble = 1.0 + 0.015 * (np.sin(3 * theta + phases[0]) + np.sin(7 * theta + phases[1])
                                + np.sin(13 * theta + phases[2]))
        down = np.abs(wrap_angle(theta + np.pi / 2))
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
        pts = bezier(centre, mid, tips[k], 12)
        base_amp = 0.20 if k < 3 else 0.15
        strokes.append(Stroke(pts, taper(pts, 0.75, 0.18), taper(pts, base_amp, 0.03), 1.0))
        # secondary veins, alternating sides, towards the margin and the lobe tip
        d = (tips[k] - centre) / np.linalg.norm(tips[k] - centre)
        normal_dir = np.array([-d[1], d[0]])
        n_sec = int(np.clip(main / 7.5, 3, 12))
        fr = np.linspace(0.16, 0.86, n_sec) + rng.uniform(-0.02, 0.02, n_sec)
        neighbours = np.abs(wrap_angle(angles - angles[k]))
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
                return abs(wrap_angle(a - angles[k])) > 0.95 * half_gap

            line = march(start, direction, bend, inside, step=1.5, max_len=0.6 * main, stop_fn=leaves_sector)
            if len(line) < 3:
                continue
            strokes.append(Stroke(line, taper(line, 0.30, 0.10), taper(line, 0.075, 0.015), 0.8))
    # the petiole carries the primaries' thickness down to the bottom edge
    pet = np.array([[centre[0], top], [0.0, top * 0.5], [0.0, -1.0]])
    strokes.append(Stroke(pet, np.array([0.9, 0.9, 0.9]), np.array([0.25, 0.25, 0.25]), 1.0))
    return Layout(blade, strokes, top, (1.3, 1.6))


def pinnate_layout(sp: Species, rng: np.random.Generator) -> Layout:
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
    s_mid = np.clip(taper(mid, 0.70, 0.15), 0.15, None)
    a_mid = taper(mid, 0.22, 0.03)
    strokes.append(Stroke(mid, s_mid, a_mid, 1.0))
    ends = {1.0: [], -1.0: []}
    starts = y0 + (y1 - y0) * (np.linspace(first, last, n_pairs) + rng.uniform(-0.012, 0.012, n_pairs))
    for k, ys in enumerate(starts):
        for side in (1.0, -1.0):
            yk = ys + (rng.uniform(-0.25, 0.25) * (y1 - y0) / n_pairs if sp.name == "beech" else 0.0)
            ang = np.radians(rng.uniform(*sec_angle))
            direction = np.array([side * np.sin(ang), np.cos(ang)])
            curve = -side * np.radians(0.6 if sp.name == "beech" else 0.0)
            line = march([midline(yk), yk], direction, curve, inside0, step=1.5, max_len=w)
            if len(line) < 3:
                continue
            amp0 = 0.085 * (1.0 - 0.45 * k / n_pairs)
            strokes.append(Stroke(line, taper(line, 0.32, 0.11), taper(line, amp0, 0.015), 0.8))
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

    return Layout(blade, strokes, y0 + 1.0, (1.0, 1.3))
