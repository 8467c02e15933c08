"""Per-vertex RGB ambient occlusion that lets light through leaves, with multiple bounces.

Kusternig 2009, section 3.4.1 ("Ambient Occlusion") and section 6.2.3 (the GUPRT tool): a constant
sky, ray casts over the hemisphere of every vertex, leaves that do not block a ray but modulate it by
their translucency colour (so AO colours are RGB and turn "greener and darker with each passed layer",
Fig. 3.9), and multi-bounce AO that evaluates the AO again where a ray hits something. Vertices are
the sample points (the tree mesh is dense enough, section 6.2.3); renderers interpolate the colours
linearly over the triangles.

What the AO colour means
------------------------
For a vertex x with unit normal n, under a sky of constant radiance L_sky and nothing else lit::

    AO(x) = E(x) / E_sky,     E(x) = integral over the hemisphere H(n) of L(x, w) (n . w) dw,
                              E_sky = pi * L_sky  (the irradiance of the unoccluded sky),

per RGB channel, i.e. the fraction of the open sky's irradiance that reaches x. ``L(x, w)`` is what
arrives along the ray from x in direction w, in units of L_sky (:func:`bake_ao_detail` gives the
estimator):

* a ray that escapes brings ``T`` (1 if it crossed nothing);
* a ray that meets a leaf texel with alpha < 0.5 (an alpha-tested hole) continues unattenuated;
* a ray that meets a leaf texel with alpha >= 0.5 continues through the leaf, its throughput ``T``
  multiplied by the leaf's diffuse transmittance colour there (the ``translucency`` map of the side
  facing x: ``translucency`` when the ray meets the front face, ``back_translucency`` the back face,
  since the light leaves the leaf on that side). Light arriving from behind a leaf therefore comes
  through it "in a straight line", attenuated: the thesis's modulated continuation, which is exact for
  the leaf's transmitted radiance when the irradiance behind the leaf is the same in all directions
  and an approximation otherwise;
* for ``bounces > 1`` every surface met also reflects: a leaf texel (alpha >= 0.5) adds
  ``T * albedo * AO_prev(y, side facing x)`` and a branch adds ``T * bark_albedo * AO_prev(y)``, where
  ``AO_prev(y)`` is the previous bounce's AO interpolated at the hit point y from the hit triangle's
  three vertices with the hit's barycentric coordinates (Lambertian surfaces: radiance =
  albedo * E / pi = albedo * AO * L_sky);
* a branch stops the ray; so does a ray after ``max_crossings`` leaf crossings or once every channel
  of ``T`` is below ``min_throughput`` (what it would still have brought is dropped: at most
  ``min_throughput`` per ray).

With bounces = 1 this is the classic translucent AO (the sky visibility through the leaves). The result
lies in [0, 1] per channel for albedo + translucency <= 1 (the texture sets' invariant).

Leaves are two-sided, branches one-sided. A leaf vertex gets two AO colours, one per hemisphere
(``AOBake.leaves_front``: around +n, the front side's irradiance; ``leaves_back``: around -n), each
from ``rays // 2`` rays; the bounce uses the one of the side a ray meets. The single colour per leaf
vertex that the thesis's leaf shader uses (and :func:`bake_ao` returns) is their mean, the fraction of
the full-sphere sky irradiance ``2 pi L_sky`` that reaches the leaf from both sides: a leaf alone under
the sky has AO 1, a leaf inside a closed box 0.

Multi-bounce scheme (Jacobi iteration)
--------------------------------------
Bounce 1 computes ``AO_1 = S`` (the sky term above, no reflection). Bounce k + 1 traces the very same
rays again (same seed, same directions) and computes ``AO_{k+1} = S + R[AO_k]``, where ``R[A]`` sums
over each ray's surfaces the throughput before the surface times its albedo times A interpolated at
the hit. With one fixed set of rays, R is one linear operator, so ``AO_n = sum_{j<n} R^j S``: the
Neumann series of the radiosity-like equation ``AO = S + R AO`` truncated after n - 1 inter-reflections;
``AO_n`` never decreases with n and converges to the full solution.

Sampling
--------
Per vertex and hemisphere, ``m`` directions from a 2-D Hammersley set (``(j + 1/2) / m``, the base-2
radical inverse of j), randomised per vertex (a toroidal shift of the first coordinate and a random
digital scramble of the second, from ``seed``) and mapped to the cosine-weighted hemisphere
(``mi.warp.square_to_cosine_hemisphere``) around the vertex normal: the cosine factor is in the
sampling, so the estimator is the plain mean of the rays' ``L``. Deterministic for a seed (the
directions depend on the seed, the vertex and the ray index only, not on chunking or threads).

Implementation
--------------
One Mitsuba scene with two meshes (branches and leaves, told apart through ``pi.shape``); rays from
all vertices x all their directions, in chunks of about ``chunk_rays``, each traced by one Dr.Jit
kernel: a symbolic ``dr.while_loop`` over leaf crossings around ``scene.ray_intersect_preliminary``.
The hit's texture coordinates are interpolated from the hit triangle's vertex UVs with the hit's
barycentrics (what ``si.uv`` of the full SurfaceInteraction computes, without its other work), the
texture lookup is nearest-texel with clamped coordinates, in :func:`scenes.textures.uv_rows` order
(row 0 is v = 0).

References
----------
* Kusternig 2009, diploma thesis (the project's specification, ../shared/seed), sections 3.4.1
  (multi-bounce, translucent, RGB, per-vertex AO) and 6.2.3 (GUPRT AO processing).
* Zhukov, S., Iones, A., Kronin, G. (1998). An ambient light illumination model. Rendering
  Techniques '98 (obscurances, the origin of ambient occlusion).
* Cranley, R., Patterson, T. N. L. (1976). Randomization of number theoretic methods for multiple
  integration. SIAM J. Numer. Anal. 13(6) (the random shift).
* Kollig, T., Keller, A. (2002). Efficient multidimensional sampling. Computer Graphics Forum 21(3)
  (randomised Hammersley points, random digital scrambling).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from scenes.errors import CanopyError
from scenes.mesh import Mesh
from scenes.textures import LeafTextureSet, uv_rows

__all__ = ["AOBake", "BARK_ALBEDO", "bake_ao", "bake_ao_detail"]

#: linear diffuse reflectance of bark for the inter-reflection when the caller names none (grey-brown);
#: the renderers pass the scene's bark albedo map mean, scenes.scene.Scene.bark_reflectance()
BARK_ALBEDO = (0.20, 0.15, 0.11)

#: Mitsuba's math::RayEpsilon<float> (1500 * 2^-24): rays start (1 + max|p|) * this off the surface
_RAY_EPSILON = 1500.0 * 2.0 ** -24

_ALPHA_CUTOFF = 0.5


@dataclass
class AOBake:
    """The result of :func:`bake_ao_detail`: RGB AO per vertex (see the module docstring).

    branches: (Nb, 3) float32; leaves_front / leaves_back: (Nl, 3) float32, the leaf vertices'
    hemispheres around +n / -n; ``leaves`` is their mean, the single colour the leaf shader uses.
    """

    branches: np.ndarray
    leaves_front: np.ndarray
    leaves_back: np.ndarray
    rays: int
    bounces: int
    seed: int
    #: (Ng, 3) the ground vertices' AO (around their +n), empty without a ground
    ground: np.ndarray | None = None

    @property
    def leaves(self) -> np.ndarray:
        return (0.5 * (self.leaves_front + self.leaves_back)).astype(np.float32)


def bake_ao(branches: Mesh, leaves: Mesh, textures: LeafTextureSet | None, *, rays: int = 128,
            bounces: int = 2, seed: int = 0, bark_albedo=BARK_ALBEDO, max_crossings: int = 32,
            min_throughput: float = 1e-3, chunk_rays: int = 1 << 21,
            progress: Callable[[int, int], None] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Per-vertex RGB ambient occlusion of a tree: ``(ao_branches (Nb, 3), ao_leaves (Nl, 3))``.

    The AO colour is the fraction of a constant sky's irradiance that reaches the vertex, through
    leaves and (``bounces > 1``) by inter-reflection off leaves and bark; a leaf vertex's colour is the
    mean of its two hemispheres. See the module docstring for the definition, the multi-bounce scheme
    and the sampling, and :func:`bake_ao_detail` for the arguments.

    Needs a vectorised Mitsuba variant already set (``scenes.mitsuba_variant.activate_variant()``).
    """
    result = bake_ao_detail(branches, leaves, textures, rays=rays, bounces=bounces, seed=seed,
                            bark_albedo=bark_albedo, max_crossings=max_crossings,
                            min_throughput=min_throughput, chunk_rays=chunk_rays, progress=progress)
    return result.branches, result.leaves


