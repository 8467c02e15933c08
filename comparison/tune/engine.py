"""What one trial costs: real-time renders of the spec's views in one GL context, scored against
references rendered once.

* :func:`reference_image` renders a view's path-traced reference with Mitsuba and caches it on disk
  (:func:`scenes.cache.cached_arrays`) under a key of everything that determines it: the scene (its
  full description and its tree geometry), the camera and image size, the sun, spp, passes, seed, the
  Mitsuba variant and version, and the reference's own options. A corrupt entry is re-rendered.
* :class:`Evaluator` keeps one :class:`realtime.forward.SceneRenderer` per scene resident on the GPU
  (programs, textures, buffers, shadow map) and one framebuffer per size; a trial only switches the
  :class:`realtime.params.ShadingParams` (:meth:`~realtime.forward.SceneRenderer.set_params`: uniforms,
  and the AO / HL2 bakes only when a bake parameter changed, cached by content), the camera and the sun.
* :func:`view_errors` is the objective of one view (:mod:`comparison.tune.spec`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from comparison.tune.spec import TuneSpec, View
from realtime.params import ShadingParams
from scenes.errors import CanopyError

__all__ = ["Evaluator", "reference_image", "reference_task", "view_errors", "objective_value", "REFERENCE_VERSION"]

REFERENCE_VERSION = 1
LEAF_SCENE = "leaf-study"   # comparison.tune.leaf.LEAF_SCENE (kept here to avoid the import)


def flat_bark(scene):
    from comparison.visibility import flat_bark as flat

    return flat(scene.bark_texture_set())


def _scene_for(view: View):
    from scenes.catalogue import get_scene

    scene = get_scene(view.scene)
    scene.cameras[view.camera] = replace(scene.camera(view.camera), width=view.width, height=view.height)
    if view.sun is not None:
        scene.sun = replace(scene.sun, direction=view.sun)
    return scene


def _geometry_digest(scene) -> str:
    from scenes.assets import scene_assets
    from scenes.cache import array_checksum

    arrays = {}
    for i, a in enumerate(scene_assets(scene)):
        for part in ("branches", "leaves"):
            m = getattr(a, part)
            arrays[f"{i}.{part}.p"], arrays[f"{i}.{part}.i"] = m.positions, m.indices
    return array_checksum(arrays)


def reference_key(spec: TuneSpec, view: View, variant: str) -> str:
    """The cache key of a view's path-traced reference (module docstring)."""
    from importlib import metadata

    from scenes.cache import cache_key

    scene = _scene_for(view)
    ref = {k: v for k, v in spec.reference if k != "kind"}
    return cache_key("tune-reference", REFERENCE_VERSION, repr(scene), _geometry_digest(scene),
                     repr(scene.camera(view.camera)), view.sun, ref, variant, metadata.version("mitsuba"))


def reference_task(spec: TuneSpec, view: View):
    """The view's path-traced reference as a :class:`comparison.executor.RenderTask` (cached under
    :func:`reference_key`; the active Mitsuba variant, :func:`reference.variant.activate`)."""
    from comparison.executor import RenderTask
    from reference.variant import active_variant
    from scenes.textures import texture_set_for

    variant = active_variant()
    if variant is None:
        raise CanopyError("no Mitsuba variant is active; call reference.variant.activate() first")
    ref = dict(spec.reference)
    ref.pop("kind", None)
    spp, passes, seed = int(ref.pop("spp", 256)), int(ref.pop("passes", 8)), int(ref.pop("seed", 0))
    flat = bool(ref.pop("flat_bark", False))
    ref.pop("params", None)
    scene = _scene_for(view)
    textures = texture_set_for(scene.leaf_textures, scene.base_dir)
    return RenderTask(fn="comparison.executor:scene_reference", label=f"tune {view.name} reference",
                      kind="tune-reference", key=reference_key(spec, view, variant), variant=variant,
                      kwargs=dict(scene=scene, camera=view.camera, spp=spp, passes=passes, seed=seed, textures=textures,
                                  bark_textures=flat_bark(scene) if flat else None, **ref))


