"""Tree definition parameters (a TOML file), after Weber & Penn 1995.

A tree definition names the parameters of Weber & Penn's recursive generator ("Creation and Rendering
of Realistic Trees", SIGGRAPH 1995), reduced to what the thesis assumes of an XFrog tree (Kusternig
2009, sections 5.3.2-5.3.4 and 6.2.1): exactly four hierarchy levels of separate tapered cylinders
(0 trunk, 1 main branches, 2 sub-branches, 3 twigs) and individual textured leaf quads on the twigs.

File layout (units: metres and degrees)::

    format_version = 1

    [tree]
    name = "tree-dense"
    description = "..."
    seed = 1                 # all randomness comes from numpy.random.default_rng(seed)
    shape = "spherical"      # Weber & Penn's Shape: how main-branch length varies up the trunk

    [[level]]                # exactly four tables, in order: trunk, main branches, sub-branches, twigs
    count = 1                # level 0: 1 (one trunk); level k: branches per parent of level k-1 (nBranches)
    length = 6.0             # level 0: metres; level k: ratio to the parent's length (nLength)
    ...

    [leaves]
    per_twig = 14            # leaves on every twig (Leaves)
    length = 0.10            # metres, petiole to tip (LeafScale)
    ...

:class:`LevelParams` and :class:`LeafParams` document every key. Loading checks types and ranges and
names the file and the key in its :class:`~scenes.errors.CanopyError`; unknown keys are errors too.
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from scenes.atomic import write_text
from scenes.errors import CanopyError

__all__ = ["LevelParams", "LeafParams", "TreeParams", "SHAPES", "LEVEL_NAMES", "FORMAT_VERSION",
           "load_tree_params", "save_tree_params", "tree_params_from_dict", "tree_params_to_dict"]

FORMAT_VERSION = 1

#: the four hierarchy levels (thesis section 5.3.4: "4 levels of hierarchy")
LEVEL_NAMES = ("trunk", "main branches", "sub-branches", "twigs")

#: Weber & Penn's Shape values (their Table 1, 0..7), by name
SHAPES = ("conical", "spherical", "hemispherical", "cylindrical", "tapered-cylindrical", "flame",
          "inverse-conical", "tend-flame")


@dataclass
class LevelParams:
    """One hierarchy level (Weber & Penn's per-level ``n...`` parameters).

    count : int
        Level 0: must be 1 (one trunk). Level k >= 1: branches grown on every parent of level k-1
        (W&P nBranches; here a fixed number per parent, so the totals are exact).
    length : float
        Level 0: trunk length in metres (W&P Scale). Level k: ratio to the parent's length (W&P nLength);
        level 1 is further scaled by the tree's ``shape`` (W&P ShapeRatio), deeper levels use
        W&P's ``length * (parent_length - 0.6 * offset)`` where ``offset`` is the attachment distance
        from the parent's base.
    length_var : float
        Relative random variation of the length: factor uniform in [1 - var, 1 + var] (W&P nLengthV).
    taper : float
        Tip radius = base radius * (1 - taper), linear along the branch; in [0, 1) so that the tip ring
        never collapses (W&P nTaper in [0, 1)).
    radius_ratio : float
        Level 0: trunk base radius / trunk length (W&P Ratio). Level k: base radius / the parent's
        radius at the attachment ring, in (0, 1].
    down_angle, down_angle_var : float
        Degrees between the parent's axis at the attachment ring and the child's initial direction
        (W&P nDownAngle, nDownAngleV: uniform +-var). Level 0: tilt of the trunk from +Y.
    rotate, rotate_var : float
        Degrees around the parent between successive children (W&P nRotate, nRotateV; 137.5 is the
        golden angle, thesis section 5.3.2). Level 0 ignores them.
    curve, curve_back, curve_var : float
        Degrees. ``curve``: total systematic bend over the branch, positive towards +Y (up), applied at
        the segment joints (W&P nCurve); with ``curve_back`` != 0 the first half bends by ``curve`` and
        the second half by ``curve_back`` (W&P nCurveBack). ``curve_var``: seeded random bends, every
        joint turns by uniform +-curve_var/segments about both axes across the branch (W&P nCurveV).
    segments : int
        Segments along the branch (W&P nCurveRes); branches of levels 0-2 need at least 2, because
        children start from interior rings.
    sides : int
        Vertices around each ring (at least 3); each ring has sides + 1 vertices (a UV seam).
    start : float
        Children of this level start at this fraction of the parent's length (W&P BaseSize for level
        1; level 0 ignores it). In [0, 1).
    """

    count: int = 1
    length: float = 1.0
    length_var: float = 0.0
    taper: float = 0.8
    radius_ratio: float = 0.5
    down_angle: float = 45.0
    down_angle_var: float = 0.0
    rotate: float = 137.5
    rotate_var: float = 0.0
    curve: float = 0.0
    curve_back: float = 0.0
    curve_var: float = 0.0
    segments: int = 4
    sides: int = 6
    start: float = 0.0


@dataclass
class LeafParams:
    """Leaves on the twigs (W&P Leaves, LeafScale, LeafScaleX; thesis section 6.2.1: textured quads).

    per_twig : int
        Leaves on every twig (>= 1), spread evenly from ``start`` to the twig's tip.
    length, width : float
        Leaf quad size in metres (petiole to tip, and across).
    size_var : float
        Relative random size variation: factor uniform in [1 - var, 1 + var] for both sides.
    angle, angle_var : float
        Degrees between the twig's axis and the leaf's axis (petiole to tip), uniform +-var.
    rotate, rotate_var : float
        Degrees around the twig between successive leaves.
    up : float
        In [0, 1]: how far the leaf normal turns from the twig-aligned orientation towards +Y
        (W&P's leaf orientation towards the light).
    twist_var : float
        Degrees, random rotation of the leaf about its own axis (uniform +-var).
    stalk : float
        Distance from the twig's surface to the petiole point, as a fraction of the leaf length
        (in [0, 0.9]): every petiole lies within one leaf length of its twig.
    start : float
        Fraction of the twig's length below which no leaves grow, in [0, 1).
    texture : str
        Leaf texture set (a species of :func:`scenes.textures.generate_leaf_textures`, e.g. "broadleaf").
    """

    per_twig: int = 10
    length: float = 0.1
    width: float = 0.07
    size_var: float = 0.0
    angle: float = 50.0
    angle_var: float = 0.0
    rotate: float = 137.5
    rotate_var: float = 0.0
    up: float = 0.5
    twist_var: float = 0.0
    stalk: float = 0.15
    start: float = 0.1
    texture: str = "broadleaf"


def _default_levels() -> list[LevelParams]:
    return [LevelParams(count=1, length=6.0, radius_ratio=0.03, down_angle=0.0, segments=12, sides=12),
            LevelParams(count=8, length=0.45, down_angle=60.0, segments=8, sides=8, start=0.35),
            LevelParams(count=8, length=0.5, down_angle=45.0, segments=4, sides=5, start=0.1),
            LevelParams(count=4, length=0.4, down_angle=45.0, segments=2, sides=3, start=0.1)]


@dataclass
class TreeParams:
    """A whole tree definition: four :class:`LevelParams`, the :class:`LeafParams` and the seed."""

    name: str = "tree"
    description: str = ""
    seed: int = 1
    shape: str = "spherical"
    levels: list[LevelParams] = field(default_factory=_default_levels)
    leaves: LeafParams = field(default_factory=LeafParams)

    def validate(self, where: str = "tree params") -> "TreeParams":
        """Check ranges; raise :class:`CanopyError` naming ``where`` and the offending key."""
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            raise CanopyError(f"{where}: [tree] key 'seed' = {self.seed!r}: must be an integer >= 0")
        if self.shape not in SHAPES:
            raise CanopyError(f"{where}: [tree] key 'shape' = {self.shape!r} is unknown; use one of {', '.join(SHAPES)}")
        if len(self.levels) != 4:
            raise CanopyError(f"{where}: {len(self.levels)} [[level]] tables; a tree needs exactly 4 "
                              f"({', '.join(LEVEL_NAMES)})")
        for k, lv in enumerate(self.levels):
            _check_level(lv, k, where)
        _check_leaves(self.leaves, where)
        from scenes.limits import MAX_SEED, check_memory

        if self.seed > MAX_SEED:
            raise CanopyError(f"{where}: [tree] key 'seed' = {self.seed}: must be at most {MAX_SEED} (32-bit)")
        counts = self.branch_counts
        vertices = sum(n * (lv.segments + 1) * (lv.sides + 1) for n, lv in zip(counts, self.levels))
        vertices += 4 * counts[-1] * self.leaves.per_twig
        # positions, normals, uvs, tangents and ids, the ground truth and the animation data of each vertex
        check_memory(256.0 * vertices, what=f"{where}: a tree of {counts[-1]} twigs and about {vertices:.3g} vertices",
                     fix="lower the [[level]] counts, segments, sides or [leaves] per_twig")
        return self

    @property
    def branch_counts(self) -> tuple[int, int, int, int]:
        """Branches per level (exact: every parent gets ``count`` children)."""
        counts, n = [], 1
        for k, lv in enumerate(self.levels):
            n = 1 if k == 0 else n * lv.count
            counts.append(n)
        return tuple(counts)  # type: ignore[return-value]


def _fail(where: str, table: str, key: str, value: Any, rule: str) -> CanopyError:
    return CanopyError(f"{where}: {table} key '{key}' = {value!r}: {rule}")


def _check_level(lv: LevelParams, k: int, where: str) -> None:
    table = f"[[level]] #{k} ({LEVEL_NAMES[k]})"

    def need(key: str, ok: bool, rule: str) -> None:
        if not ok:
            raise _fail(where, table, key, getattr(lv, key), rule)

    if k == 0:
        need("count", lv.count == 1, "the trunk level must have count = 1")
        need("length", lv.length > 0, "the trunk length (metres) must be > 0")
        need("radius_ratio", 0 < lv.radius_ratio <= 0.5, "trunk radius / length must lie in (0, 0.5]")
    else:
        need("count", lv.count >= 1, "must be an integer >= 1 (branches per parent)")
        need("length", lv.length > 0, "the length ratio to the parent must be > 0")
        need("radius_ratio", 0 < lv.radius_ratio <= 1, "the radius ratio to the parent must lie in (0, 1]")
    need("length_var", 0 <= lv.length_var < 1, "must lie in [0, 1)")
    need("taper", 0 <= lv.taper < 1, "must lie in [0, 1) (1 would collapse the tip ring)")
    need("down_angle", 0 <= lv.down_angle <= 180, "must lie in [0, 180] degrees")
    for key in ("down_angle_var", "rotate_var", "curve_var"):
        need(key, getattr(lv, key) >= 0, "must be >= 0 degrees")
    need("segments", lv.segments >= (2 if k < 3 else 1),
         "must be >= 2 for levels 0-2 (children start from interior rings) and >= 1 for twigs")
    need("sides", lv.sides >= 3, "must be >= 3")
    need("start", 0 <= lv.start < 1, "must lie in [0, 1)")


def _check_leaves(lp: LeafParams, where: str) -> None:
    def need(key: str, ok: bool, rule: str) -> None:
        if not ok:
            raise _fail(where, "[leaves]", key, getattr(lp, key), rule)

    need("per_twig", lp.per_twig >= 1, "must be an integer >= 1")
    need("length", lp.length > 0, "must be > 0 metres")
    need("width", lp.width > 0, "must be > 0 metres")
    need("size_var", 0 <= lp.size_var < 1, "must lie in [0, 1)")
    need("angle", 0 <= lp.angle <= 180, "must lie in [0, 180] degrees")
    for key in ("angle_var", "rotate_var", "twist_var"):
        need(key, getattr(lp, key) >= 0, "must be >= 0 degrees")
    need("up", 0 <= lp.up <= 1, "must lie in [0, 1]")
    need("stalk", 0 <= lp.stalk <= 0.9, "must lie in [0, 0.9] (fraction of the leaf length)")
    need("start", 0 <= lp.start < 1, "must lie in [0, 1)")
    need("texture", isinstance(lp.texture, str) and lp.texture != "", "must be a texture set name")


# --------------------------------------------------------------------------------------------------
# TOML

def _build(cls, data: Any, where: str, table: str):
    if not isinstance(data, dict):
        raise CanopyError(f"{where}: {table} must be a table, got {type(data).__name__}")
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise CanopyError(f"{where}: {table} has unknown key(s) {unknown}; known keys are {sorted(known)}")
    defaults = cls()
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        default = getattr(defaults, key)
        if isinstance(default, bool):
            ok = isinstance(value, bool)
            rule = "expected true or false"
        elif isinstance(default, int):
            ok = isinstance(value, int) and not isinstance(value, bool)
            rule = "expected an integer"
        elif isinstance(default, float):
            ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
            rule = "expected a finite number"
            value = float(value) if ok else value
        else:
            ok = isinstance(value, str)
            rule = "expected a string"
        if not ok:
            raise _fail(where, table, key, value, rule)
        kwargs[key] = value
    return cls(**kwargs)


def tree_params_from_dict(data: dict, *, where: str = "tree definition") -> TreeParams:
    """Build and validate :class:`TreeParams` from parsed TOML; errors name ``where`` and the key."""
    data = dict(data)
    version = data.pop("format_version", FORMAT_VERSION)
    if version != FORMAT_VERSION:
        raise CanopyError(f"{where}: format_version {version!r} is not supported (this Canopy reads {FORMAT_VERSION})")
    unknown = sorted(set(data) - {"tree", "level", "leaves"})
    if unknown:
        raise CanopyError(f"{where}: unknown section(s) {unknown}; known: ['format_version', 'leaves', 'level', 'tree']")
    header = data.get("tree", {})
    if not isinstance(header, dict):
        raise CanopyError(f"{where}: [tree] must be a table")
    allowed = {"name", "description", "seed", "shape"}
    bad = sorted(set(header) - allowed)
    if bad:
        raise CanopyError(f"{where}: [tree] has unknown key(s) {bad}; known keys are {sorted(allowed)}")
    for key in ("name", "description", "shape"):
        if key in header and not isinstance(header[key], str):
            raise _fail(where, "[tree]", key, header[key], "expected a string")
    seed = header.get("seed", 1)
    if not isinstance(seed, int) or isinstance(seed, bool):
        raise _fail(where, "[tree]", "seed", seed, "expected an integer >= 0")
    levels_raw = data.get("level")
    if not isinstance(levels_raw, list) or len(levels_raw) != 4:
        n = len(levels_raw) if isinstance(levels_raw, list) else 0
        raise CanopyError(f"{where}: {n} [[level]] tables; a tree needs exactly 4 ({', '.join(LEVEL_NAMES)})")
    levels = [_build(LevelParams, lv, where, f"[[level]] #{k} ({LEVEL_NAMES[k]})") for k, lv in enumerate(levels_raw)]
    leaves = _build(LeafParams, data.get("leaves", {}), where, "[leaves]")
    params = TreeParams(name=header.get("name", "tree"), description=header.get("description", ""), seed=seed,
                        shape=header.get("shape", "spherical"), levels=levels, leaves=leaves)
    return params.validate(where)


def tree_params_to_dict(params: TreeParams) -> dict:
    return {
        "format_version": FORMAT_VERSION,
        "tree": {"name": params.name, "description": params.description, "seed": params.seed,
                 "shape": params.shape},
        "level": [asdict(lv) for lv in params.levels],
        "leaves": asdict(params.leaves),
    }


def load_tree_params(path: str | os.PathLike) -> TreeParams:
    """Read a tree definition TOML file (see the module docstring)."""
    from scenes.tomlfile import read_toml

    data = read_toml(path, missing="no such tree definition file; pass a .toml path or use "
                                   "scenes.trees.definition_path(name)")
    return tree_params_from_dict(data, where=str(path))


def save_tree_params(params: TreeParams, path: str | os.PathLike) -> Path:
    """Write ``params`` as a tree definition TOML (atomically, with tomli_w)."""
    import tomli_w

    params.validate(str(path))
    return write_text(path, tomli_w.dumps(tree_params_to_dict(params)))
