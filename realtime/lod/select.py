"""Choosing a level of detail per instance and frame: projected size, hysteresis, a cross-fade band.

* **Projected size** (pixels): the diameter of the instance's bounding sphere on screen,
  ``2 r / d * (H / 2) / tan(fov_y / 2)`` for a sphere of radius ``r`` at distance ``d`` (the sphere's
  angular size under a pinhole camera, small-angle form); infinite inside the sphere.
* **Levels**: ``switch_px[k]`` is the size below which level ``k + 1`` replaces level ``k``
  (decreasing sizes). Without history an instance gets the number of switch sizes it is below.
* **Hysteresis** ``h``: an instance at level ``k`` only goes coarser below ``switch_px[k] (1 - h)`` and
  only finer above ``switch_px[k - 1] (1 + h)``, so a camera resting on a switch size does not flip
  the level every frame.
* **Cross-fade**: over the band ``[switch_px[k] (1 - band), switch_px[k] (1 + band)]`` an instance is
  drawn at ``k`` and ``k + 1`` with complementary dither masks; ``fade`` is the coverage of the coarser
  level, falling linearly in size from 1 at the bottom of the band to 0 at its top. What is drawn is a
  continuous function of the size alone, so nothing pops; the hysteresis levels (``band`` >
  ``hysteresis``, so they only change inside a band, where both levels are drawn anyway) are the one
  discrete choice per instance: the shadow pass's level and the report's.

References
----------
Kusternig, A. (2009). Real-Time Rendering of Dynamic Vegetation. Diploma thesis, TU Wien, section 7.2
    (smooth blending between levels without popping).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scenes.errors import CanopyError

__all__ = ["LodSelection", "projected_size_px", "select_levels", "fade_weights", "LodSelector"]


def projected_size_px(centres: np.ndarray, radii: np.ndarray, camera_position, *, fov_y_deg: float,
                      height_px: int) -> np.ndarray:
    """On-screen diameter (pixels) of spheres ``centres`` (N, 3) / ``radii`` (N,), metres (module docstring)."""
    d = np.linalg.norm(np.asarray(centres, np.float64) - np.asarray(camera_position, np.float64), axis=1)
    r = np.asarray(radii, np.float64)
    focal = 0.5 * float(height_px) / np.tan(np.radians(0.5 * float(fov_y_deg)))
    with np.errstate(divide="ignore"):
        return np.where(d > r, 2.0 * r / np.maximum(d, 1e-12) * focal, np.inf)


def _check_switch(switch_px) -> np.ndarray:
    s = np.asarray(switch_px, np.float64)
    if s.ndim != 1 or np.any(s <= 0) or np.any(np.diff(s) >= 0):
        raise CanopyError(f"LOD switch sizes {list(switch_px)}: positive pixel sizes, strictly decreasing")
    return s


def select_levels(sizes: np.ndarray, switch_px, *, hysteresis: float = 0.1,
                  previous: np.ndarray | None = None) -> np.ndarray:
    """Level (0 = full) per instance from its projected size (module docstring); ``previous``: last
    frame's levels (None: no history)."""
    s = _check_switch(switch_px)
    if not 0.0 <= hysteresis < 1.0:
        raise CanopyError(f"LOD hysteresis {hysteresis}: use a fraction in [0, 1)")
    return _select_levels(np.asarray(sizes, np.float64), s, hysteresis, previous)


def _select_levels(sizes: np.ndarray, s: np.ndarray, hysteresis: float, previous) -> np.ndarray:
    """:func:`select_levels` of checked inputs (the per-frame path of :class:`LodSelector`)."""
    if previous is None:
        return np.sum(sizes[:, None] < s[None, :], axis=1).astype(np.int32)
    coarse = np.sum(sizes[:, None] < s[None, :] * (1.0 - hysteresis), axis=1)   # the fewest switches passed
    fine = np.sum(sizes[:, None] < s[None, :] * (1.0 + hysteresis), axis=1)     # the most
    return np.clip(np.asarray(previous), coarse, fine).astype(np.int32)


def fade_weights(sizes: np.ndarray, switch_px, *, band: float = 0.2) -> tuple[np.ndarray, np.ndarray]:
    """``(fine, fade)`` per instance: it is drawn at level ``fine`` with coverage ``1 - fade`` and at
    ``fine + 1`` with coverage ``fade`` (module docstring); ``fade`` is 0 outside every band."""
    s = _check_switch(switch_px)
    if not 0.0 < band < 1.0:
        raise CanopyError(f"LOD fade band {band}: use a fraction in (0, 1) of the switch size")
    if np.any(s[1:] * (1.0 + band) >= s[:-1] * (1.0 - band)):
        raise CanopyError(f"LOD switch sizes {s.tolist()} with fade band {band}: the bands overlap; "
                          f"space the sizes further apart or narrow the band")
    return _fade_weights(np.asarray(sizes, np.float64), s, band)