def reference_image(spec: TuneSpec, view: View, *, progress=None, executor=None) -> np.ndarray:
    """The view's path-traced reference (H x W x 4, linear RGB radiance and coverage), from the cache
    or rendered now by ``executor`` (:mod:`comparison.executor`; None: in this process)."""
    from comparison.executor import InProcess

    executor = executor if executor is not None else InProcess()
    return executor.get(reference_task(spec, view), progress=progress)["mean"]


def _render_options(spec: TuneSpec, params: ShadingParams):
    from realtime.forward import RenderOptions
    from realtime.shadow import ShadowSettings

    r = dict(spec.render)
    shadows = ShadowSettings(filter=r.pop("shadows_filter", "poisson12"), size=int(r.pop("shadows_size", 2048)))
    r.pop("flat_bark", None)
    r.setdefault("supersample", 2)
    return RenderOptions(shadows=shadows, params=params, **r)


class Evaluator:
    """Real-time renders of a spec's views, GPU resources re-used across trials (module docstring)."""

    def __init__(self, spec: TuneSpec, *, ctx=None):
        from realtime.context import get_context

        self.spec = spec
        self.ctx = ctx or get_context()
        self.renderers: dict[str, object] = {}
        self.scenes: dict[str, object] = {}
        self.suns: dict[str, object] = {}
        self.targets: dict[tuple[int, int], tuple] = {}
        self.supersample = int(dict(spec.render).get("supersample", 2))
        #: per view name, a factor both images of that view are scored at (leaf views: 1 / the reference's
        #: mean luminance, comparison.tune.leaf)
        self.view_scale: dict[str, float] = {}
        self._leaf = None
        self._sky: dict[str, np.ndarray] = {}
        if self.supersample < 1:
            raise CanopyError(f"{spec.source}: [render] supersample = {self.supersample} must be >= 1")

    def _renderer(self, view: View, params: ShadingParams):
        from realtime.forward import SceneRenderer
        from scenes.catalogue import get_scene
        from scenes.textures import texture_set_for

        if view.scene == LEAF_SCENE:
            key = (view.scene, view.camera)
            if key not in self.renderers:
                leaf = self.leaf_target()
                scene = leaf.scene(view)
                self.renderers[key] = SceneRenderer(scene, textures=leaf.textures,
                                                    options=leaf.render_options(self.spec, params), ctx=self.ctx)
                self.scenes[key], self.suns[key] = scene, scene.sun
            r = self.renderers[key]
            if r.params != params:
                r.set_params(params)
            return r
        if view.scene not in self.renderers:
            scene = get_scene(view.scene)
            textures = texture_set_for(scene.leaf_textures, scene.base_dir)
            bark = flat_bark(scene) if dict(self.spec.render).get("flat_bark") else None
            self.renderers[view.scene] = SceneRenderer(scene, textures=textures, bark_textures=bark,
                                                       options=_render_options(self.spec, params), ctx=self.ctx)
            self.scenes[view.scene] = scene
            self.suns[view.scene] = scene.sun
        r = self.renderers[view.scene]
        if r.params != params:
            r.set_params(params)
        return r

    def leaf_target(self):
        if self._leaf is None:
            from comparison.tune.leaf import LeafTarget

            self._leaf = LeafTarget()
        return self._leaf

    def _target(self, w: int, h: int):
        if (w, h) not in self.targets:
            color = self.ctx.texture((w, h), 4, dtype="f4")
            depth = self.ctx.depth_renderbuffer((w, h))
            self.targets[(w, h)] = (color, depth, self.ctx.framebuffer(color_attachments=[color],
                                                                        depth_attachment=depth))
        return self.targets[(w, h)][2]

    def render(self, view: View, params: ShadingParams) -> np.ndarray:
        """The real-time image of ``view`` under ``params``: H x W x 4 float32, as
        :func:`realtime.forward.render_scene` returns it (box-filtered supersamples, the sky composited)."""
        r = self._renderer(view, params)
        leaf = view.scene == LEAF_SCENE
        key = (view.scene, view.camera) if leaf else view.scene
        scene = self.scenes[key]
        scene.sun = replace(self.suns[key], direction=view.sun) if view.sun is not None else self.suns[key]
        cam = replace(scene.camera("ortho" if leaf else view.camera), width=view.width, height=view.height)
        s = self.supersample
        w, h = view.width * s, view.height * s
        fbo = self._target(w, h)
        r.begin_frame(cam, height_px=view.height)   # as render_scene: the frame block, cascades and levels
        r.render_shadows()
        fbo.use()
        self.ctx.viewport = (0, 0, w, h)
        fbo.clear(*r.background(), 0.0, depth=1.0)
        r.draw(cam)
        raw = np.frombuffer(fbo.read(components=4, dtype="f4"), dtype=np.float32).reshape(h, w, 4)
        image = raw[::-1]
        if s > 1:
            image = image.reshape(view.height, s, view.width, s, 4).mean(axis=(1, 3))
        if r.options.sky and scene.sky.model != "constant":
            image = image.copy()
            if view.name not in self._sky:   # the seen sky depends on the camera and the sun only
                self._sky[view.name] = scene.sky_radiance(cam.pixel_directions()).astype(np.float32)
            image[..., :3] += (1.0 - image[..., 3:4]) * self._sky[view.name]
        if leaf:
            image = self.leaf_target().orient(image, view)
        k = self.view_scale.get(view.name)
        if k is not None:
            image = image.copy()
            image[..., :3] *= k
        return np.ascontiguousarray(image, dtype=np.float32)

    def release(self) -> None:
        for r in self.renderers.values():
            r.release()
        for color, depth, fbo in self.targets.values():
            fbo.release()
            depth.release()
            color.release()
        self.renderers.clear()
        self.targets.clear()


