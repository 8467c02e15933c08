"""Forests: many instanced trees of both bundled species on the ground, and a path that flies through.

A forest is the scene file's ``[forest]`` section (:class:`ForestSpec`) or the catalogue's ``forest-N``:

* placement: Poisson-disk samples (Bridson 2007, "Fast Poisson disk sampling in arbitrary dimensions")
  with a minimum spacing over a square of ``count / density`` (density in trees per hectare), thinned
  at random to ``count`` trees; a lane of ``path_clearance`` metres either side of the fly-through
  path is kept free of trunks;
* each tree: one of ``species`` (uniformly at random), a rotation about +Y uniform in [0, 360) and a
  uniform scale ``1 +- scale_jitter``, all from ``seed``; trees stand on the ground
  (:func:`scenes.ground.ground_height`). Instances of one species share its geometry (thesis section
  6.4.1): the scene holds one asset per species and a 4x4 matrix per tree;
* the fly-through path (:func:`fly_path`): like the thesis's demo path (section 6.4.1: "the camera is
  moved forward into the tree continuously" between a far and a near end point), a camera that starts
  outside the forest's edge, flies forward along a gentle S-curve at ``path_height`` above the ground
  through the forest and looks ahead along the path. Its keys are ``canopy-camera-path`` key frames
  (:mod:`realtime.camera_path` reads them; ``canopy scene path NAME --out FILE`` writes the file).

References
----------
* R. Bridson, "Fast Poisson disk sampling in arbitrary dimensions", SIGGRAPH 2007 sketches.
* Kusternig 2009, diploma thesis, sections 6.4 and 6.4.1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from scenes.errors import CanopyError

__all__ = ["ForestSpec", "poisson_disk", "forest_placements", "fly_path", "FOREST_SPECIES"]

#: the bundled species a forest mixes by default (their CI levels of detail: 1,000 trees of the full
#: 70,000-triangle trees would be 70 million triangles)
FOREST_SPECIES = ("tree-dense-ci", "tree-sparse-ci")


@dataclass
class ForestSpec:
    """The scene file's ``[forest]`` section.

    count: trees. density: trees per hectare (the square's side is ``sqrt(count / density)``).
    min_spacing: the Poisson-disk radius, metres (no two trunks closer). species: tree names or
    definition files, chosen uniformly. scale_jitter: scale uniform in ``1 +- scale_jitter``.
    seed: every random choice. path_height: the fly-through camera's height above the ground (m);
    path_clearance: half-width of the tree-free lane along the path (m); path_seconds: its duration.
    """

    count: int = 100
    density: float = 300.0
    min_spacing: float = 3.5
    species: list[str] = field(default_factory=lambda: list(FOREST_SPECIES))
    scale_jitter: float = 0.15
    seed: int = 1
    path_height: float = 2.0
    path_clearance: float = 2.5
    path_seconds: float = 30.0

    @property
    def side(self) -> float:
        """The forest square's side, metres."""
        return math.sqrt(self.count / self.density * 1.0e4)

    def validate(self, where: str = "forest") -> "ForestSpec":
        from scenes.limits import MAX_SEED

        if not (isinstance(self.count, int) and 1 <= self.count <= 100_000):
            raise CanopyError(f"{where}.count = {self.count!r}: use a whole number of trees from 1 to 100000")
        if not (math.isfinite(self.density) and 0 < self.density <= 10_000):
            raise CanopyError(f"{where}.density = {self.density}: trees per hectare, 0 < density <= 10000")
        if not (math.isfinite(self.min_spacing) and self.min_spacing > 0):
            raise CanopyError(f"{where}.min_spacing = {self.min_spacing}: metres, > 0")
        # a Poisson-disk set of radius r holds at most about 0.7 / r^2 points per square metre
        if self.density / 1.0e4 * self.min_spacing ** 2 > 0.55:
            raise CanopyError(f"{where}: density {self.density:g}/ha cannot keep min_spacing {self.min_spacing:g} m "
                              f"(at most {0.55e4 / self.min_spacing ** 2:.0f}/ha); lower one of them")
        if not isinstance(self.species, list) or not self.species or not all(isinstance(s, str) and s
                                                                            for s in self.species):
            raise CanopyError(f"{where}.species = {self.species!r}: give a list of tree names or files")
        if not (math.isfinite(self.scale_jitter) and 0 <= self.scale_jitter < 1):
            raise CanopyError(f"{where}.scale_jitter = {self.scale_jitter}: use 0 <= jitter < 1")
        if not (isinstance(self.seed, int) and 0 <= self.seed <= MAX_SEED):
            raise CanopyError(f"{where}.seed = {self.seed!r}; use 0..{MAX_SEED}")
        for key in ("path_height", "path_clearance", "path_seconds"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0):
                raise CanopyError(f"{where}.{key} = {value}: must be > 0")
        return self


def poisson_disk(width: float, height: float, radius: float, *, seed: int, k: int = 30) -> np.ndarray:
    """Bridson's Poisson-disk samples (N, 2) in [0, width) x [0, height): no two closer than ``radius``,
    the domain filled (every point of it within 2 radius of a sample). ``k`` candidates per active
    sample; deterministic for ``seed``."""
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0xB1D5]))
    cell = radius / math.sqrt(2.0)
    nx, ny = int(math.ceil(width / cell)), int(math.ceil(height / cell))
    grid = -np.ones((ny, nx), dtype=np.int64)
    points: list[tuple[float, float]] = []

    def add(p):
        grid[int(p[1] / cell), int(p[0] / cell)] = len(points)
        points.append(p)

    add((rng.uniform(0, width), rng.uniform(0, height)))
    active = [0]
    r2 = radius * radius
    while active:
        a = int(rng.integers(len(active)))
        px, py = points[active[a]]
        rho = np.sqrt(rng.uniform(r2, 4.0 * r2, k))
        theta = rng.uniform(0.0, 2.0 * np.pi, k)
        found = False
        for cx, cy in zip(px + rho * np.cos(theta), py + rho * np.sin(theta)):
            if not (0.0 <= cx < width and 0.0 <= cy < height):
                continue
            gx, gy = int(cx / cell), int(cy / cell)
            ok = True
            for j in range(max(gy - 2, 0), min(gy + 3, ny)):
                for i in range(max(gx - 2, 0), min(gx + 3, nx)):
                    q = grid[j, i]
                    if q >= 0:
                        qx, qy = points[q]
                        if (qx - cx) ** 2 + (qy - cy) ** 2 < r2:
                            ok = False
                            break
                if not ok:
                    break
            if ok:
                add((float(cx), float(cy)))
                active.append(len(points) - 1)
                found = True
                break
        if not found:
            active[a] = active[-1]
            active.pop()
    return np.asarray(points, dtype=np.float64)