def bake_ao_detail(branches: Mesh, leaves: Mesh, textures: LeafTextureSet | None, *, rays: int = 128,
                   bounces: int = 2, seed: int = 0, bark_albedo=BARK_ALBEDO, max_crossings: int = 32,
                   min_throughput: float = 1e-3, chunk_rays: int = 1 << 21,
                   progress: Callable[[int, int], None] | None = None,
                   leaf_albedo_scale: float = 1.0, ground: Mesh | None = None, ground_albedo=(0.0, 0.0, 0.0)) -> AOBake:
    """The AO bake with both leaf hemispheres kept apart (:class:`AOBake`).

    branches, leaves: the tree's meshes (either may have no triangles); object space, metres.
    textures: the leaves' texture set (albedo RGBA, alpha = mask; translucency RGB; both sides);
        may be None only when there are no leaves.
    rays: rays per vertex (branch vertices: all around +n; leaf vertices: ``rays // 2`` per side, at
        least 1).
    bounces: 1 = sky visibility through the leaves; n = n - 1 inter-reflections (module docstring).
    seed: the sampling seed (results are identical for equal seeds).
    bark_albedo: RGB (or one float) diffuse reflectance of the branches, each channel in [0, 1).
    leaf_albedo_scale: factor on the leaf albedo the bounces reflect (>= 0; 1 = the texture set's;
        ``realtime.params.ShadingParams.ao_leaf_albedo_scale``).
    ground: the ground under the tree (:func:`scenes.ground.ground_mesh`, in the tree's object space) or
        None: an opaque one-sided occluder that, for ``bounces > 1``, reflects like the branches with the
        Lambertian ``ground_albedo`` (RGB in [0, 1)): a ray that meets it adds ``T * ground_albedo *
        AO_prev(ground)``. Its vertices are ray origins too (around +n), so :attr:`AOBake.ground` is the
        ground's own AO under the tree, the term the real-time ground is lit with. Without a ground, rays
        into the lower hemisphere escape to the sky as before.
    max_crossings: leaf surfaces a ray may meet before it is dropped.
    min_throughput: a ray whose transmitted fraction is below this in every channel is dropped.
    chunk_rays: rays per Dr.Jit kernel launch (memory: about 100 bytes per ray).
    progress: called as ``progress(done, total)`` after every chunk, counting rays over all bounces.
    """
    mi, dr = _require_variant()
    rays, bounces, max_crossings = _positive_int("rays", rays), _positive_int("bounces", bounces), \
        _positive_int("max_crossings", max_crossings)
    chunk_rays = _positive_int("chunk_rays", chunk_rays)
    if int(seed) != seed or seed < 0:
        raise CanopyError(f"AO bake: seed {seed!r} must be a non-negative integer")
    bark = np.broadcast_to(np.asarray(bark_albedo, dtype=np.float64), (3,)).copy()
    if not np.all((bark >= 0.0) & (bark < 1.0)):
        raise CanopyError(f"AO bake: bark_albedo {tuple(bark)} must lie in [0, 1) per channel")
    if not (0.0 <= float(leaf_albedo_scale) and math.isfinite(float(leaf_albedo_scale))):
        raise CanopyError(f"AO bake: leaf_albedo_scale {leaf_albedo_scale} must be a finite number >= 0")
    if not 0.0 <= float(min_throughput) < 1.0:
        raise CanopyError(f"AO bake: min_throughput {min_throughput} must lie in [0, 1)")

    g_albedo = np.broadcast_to(np.asarray(ground_albedo, dtype=np.float64), (3,)).copy()
    if not np.all((g_albedo >= 0.0) & (g_albedo < 1.0)):
        raise CanopyError(f"AO bake: ground_albedo {tuple(g_albedo)} must lie in [0, 1) per channel")
    have_g = ground is not None and ground.vertex_count > 0 and ground.triangle_count > 0
    ng = ground.vertex_count if have_g else 0
    have_b = branches.vertex_count > 0 and branches.triangle_count > 0
    have_l = leaves.vertex_count > 0 and leaves.triangle_count > 0
    nb, nl = branches.vertex_count, leaves.vertex_count
    if have_l and textures is None:
        raise CanopyError("AO bake: the leaves need their texture set (alpha mask and translucency); "
                          "pass textures=texture_set_for(scene.leaf_textures)")
    for mesh, there in ((branches, have_b), (leaves, have_l)):
        if there:
            mesh.validate()
    tracer = _Tracer(mi, dr, branches if have_b else None, leaves if have_l else None, textures,
                     bark=bark, max_crossings=max_crossings, min_throughput=float(min_throughput),
                     leaf_albedo_scale=float(leaf_albedo_scale), ground=ground.validate() if have_g else None,
                     ground_albedo=g_albedo)
    sources = []  # vertices without triangles still get their rays (they see the other mesh)
    if nb:
        sources.append(_Source(mi, branches, sides=1, per_side=rays, seed=int(seed), tag=0))
    if nl:
        sources.append(_Source(mi, leaves, sides=2, per_side=max(1, rays // 2), seed=int(seed), tag=1))
    if ng:
        sources.append(_Source(mi, ground, sides=1, per_side=rays, seed=int(seed), tag=2))
    total = bounces * sum(s.n_rays for s in sources)
    done = 0

    ao_b = np.zeros((nb, 3), np.float32)
    ao_l = np.zeros((2, nl, 3), np.float32)  # [front, back]
    ao_g = np.zeros((ng, 3), np.float32)
    for bounce in range(bounces):
        tracer.set_previous(ao_b, ao_l, indirect=bounce > 0, ao_g=ao_g if ng else None)
        new = []
        for src in sources:
            out = np.empty((src.n_vertices, src.sides, 3), np.float32)
            step = max(1, chunk_rays // src.rays_per_vertex)
            for v0 in range(0, src.n_vertices, step):
                v1 = min(src.n_vertices, v0 + step)
                radiance = tracer.trace(src, v0, v1)  # (rays, 3), vertex-major
                out[v0:v1] = radiance.reshape(v1 - v0, src.sides, src.per_side, 3).mean(axis=2, dtype=np.float64)
                done += (v1 - v0) * src.rays_per_vertex
                if progress is not None:
                    progress(done, total)
            new.append(out)
        if nb:
            ao_b = new[0][:, 0]
        if nl:
            ao_l = np.ascontiguousarray(new[1 if nb else 0].transpose(1, 0, 2))
        if ng:
            ao_g = new[-1][:, 0]
    return AOBake(branches=np.ascontiguousarray(ao_b, dtype=np.float32),
                  leaves_front=np.ascontiguousarray(ao_l[0], dtype=np.float32),
                  leaves_back=np.ascontiguousarray(ao_l[1], dtype=np.float32),
                  rays=rays, bounces=bounces, seed=int(seed), ground=np.ascontiguousarray(ao_g, dtype=np.float32))


# ----------------------------------------------------------------------------------------------------


def _require_variant():
    try:
        import drjit as dr
        import mitsuba as mi
    except ImportError as exc:  # pragma: no cover - mitsuba is a dependency
        raise CanopyError(f"AO bake needs Mitsuba 3 ({exc}); run 'pip install mitsuba'") from exc
    variant = mi.variant()
    if variant is None:
        raise CanopyError("AO bake: no Mitsuba variant is set; call scenes.mitsuba_variant.activate_variant() first")
    if not variant.startswith(("llvm_", "cuda_")) or not variant.endswith("rgb"):
        raise CanopyError(f"AO bake: Mitsuba variant '{variant}' cannot run it; it needs llvm_ad_rgb or "
                          f"cuda_ad_rgb (call scenes.mitsuba_variant.activate_variant('llvm_ad_rgb') first)")
    return mi, dr


def _positive_int(name: str, value) -> int:
    if int(value) != value or value < 1:
        raise CanopyError(f"AO bake: {name} = {value!r} must be a positive integer")
    return int(value)


def _mitsuba_mesh(mi, name: str, mesh: Mesh):
    """Positions and faces only (the bake interpolates its own attributes); see reference/leaf_scene.py."""
    m = mi.Mesh(name, mesh.vertex_count, mesh.triangle_count, has_vertex_normals=False,
                has_vertex_texcoords=False)
    params = mi.traverse(m)
    for key, values in (("vertex_positions", mesh.positions), ("faces", mesh.indices)):
        params[key] = type(params[key])(np.ascontiguousarray(values).ravel())
    params.update()
    return m


def _unit(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-30)


def _front_face_normals(mesh: Mesh) -> np.ndarray:
    """Unit geometric normals of the triangles, turned to the side the vertex normals point to."""
    p = mesh.positions.astype(np.float64)
    i = mesh.indices
    fn = _unit(np.cross(p[i[:, 1]] - p[i[:, 0]], p[i[:, 2]] - p[i[:, 0]]))
    vn = mesh.normals[i].astype(np.float64).sum(axis=1)
    flip = np.einsum("ij,ij->i", fn, vn) < 0.0
    fn[flip] *= -1.0
    return fn.astype(np.float32)


def _leaf_tables(textures: LeafTextureSet) -> tuple[np.ndarray, np.ndarray, int, int]:
    """(transmit, reflect), each (2, H, W, 3) float32 [front, back] in uv_rows order, and (H, W).

    transmit: 1 in alpha-tested holes, else the side's translucency; reflect: 0 in holes, else albedo.
    """
    leaf = uv_rows(np.asarray(textures.alpha, dtype=np.float32)) >= _ALPHA_CUTOFF
    h, w = leaf.shape
    trans, refl = [], []
    for side in (textures.front, textures.back):
        t = uv_rows(np.asarray(side.translucency, dtype=np.float32)[..., :3])
        a = uv_rows(np.asarray(side.albedo, dtype=np.float32)[..., :3])
        if t.shape[:2] != (h, w) or a.shape[:2] != (h, w):
            raise CanopyError(f"AO bake: leaf texture set '{textures.name}' has maps of different sizes")
        trans.append(np.where(leaf[..., None], t, 1.0))
        refl.append(np.where(leaf[..., None], a, 0.0))
    return (np.stack(trans).astype(np.float32), np.stack(refl).astype(np.float32), h, w)


class _Source:
    """The ray origins of one mesh: ``sides`` hemispheres x ``per_side`` directions per vertex."""

    def __init__(self, mi, mesh: Mesh, *, sides: int, per_side: int, seed: int, tag: int) -> None:
        self.sides, self.per_side = sides, per_side
        self.n_vertices = mesh.vertex_count
        self.rays_per_vertex = sides * per_side
        self.n_rays = self.n_vertices * self.rays_per_vertex
        if self.n_rays >= 2 ** 32:
            raise CanopyError(f"AO bake: {self.n_rays} rays for mesh '{mesh.name}' overflow 32-bit ray ids; "
                              f"use fewer rays")
        rng = np.random.default_rng(np.random.SeedSequence([seed, tag, 0xA0]))
        n = self.n_vertices * sides
        self.pos = mi.Float(np.ascontiguousarray(mesh.positions, dtype=np.float32).ravel())
        self.nrm = mi.Float(_unit(mesh.normals).astype(np.float32).ravel())
        self.shift = mi.Float(rng.random(n, dtype=np.float32))
        self.scramble = mi.UInt32(rng.integers(0, 2 ** 32, n, dtype=np.uint32))


class _Tracer:
    def __init__(self, mi, dr, branches: Mesh | None, leaves: Mesh | None, textures, *, bark,
                 max_crossings: int, min_throughput: float, leaf_albedo_scale: float = 1.0, ground: Mesh | None = None,
                 ground_albedo=(0.0, 0.0, 0.0)) -> None:
        self.mi, self.dr = mi, dr
        self.max_crossings, self.min_throughput = max_crossings, min_throughput
        self.bark = mi.Color3f(*[float(x) for x in bark])
        scene = {"type": "scene"}
        self.b_shape = self.l_shape = None
        if branches is not None:
            self.b_shape = _mitsuba_mesh(mi, "branches", branches)
            scene["branches"] = self.b_shape
            self.b_faces = mi.UInt32(branches.indices.ravel())
            self.nb = branches.vertex_count
        if leaves is not None:
            self.l_shape = _mitsuba_mesh(mi, "leaves", leaves)
            scene["leaves"] = self.l_shape
            self.l_faces = mi.UInt32(leaves.indices.ravel())
            self.l_uv = mi.Float(leaves.uvs.ravel())
            self.l_fn = mi.Float(_front_face_normals(leaves).ravel())
            trans, refl, self.tex_h, self.tex_w = _leaf_tables(textures)
            self.trans = mi.Float(trans.ravel())
            self.refl = mi.Float((refl * np.float32(leaf_albedo_scale)).ravel())
            self.nl = leaves.vertex_count
        self.g_shape = None
        if ground is not None:
            self.g_shape = _mitsuba_mesh(mi, "ground", ground)
            scene["ground"] = self.g_shape
            self.g_faces = mi.UInt32(ground.indices.ravel())
            self.g_albedo = mi.Color3f(*[float(x) for x in ground_albedo])
        self.scene = mi.load_dict(scene)
        self.l_ptr = mi.ShapePtr(self.l_shape) if self.l_shape is not None else None
        self.g_ptr = mi.ShapePtr(self.g_shape) if self.g_shape is not None else None
        self.indirect = False

    def set_previous(self, ao_b, ao_l, *, indirect: bool, ao_g=None) -> None:
        """The previous bounce's AO (branches (Nb, 3); leaves (2, Nl, 3) [front, back]; ground (Ng, 3))."""
        mi = self.mi
        self.indirect = indirect
        if ao_g is not None:
            self.a_g = mi.Float(np.ascontiguousarray(ao_g, dtype=np.float32).ravel())
        if ao_b is not None:
            self.a_b = mi.Float(np.ascontiguousarray(ao_b, dtype=np.float32).ravel())
        if ao_l is not None:
            self.a_l = mi.Float(np.ascontiguousarray(ao_l, dtype=np.float32).ravel())

    def trace(self, src: _Source, v0: int, v1: int) -> np.ndarray:
        """``L`` (in units of L_sky) of the rays of vertices v0..v1-1 of ``src``: (rays, 3) float32."""
        mi, dr = self.mi, self.dr
        Float, UInt32 = mi.Float, mi.UInt32
        count = (v1 - v0) * src.rays_per_vertex
        ray_id = dr.arange(UInt32, count) + UInt32(v0 * src.rays_per_vertex)
        v = ray_id // UInt32(src.rays_per_vertex)
        rem = ray_id - v * UInt32(src.rays_per_vertex)
        side = rem // UInt32(src.per_side)
        j = rem - side * UInt32(src.per_side)
        p = dr.gather(mi.Point3f, src.pos, v)
        n = dr.gather(mi.Vector3f, src.nrm, v) * (1.0 - 2.0 * Float(side))
        slot = v * UInt32(src.sides) + side
        u1 = (Float(j) + 0.5) / float(src.per_side) + dr.gather(Float, src.shift, slot)
        u1 = u1 - dr.floor(u1)
        u2 = mi.radical_inverse_2(j, dr.gather(UInt32, src.scramble, slot))
        d = mi.Frame3f(n).to_world(mi.warp.square_to_cosine_hemisphere(mi.Point2f(u1, u2)))
        o = p + n * (_RAY_EPSILON * (1.0 + dr.maximum(dr.maximum(dr.abs(p.x), dr.abs(p.y)), dr.abs(p.z))))

        thr = mi.Color3f(1.0)
        res = mi.Color3f(0.0)
        crossings = UInt32(0)
        active = dr.full(mi.Bool, True, count)
        state = (o, d, thr, res, crossings, active)
        _, _, _, res, _, _ = dr.while_loop(state, lambda *s: s[-1], self._body)
        return np.ascontiguousarray(res.numpy().T.reshape(count, 3), dtype=np.float32)

    def _body(self, o, d, thr, res, crossings, active):
        mi, dr = self.mi, self.dr
        Float, UInt32 = mi.Float, mi.UInt32
        pi = self.scene.ray_intersect_preliminary(mi.Ray3f(o, d), coherent=False, active=active)
        hit = active & pi.is_valid()
        res = dr.select(active & ~hit, res + thr, res)
        if self.l_ptr is not None:
            on_leaf = hit & (pi.shape == self.l_ptr)
        else:
            on_leaf = dr.full(mi.Bool, False, dr.width(hit))
        on_bark = hit & ~on_leaf
        b1, b2 = pi.prim_uv.x, pi.prim_uv.y
        b0 = 1.0 - b1 - b2
        if self.g_ptr is not None:
            on_ground = hit & (pi.shape == self.g_ptr)
            on_bark = on_bark & ~on_ground
            if self.indirect:
                tri = dr.gather(mi.Vector3u, self.g_faces, pi.prim_index, on_ground)
                a = (b0 * dr.gather(mi.Color3f, self.a_g, tri.x, on_ground)
                     + b1 * dr.gather(mi.Color3f, self.a_g, tri.y, on_ground)
                     + b2 * dr.gather(mi.Color3f, self.a_g, tri.z, on_ground))
                res = dr.select(on_ground, res + thr * self.g_albedo * a, res)

        if self.b_shape is not None and self.indirect:
            tri = dr.gather(mi.Vector3u, self.b_faces, pi.prim_index, on_bark)
            a = (b0 * dr.gather(mi.Color3f, self.a_b, tri.x, on_bark)
                 + b1 * dr.gather(mi.Color3f, self.a_b, tri.y, on_bark)
                 + b2 * dr.gather(mi.Color3f, self.a_b, tri.z, on_bark))
            res = dr.select(on_bark, res + thr * self.bark * a, res)

        if self.l_ptr is None:
            return o, d, thr, res, crossings, dr.full(mi.Bool, False, dr.width(hit))

        tri = dr.gather(mi.Vector3u, self.l_faces, pi.prim_index, on_leaf)
        uv = (b0 * dr.gather(mi.Vector2f, self.l_uv, tri.x, on_leaf)
              + b1 * dr.gather(mi.Vector2f, self.l_uv, tri.y, on_leaf)
              + b2 * dr.gather(mi.Vector2f, self.l_uv, tri.z, on_leaf))
        ng = dr.gather(mi.Vector3f, self.l_fn, pi.prim_index, on_leaf)
        front = dr.dot(d, ng) < 0.0
        w, h = self.tex_w, self.tex_h
        col = UInt32(dr.clip(mi.Int32(dr.floor(uv.x * w)), 0, w - 1))
        row = UInt32(dr.clip(mi.Int32(dr.floor(uv.y * h)), 0, h - 1))
        texel = row * UInt32(w) + col + dr.select(front, UInt32(0), UInt32(w * h))
        trans = dr.gather(mi.Color3f, self.trans, texel, on_leaf)
        if self.indirect:
            refl = dr.gather(mi.Color3f, self.refl, texel, on_leaf)
            base = dr.select(front, UInt32(0), UInt32(self.nl))
            a = (b0 * dr.gather(mi.Color3f, self.a_l, tri.x + base, on_leaf)
                 + b1 * dr.gather(mi.Color3f, self.a_l, tri.y + base, on_leaf)
                 + b2 * dr.gather(mi.Color3f, self.a_l, tri.z + base, on_leaf))
            res = dr.select(on_leaf, res + thr * refl * a, res)
        thr = dr.select(on_leaf, thr * trans, thr)
        crossings = dr.select(on_leaf, crossings + 1, crossings)
        p = o + d * pi.t
        scale = _RAY_EPSILON * (1.0 + dr.maximum(dr.maximum(dr.abs(p.x), dr.abs(p.y)), dr.abs(p.z)))
        # continue on the far side of the leaf: against ng after a front hit, along ng after a back hit
        o = dr.select(on_leaf, p + ng * dr.select(front, Float(-1.0), Float(1.0)) * scale, o)
        brightest = dr.maximum(dr.maximum(thr.x, thr.y), thr.z)
        active = on_leaf & (brightest > self.min_throughput) & (crossings < self.max_crossings)
        return o, d, thr, res, crossings, active