#: a pixel counts when both images cover it fully (alpha at least this): silhouette pixels, where the
#: two renderers' coverage differs (thin twigs under supersampling against the path tracer's area
#: integral), carry an error no shading parameter can change; the suites report it as coverage_mismatch
FULL_COVERAGE = 0.999


def covered_mask(reference: np.ndarray, test: np.ndarray) -> np.ndarray:
    """Pixels fully covered in both images (:data:`FULL_COVERAGE`); all pixels for RGB images."""
    mask = np.ones(reference.shape[:2], bool)
    for img in (reference, test):
        if img.shape[-1] == 4:
            mask &= img[..., 3] >= FULL_COVERAGE
    return mask


def view_errors(reference: np.ndarray, test: np.ndarray, terms=("relmse",)) -> dict[str, float]:
    """The objective's terms for one view over the pixels both images cover fully (:func:`covered_mask`),
    plus ``luminance_ratio`` (mean test over mean reference luminance there) and ``pixels``."""
    from comparison.metrics.compare import RELATIVE_EPSILON
    from comparison.metrics.pixel import relmse_map
    from comparison.metrics.tonemap import REC709_LUMINANCE

    mask = covered_mask(reference, test)
    if not mask.any():
        raise CanopyError("no pixel of this view is covered by both renders; aim the camera at the scene")
    ref, tst = reference[..., :3].astype(np.float64), test[..., :3].astype(np.float64)
    y_ref = float((ref[mask] @ REC709_LUMINANCE).mean())
    out = {"luminance_ratio": float((tst[mask] @ REC709_LUMINANCE).mean()) / max(y_ref, 1e-12),
           "pixels": int(mask.sum())}
    if "relmse" in terms:
        out["relmse"] = float(np.asarray(relmse_map(ref, tst, epsilon=RELATIVE_EPSILON))[mask].mean())
    if "flip" in terms or "ciede2000" in terms:
        from comparison.metrics import tonemap
        from comparison.metrics.tonemap import exposure_scale

        scale = exposure_scale(ref)
        r_ldr, t_ldr = tonemap(ref, scale=scale), tonemap(tst, scale=scale)
        if "flip" in terms:
            from comparison.metrics.flip import flip

            out["flip"] = float(flip(r_ldr, t_ldr, mode="LDR")[1][mask].mean())
        if "ciede2000" in terms:
            from comparison.metrics.ciede2000 import ciede2000

            out["ciede2000"] = float(ciede2000(r_ldr, t_ldr)[1][mask].mean())
    return out


def objective_value(errors: dict[str, float], weights) -> float:
    """The weighted sum of a view's error terms (``weights``: (term, weight) pairs)."""
    return float(sum(w * errors[k] for k, w in weights))