def _fade_weights(sizes: np.ndarray, s: np.ndarray, band: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`fade_weights` of checked inputs (the per-frame path of :class:`LodSelector`)."""
    fine = np.sum(sizes[:, None] < s[None, :] * (1.0 + band), axis=1)   # levels whose band top is above the size
    fade = np.zeros(len(sizes))
    inband = fine > 0
    k = np.maximum(fine - 1, 0)
    b = s[k]
    t = np.clip((b * (1.0 + band) - sizes) / (2.0 * band * b), 0.0, 1.0)
    fade[inband] = t[inband]
    fine = np.where(inband, k, fine)
    # below the band's bottom the instance is fully the coarser level
    done = inband & (fade >= 1.0)
    fine[done] += 1
    fade[done] = 0.0
    return fine.astype(np.int32), fade


@dataclass
class LodSelection:
    """One frame's choice per instance: ``levels`` (hysteresis), ``fine`` and ``fade`` (what is drawn:
    ``fine`` at coverage ``1 - fade``, ``fine + 1`` at ``fade``)."""

    levels: np.ndarray
    fine: np.ndarray
    fade: np.ndarray

    def draws(self, n_levels: int) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per level: (instance indices, coverage of that level) for instanced draws; an instance in a
        cross-fade appears under both its levels, with coverages summing to 1."""
        return [(idx, cov) for idx, cov, _ in self.level_draws(n_levels)]

    def level_draws(self, n_levels: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Per level: (instance indices, coverages, own) as :meth:`draws`, ``own`` True where the level is
        the instance's ``fine`` one (False: the coarser level fading in). Within a level the instances
        at their own level come first, then those fading in, each in index order. One stable sort by
        level for all of them (the per-frame path: no loop over levels of array work)."""
        n = len(self.fine)
        incoming = np.flatnonzero(self.fade > 0.0)
        idx = np.concatenate([np.arange(n, dtype=np.int64), incoming])
        level = np.concatenate([self.fine, self.fine[incoming] + 1])
        cov = np.concatenate([1.0 - self.fade, self.fade[incoming]])
        own = np.arange(len(idx)) < n
        order = np.argsort(level, kind="stable")
        bounds = np.searchsorted(level[order], np.arange(n_levels + 1), side="left")
        idx, cov, own = idx[order], cov[order], own[order]
        return [(idx[a:b], cov[a:b], own[a:b]) for a, b in zip(bounds[:-1], bounds[1:])]

    def shadow_levels(self, offset: int, n_levels: int) -> np.ndarray:
        """The level each instance's shadow caster draws: ``offset`` coarser than its level."""
        return np.minimum(self.levels + int(offset), n_levels - 1).astype(np.int32)


class LodSelector:
    """Per-frame level choice for a fixed set of instances (bounding spheres in world space)."""

    def __init__(self, centres: np.ndarray, radii: np.ndarray, switch_px, *, hysteresis: float = 0.1,
                 band: float = 0.2) -> None:
        self.centres = np.asarray(centres, np.float64).reshape(-1, 3)
        self.radii = np.asarray(radii, np.float64).reshape(-1)
        self.switch_px = _check_switch(switch_px)
        if not 0.0 <= hysteresis < band:
            raise CanopyError(f"LOD hysteresis {hysteresis}: use a fraction in [0, band = {band})")
        self.hysteresis, self.band = float(hysteresis), float(band)
        fade_weights(np.zeros(0), self.switch_px, band=self.band)   # the bands must not overlap
        self.levels: np.ndarray | None = None

    @property
    def n_levels(self) -> int:
        return len(self.switch_px) + 1

    def update(self, camera, *, height_px: int) -> LodSelection:
        sizes = projected_size_px(self.centres, self.radii, camera.position, fov_y_deg=camera.fov_y_deg,
                                  height_px=height_px)
        # checked once in __init__: the per-frame path skips the checks
        self.levels = _select_levels(sizes, self.switch_px, self.hysteresis, self.levels)
        fine, fade = _fade_weights(sizes, self.switch_px, self.band)
        return LodSelection(self.levels.copy(), fine, fade)
