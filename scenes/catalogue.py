"""The scene catalogue: scenes by name, or a path to a scene TOML.

``leaf``
    One leaf quad in the xy-plane (front side +z, tip towards +y), a sun in front of it, a constant
    sky. Cameras: ``front-lit`` (on the sun's side: reflection), ``back-lit`` (behind the leaf, looking
    towards the sun through it: translucency, thesis section 1.2 and Fig. 3.10), ``grazing`` (front side
    at 65 degrees from the normal).
``branch``
    One twig of ``tree-dense`` with its leaves.
``tree-dense``, ``tree-sparse`` and their ``-ci`` levels of detail
    One generated tree (:mod:`scenes.trees`). Cameras ``far`` (the whole tree), ``near`` (the crown
    fills the frame) and ``inside`` (in the crown, looking up past the trunk), as in thesis Fig. 6.10.
    Bark (:data:`TREE_BARK`): the furrowed ``oak`` set on ``tree-dense``, the smooth ``beech`` set on
    ``tree-sparse``, so that the catalogue shows both (:mod:`scenes.bark`).
``grove`` or ``grove-N``
    An N x N grid (default 3) of ``tree-dense-ci`` instances with jittered position, rotation and scale
    (thesis section 6.4.1); the trees are instances of one tree, not copies.
``forest`` or ``forest-N``
    N trees (default 100) of both bundled species (their ``-ci`` levels of detail) in Poisson-disk
    placement on a forest-floor ground with gentle relief, and a fly-through path (:mod:`scenes.forest`).

The tree scenes, the grove and the forests stand on a textured ground (:mod:`scenes.ground`: a
``meadow`` patch of :data:`TREE_GROUND_SIZE` metres under the single trees); the ``leaf`` and ``branch``
scenes have none.

Every scene has a sun (direction and irradiance) and a sky description.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from scenes.errors import CanopyError
from scenes.forest import ForestSpec
from scenes.ground import GroundSpec, GroundTextureSpec
from scenes.scene import (BarkTextureSpec, Camera, LeafQuad, Scene, Sky, Sun, TextureSetSpec, TreeInstance, add_forest,
                          default_forest_ground, load_scene)

__all__ = ["scene_names", "get_scene", "register_scene", "scene_summary", "tree_scene", "grove", "TREE_BARK"]


@dataclass(frozen=True)
class _Entry:
    build: Callable[[], Scene]
    cameras: tuple[str, ...]
    description: str


_BUILDERS: dict[str, _Entry] = {}


def register_scene(name: str, *, cameras: tuple[str, ...], description: str):
    """Register the builder of catalogue scene ``name``; ``cameras`` and ``description`` are what
    :func:`scene_summary` reports without building the scene (so they must match what it builds)."""
    def deco(fn: Callable[[], Scene]) -> Callable[[], Scene]:
        _BUILDERS[name] = _Entry(fn, tuple(cameras), description)
        return fn

    return deco


def scene_summary(name: str) -> tuple[tuple[str, ...], str]:
    """``(camera names, description)`` of a catalogue scene, without building it (no tree is generated)."""
    if name not in _BUILDERS:
        raise CanopyError(f"unknown scene '{name}'; known scenes: {', '.join(scene_names())}")
    entry = _BUILDERS[name]
    return entry.cameras, entry.description


_LEAF_DESCRIPTION = "One broad leaf under a sun and a constant sky (front-lit, back-lit and grazing cameras)."


@register_scene("leaf", cameras=("front-lit", "back-lit", "grazing"), description=_LEAF_DESCRIPTION)
def _leaf() -> Scene:
    leaf = LeafQuad(petiole=(0.0, 0.0, 0.0), axis=(0.0, 1.0, 0.0), normal=(0.0, 0.0, 1.0), width=0.09, length=0.12)
    centre = (0.0, 0.06, 0.0)
    return Scene(
        name="leaf",
        description=_LEAF_DESCRIPTION,
        cameras={
            "front-lit": Camera(position=(0.05, 0.08, 0.32), target=centre, up=(0, 1, 0), fov_y_deg=27.0),
            "back-lit": Camera(position=(-0.04, 0.07, -0.32), target=centre, up=(0, 1, 0), fov_y_deg=27.0),
            "grazing": Camera(position=(0.29, 0.07, 0.135), target=centre, up=(0, 1, 0), fov_y_deg=27.0),
        },
        default_camera="front-lit",
        sun=Sun(direction=(0.35, 0.45, 0.82), irradiance=(3.0, 2.85, 2.6)),
        sky=Sky(model="constant", radiance=(0.12, 0.16, 0.24)),
        leaves=[leaf],
        leaf_textures=TextureSetSpec(procedural=True, species="broadleaf", seed=1, resolution=512),
    ).validate()


#: the bark texture set of each bundled tree (:class:`scenes.scene.BarkTextureSpec`: 512 x 512, four tiles
#: around every branch, so that a tile is about 28 cm on the trunk of tree-dense-ci, radius 18 cm)
TREE_BARK = {"tree-dense": "oak", "tree-dense-ci": "oak", "tree-sparse": "beech", "tree-sparse-ci": "beech"}


def _bark(tree: str) -> BarkTextureSpec:
    return BarkTextureSpec(procedural=True, species=TREE_BARK.get(tree, "oak"), seed=1, resolution=512, repeat=4)


def _tree_sun() -> Sun:
    """The sun of the tree scenes (a new object per scene: the viewer edits a scene's sun in place)."""
    return Sun(direction=(0.45, 0.8, 0.4), irradiance=(3.0, 2.85, 2.6))


def _tree_sky() -> Sky:
    """The thesis lights its trees with the Preetham sky at turbidity 3 (section 6.3.5), rescaled so that
    the coupled sun gives about 3 W m^-2 per channel, the leaf scene's sun (a new object per scene)."""
    return Sky(model="preetham", turbidity=3.0, scale=0.025)


_TREE_CAMERAS = ("far", "near", "inside")
_ONE_TREE_CAMERAS = _TREE_CAMERAS + ("ground-shadow",)


def _tree_cameras(lo: np.ndarray, hi: np.ndarray, *, width: int = 512, height: int = 512) -> dict[str, Camera]:
    """``far``, ``near`` and ``inside`` cameras for a tree with bounds ``lo``..``hi`` (thesis Fig. 6.10)."""
    centre = 0.5 * (lo + hi)
    size = hi - lo
    radius = 0.5 * float(max(size[0], size[2]))
    height_m = float(size[1])
    fov = 40.0
    dist = 0.5 * 1.15 * max(height_m, 2 * radius) / np.tan(np.radians(fov / 2))
    far_pos = centre + np.array([0.35, 0.1, 1.0]) / np.linalg.norm([0.35, 0.1, 1.0]) * dist
    crown = np.array([centre[0], lo[1] + 0.65 * height_m, centre[2]])
    near_pos = crown + np.array([0.3, -0.05, 1.0]) / np.linalg.norm([0.3, -0.05, 1.0]) * (radius * 1.6)
    inside_pos = np.array([centre[0] + 0.25 * radius, lo[1] + 0.45 * height_m, centre[2] + 0.3 * radius])
    def cam(pos, target, fov_y):
        return Camera(position=tuple(map(float, pos)), target=tuple(map(float, target)), up=(0.0, 1.0, 0.0),
                      fov_y_deg=fov_y, width=width, height=height)
    return {"far": cam(far_pos, centre, fov), "near": cam(near_pos, crown, 50.0),
            "inside": cam(inside_pos, inside_pos + np.array([-0.3, 1.0, -0.2]), 75.0)}


#: side (metres) of the meadow under each bundled single tree: from the tree cameras its edge lies within
#: a tenth of a degree of the horizon (the ground beyond is the Preetham sky's black lower half in both renderers)
TREE_GROUND_SIZE = 4000.0


def tree_ground(size: float = TREE_GROUND_SIZE, *, cells: int = 96, grading: float = 8.0) -> GroundSpec:
    """The bundled tree scenes' ground: a flat ``meadow`` patch centred on the tree (:mod:`scenes.ground`),
    its grid graded from about 0.2 m cells under the tree to 330 m at the edge (4 km away the edge lies
    0.1 degrees below the horizon from the tree cameras)."""
    return GroundSpec(size=size, cells=cells, grading=grading,
                      texture=GroundTextureSpec(species="meadow", seed=1, resolution=512))


def ground_shadow_camera(lo: np.ndarray, hi: np.ndarray, sun: Sun, *, width: int = 512, height: int = 512) -> Camera:
    """The ``ground-shadow`` camera of a tree with bounds ``lo``..``hi``: it looks down at 35 degrees onto the
    ground where the crown's shadow falls (the crown centre projected along the sun onto y = 0), from the
    side away from the tree, so that the ground in front of it is not hidden by the crown (thesis section
    6.3.4: the leaves' shadows on the ground)."""
    centre = 0.5 * (lo + hi)
    crown = np.array([centre[0], lo[1] + 0.65 * (hi[1] - lo[1]), centre[2]])
    s = sun.unit_direction()
    shadow = crown - s * (crown[1] / s[1])            # where the ray from the crown centre meets y = 0
    away = np.array([shadow[0] - centre[0], 0.0, shadow[2] - centre[2]])
    away /= max(np.linalg.norm(away), 1e-9)
    radius = 0.5 * float(max(hi[0] - lo[0], hi[2] - lo[2]))
    dist = 2.2 * radius + 2.0
    position = shadow + away * dist * np.cos(np.radians(35.0)) + np.array([0.0, dist * np.sin(np.radians(35.0)), 0.0])
    return Camera(position=tuple(map(float, position)), target=tuple(map(float, shadow)), up=(0.0, 1.0, 0.0),
                  fov_y_deg=50.0, width=width, height=height)


def _tree_description(tree: str) -> str:
    return f"One generated tree ({tree}) on a meadow under the Preetham sky."


def tree_scene(tree: str, *, name: str | None = None, description: str = "") -> Scene:
    """The catalogue scene of one generated tree (:func:`scenes.assets.load_tree`): the sun, the sky,
    the ``far``, ``near`` and ``inside`` cameras and the bark of the bundled tree scenes."""
    from scenes.assets import load_tree

    asset = load_tree(tree)
    lo, hi = asset.bbox()
    cameras = _tree_cameras(lo, hi)
    sun = _tree_sun()
    cameras["ground-shadow"] = ground_shadow_camera(lo, hi, sun)
    return Scene(name=name or tree, description=description or _tree_description(tree),
                 cameras=cameras, default_camera="far", sun=sun, sky=_tree_sky(),
                 trees=[TreeInstance(tree=tree)], bark_textures=_bark(tree), ground=tree_ground(),
                 leaf_textures=TextureSetSpec(procedural=True, species=asset.leaf_texture, seed=1, resolution=1024)).validate()


for _tree in ("tree-dense", "tree-sparse", "tree-dense-ci", "tree-sparse-ci"):
    register_scene(_tree, cameras=_ONE_TREE_CAMERAS, description=_tree_description(_tree))(
        lambda _tree=_tree: tree_scene(_tree))


@register_scene("branch", cameras=("front", "below"), description="One twig of tree-dense with its leaves.")
def _branch() -> Scene:
    from scenes.assets import load_tree, subtree

    full = load_tree("tree-dense")
    twigs = np.flatnonzero(full.truth.level == 3)
    twig = int(twigs[len(twigs) // 2])
    asset = subtree(full, twig)
    lo, hi = asset.bbox()
    # move the twig to the origin so the camera frames it
    centre = 0.5 * (lo + hi)
    inst = TreeInstance(tree="tree-dense", position=tuple(float(-c) for c in centre), subtree=twig)
    size = float(np.max(hi - lo))
    d = 0.5 * 1.3 * size / np.tan(np.radians(20.0))
    cams = {"front": Camera(position=(0.0, 0.15 * d, d), target=(0.0, 0.0, 0.0), fov_y_deg=40.0, width=512, height=512),
            "below": Camera(position=(0.1 * d, -0.9 * d, 0.45 * d), target=(0.0, 0.0, 0.0), fov_y_deg=40.0,
                            width=512, height=512)}
    return Scene(name="branch", description=f"Twig {twig} of tree-dense with its leaves.", cameras=cams,
                 default_camera="front", sun=_tree_sun(), sky=_tree_sky(), trees=[inst], bark_textures=_bark("tree-dense"),
                 leaf_textures=TextureSetSpec(procedural=True, species=full.leaf_texture, seed=1, resolution=1024)).validate()


def grove(n: int = 3, *, tree: str = "tree-dense-ci", seed: int = 6041, spacing: float | None = None) -> Scene:
    """An ``n`` x ``n`` grid of ``tree`` instances, jittered in position (up to 25 % of the spacing),
    rotation (uniform) and scale (0.8-1.2), from ``seed`` (thesis section 6.4.1)."""
    from scenes.assets import load_tree

    if not 1 <= n <= 64:
        raise CanopyError(f"grove size {n}: use 1 to 64 trees per side")
    lo, hi = load_tree(tree).bbox()
    spacing = spacing or 1.1 * float(max(hi[0] - lo[0], hi[2] - lo[2]))
    rng = np.random.default_rng(np.random.SeedSequence([seed, n]))
    trees = []
    offset = 0.5 * (n - 1) * spacing
    for i in range(n):
        for j in range(n):
            jitter = rng.uniform(-0.25, 0.25, 2) * spacing
            trees.append(TreeInstance(tree=tree, position=(float(i * spacing - offset + jitter[0]), 0.0,
                                                           float(j * spacing - offset + jitter[1])),
                                      rotation_deg=float(rng.uniform(0.0, 360.0)), scale=float(rng.uniform(0.8, 1.2))))
    extent = n * spacing
    h = float(hi[1] - lo[1])
    glo, ghi = np.array([-0.5 * extent, 0.0, -0.5 * extent]), np.array([0.5 * extent, 1.2 * h, 0.5 * extent])
    return Scene(name=f"grove-{n}", description=f"A {n} x {n} grid of {tree} instances (jittered, seed {seed}).",
                 cameras=_tree_cameras(glo, ghi), default_camera="far", sun=_tree_sun(), sky=_tree_sky(), trees=trees,
                 bark_textures=_bark(tree), ground=tree_ground(max(TREE_GROUND_SIZE, 3.0 * extent)),
                 leaf_textures=TextureSetSpec(procedural=True, species="broadleaf", seed=1, resolution=1024)).validate()


register_scene("grove", cameras=_TREE_CAMERAS,
               description="grove or grove-N: an N x N grid of tree instances (default 3)")(lambda: grove(3))


def forest(n: int = 100, *, seed: int = 1) -> Scene:
    """``n`` trees of both bundled species (:data:`scenes.forest.FOREST_SPECIES`) on a forest floor, with
    the fly-through cameras (:func:`scenes.scene.add_forest`); one oak bark set for all trees (a scene
    holds one bark texture set)."""
    if not 1 <= n <= 100_000:
        raise CanopyError(f"forest size {n}: use 1 to 100000 trees")
    spec = ForestSpec(count=n, seed=seed).validate()
    scene = Scene(name=f"forest-{n}", description=f"{n} trees of tree-dense-ci and tree-sparse-ci in Poisson-disk "
                  f"placement ({spec.density:g}/ha, at least {spec.min_spacing:g} m apart, seed {seed}) on a "
                  f"forest floor, with a fly-through path.",
                  cameras={}, default_camera="fly-start", sun=_tree_sun(), sky=_tree_sky(),
                  bark_textures=_bark("tree-dense-ci"), ground=default_forest_ground(spec),
                  leaf_textures=TextureSetSpec(procedural=True, species="broadleaf", seed=1, resolution=1024))
    return add_forest(scene, spec).validate()


register_scene("forest", cameras=("overview", "fly-start", "fly-inside"),
               description="forest or forest-N: N trees of both species, Poisson-disk placed on a forest floor "
                           "(default 100)")(lambda: forest(100))


def scene_names() -> list[str]:
    return sorted(_BUILDERS)


def get_scene(name_or_path: str) -> Scene:
    """A catalogue scene by name (``grove-N`` for any N), or a scene loaded from a ``.toml`` path."""
    if name_or_path in _BUILDERS:
        return _BUILDERS[name_or_path].build()
    m = re.fullmatch(r"grove-(\d+)", name_or_path)
    if m:
        return grove(int(m.group(1)))
    m = re.fullmatch(r"forest-(\d+)", name_or_path)
    if m:
        return forest(int(m.group(1)))
    if name_or_path.endswith(".toml") or Path(name_or_path).exists():
        return load_scene(name_or_path)
    raise CanopyError(f"unknown scene '{name_or_path}'; known scenes: {', '.join(scene_names())} "
                      f"(or pass a path to a scene .toml)")
