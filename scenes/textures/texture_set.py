"""The leaf texture set: its maps, both sides, and the checks every set passes (conventions: :mod:`scenes.textures`).

Kusternig 2009, section 3.2 (Fig. 3.3/3.4): per side an albedo map with alpha, a tangent-space normal
map and a translucency map, and one thickness map shared by both sides.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from scenes.errors import CanopyError
from scenes.procedural import check_finite

__all__ = ["LeafSide", "LeafTextureSet", "ProceduralLeaf", "uv_rows", "MAP_NAMES"]

#: the seven maps of a set, in the order :meth:`LeafTextureSet.digest` hashes them
MAP_NAMES = ("albedo", "normal", "thickness", "translucency", "back_albedo", "back_normal", "back_translucency")
_MAX_THICKNESS_MM = 5.0  # anything thicker is a unit mistake (micrometres?), not a leaf
_NORMAL_TOLERANCE = 0.01


@dataclass(frozen=True)
class ProceduralLeaf:
    """What a procedural set was generated from (:func:`scenes.textures.generate_leaf_textures`)."""

    species: str
    seed: int
    resolution: int

    @property
    def name(self) -> str:
        """The set's name, ``species-sSEED-rRES``."""
        return f"{self.species}-s{self.seed}-r{self.resolution}"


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
    (procedural sets), else None; ``procedural`` is the :class:`ProceduralLeaf` a generated set came
    from (None for loaded sets). Both are metadata only (not stored in files, not part of :meth:`digest`).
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
    procedural: ProceduralLeaf | None = field(default=None)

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
        for key in MAP_NAMES:
            value = np.asarray(getattr(self, key))
            if value.shape != expected[key]:
                raise CanopyError(f"{where}: {name(key)} has shape {value.shape}, expected {expected[key]} "
                                  f"(all maps one size, same as the front albedo {h}x{w})")
            check_finite(value, f"{where}: {name(key)}")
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
        for key in MAP_NAMES:
            h.update(np.ascontiguousarray(getattr(self, key), dtype=np.float32).tobytes())
        return h.hexdigest()[:16]


def uv_rows(image: np.ndarray) -> np.ndarray:
    """Rows reordered so that row 0 is v = 0 (what OpenGL's ``texture()`` and Mitsuba expect)."""
    return np.ascontiguousarray(image[::-1])