def _path_points(spec: ForestSpec, centre=(0.0, 0.0), samples: int = 65) -> np.ndarray:
    """The fly-through path in (x, z), (samples, 2): from 25 % of the side outside the forest's +z edge
    across to its -z edge, swinging sideways by 15 % of the side (one S period)."""
    side = spec.side
    t = np.linspace(0.0, 1.0, samples)
    z = (0.5 + 0.25) * side - t * (1.0 + 0.25) * side      # from outside +z to the -z edge
    x = 0.15 * side * np.sin(2.0 * np.pi * t)
    return np.stack([x + centre[0], z + centre[1]], axis=1)


def _distance_to_polyline(p: np.ndarray, line: np.ndarray) -> np.ndarray:
    a, b = line[:-1], line[1:]
    ab = b - a
    t = np.clip(np.einsum("pkd,kd->pk", p[:, None, :] - a[None], ab) / np.einsum("kd,kd->k", ab, ab), 0.0, 1.0)
    closest = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(p[:, None, :] - closest, axis=2).min(axis=1)


def forest_placements(spec: ForestSpec, *, ground=None) -> list[dict]:
    """The forest's trees: ``[{"tree", "position", "rotation_deg", "scale"}, ...]`` (``count`` of them).

    Poisson-disk samples over the square of :attr:`ForestSpec.side` centred on the origin, those in the
    path's lane dropped, then ``count`` drawn at random without replacement; species, rotation and scale
    from the same seeded generator; heights on ``ground`` (a :class:`scenes.ground.GroundSpec`) when
    given. A square that cannot hold ``count`` trees at that spacing is a :class:`CanopyError`."""
    spec.validate()
    side = spec.side
    pts = poisson_disk(side, side, spec.min_spacing, seed=spec.seed) - 0.5 * side
    keep = _distance_to_polyline(pts, _path_points(spec)) > spec.path_clearance
    pts = pts[keep]
    if len(pts) < spec.count:
        raise CanopyError(f"forest: {spec.count} trees at {spec.density:g}/ha with min_spacing {spec.min_spacing:g} m "
                          f"do not fit (the square holds {len(pts)}); lower density or min_spacing")
    rng = np.random.default_rng(np.random.SeedSequence([int(spec.seed), 0xF0E5]))
    chosen = np.sort(rng.choice(len(pts), size=spec.count, replace=False))
    pts = pts[chosen]
    species = rng.integers(len(spec.species), size=spec.count)
    rotation = rng.uniform(0.0, 360.0, spec.count)
    scale = 1.0 + rng.uniform(-spec.scale_jitter, spec.scale_jitter, spec.count)
    if ground is not None:
        from scenes.ground import ground_height

        y = ground_height(ground, pts[:, 0], pts[:, 1])
    else:
        y = np.zeros(spec.count)
    return [{"tree": spec.species[int(s)], "position": (float(p[0]), float(h), float(p[1])),
             "rotation_deg": float(r), "scale": float(c)} for p, h, s, r, c in zip(pts, y, species, rotation, scale)]


def fly_path(spec: ForestSpec, *, ground=None, keys: int = 9, fov_y_deg: float = 60.0) -> list[dict]:
    """``keys`` key frames (``canopy-camera-path`` keys: time, position, target, up, fov_y_deg) of the
    fly-through: evenly spaced in time over ``path_seconds`` along the S-curve, ``path_height`` above
    the ground, each looking 10 m ahead along the path (thesis section 6.4.1's forward camera path)."""
    line = _path_points(spec, samples=513)
    seg = np.linalg.norm(np.diff(line, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    out = []
    for i in range(keys):
        f = i / (keys - 1)
        at = f * s[-1]
        ahead = min(at + 10.0, s[-1] + 10.0)
        p = np.array([np.interp(at, s, line[:, 0]), np.interp(at, s, line[:, 1])])
        if ahead <= s[-1]:
            q = np.array([np.interp(ahead, s, line[:, 0]), np.interp(ahead, s, line[:, 1])])
        else:   # past the end: straight on along the last segment
            d = (line[-1] - line[-2]) / np.linalg.norm(line[-1] - line[-2])
            q = line[-1] + d * (ahead - s[-1])
        if ground is not None:
            from scenes.ground import ground_height

            hp, hq = (float(ground_height(ground, v[0], v[1])) for v in (p, q))
        else:
            hp = hq = 0.0
        out.append({"time": float(f * spec.path_seconds),
                    "position": [float(p[0]), hp + spec.path_height, float(p[1])],
                    "target": [float(q[0]), hq + spec.path_height, float(q[1])],
                    "up": [0.0, 1.0, 0.0], "fov_y_deg": float(fov_y_deg)})
    return out
