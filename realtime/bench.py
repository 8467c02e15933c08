"""``canopy bench``: frame timings of the pipeline, reproducing the experiments of thesis section 6.4.

Every configuration renders ``warmup`` frames, then is timed four ways (medians; milliseconds):

* ``throughput_ms``: frames in flight (``Pipeline.render(finish=False)``), one ``glFinish`` every
  ``flush_every`` frames; the wall time of
  a batch over its frames: the frame time a user sees with vsync off;
* ``latency_ms``: a ``glFinish`` after every frame (what the earlier bench called the frame time);
* ``cpu_ms``: the CPU time of the calling thread inside :meth:`realtime.pipeline.Pipeline.render` alone
  (``time.thread_time``; the throughput batches' frames), i.e. Python and the driver's submission;
  ``render_wall_ms`` is the same calls' wall time (it includes waits when the driver's queue is full);
* ``gpu_ms``: GPU timer queries per pass, only with ``timers=True`` (``--timers``): a separate pipeline
  with the queries on, finished every frame, so that the queries cannot slow the other three down.

With ``floor=True`` (``canopy bench -e floor``) every configuration is also drawn by
:class:`realtime.floor.FloorFrame` (the same triangles and full-screen passes, trivial shaders) and
each result gets its floor's timings and ``ratio_to_floor`` (throughput over the floor's throughput).

Experiments (thesis Table 6.1, Figs. 6.10-6.13):

* ``shading``: full shading against unshaded (textures times the sky term);
* ``targets``: the thesis's reference configuration (1 tree, full shading, animated, 1024x768) and
  100 animated trees at 1920x1080;
* ``animation``: static against animated (transform feedback once per frame, and per pass), and the
  simplified animation of Table 6.1;
* ``trees``: 1, 4, 16 and 100 instanced trees (a grove of tree-dense);
* ``shadow``: shadow maps of 1024, 2048 and 4096 texels, and 2048 in :data:`realtime.shadow.FOREST_CASCADES`
  cascades (the casters drawn once per cascade);
* ``resolution``: 1024x768 and 1920x1080;
* ``camera``: the camera moving from far to inside the crown (Fig. 6.10);
* ``lod``: groves of 100 and 1,000 animated trees at 1920x1080 from a walker's camera, with levels of
  detail (:mod:`realtime.lod`) and without, all with :data:`realtime.shadow.FOREST_CASCADES` cascaded
  shadow maps (a walker's view of a forest is what cascades are for).

``floor`` is not an experiment of its own: it adds the floor to the others.

The JSON carries the GL vendor, renderer and version strings: a number means nothing without the card.
"""

from __future__ import annotations

import json
import platform
import statistics
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from realtime.forward import RenderOptions
from realtime.pipeline import Pipeline, PipelineSettings
from realtime.shadow import FOREST_CASCADES, ShadowSettings
from scenes.errors import CanopyError
from scenes.scene import Camera, Scene

__all__ = ["BenchConfig", "BenchResult", "Timing", "EXPERIMENTS", "FLOOR", "bench_configs", "run_bench", "time_frames",
           "write_bench", "THESIS_TABLE_6_1", "bench_scene", "config_scene", "bench_camera", "bench_render_options", "ground_camera",
           "lod_available"]

#: thesis Table 6.1 (GeForce 8800 GTX, 1024x768, one tree): frame times in ms
THESIS_TABLE_6_1 = {"static, full shading": "6.67-14.3 ms (70-150 FPS)", "4 trees": "16.67 ms (60 FPS)"}
EXPERIMENTS = ("targets", "shading", "animation", "trees", "shadow", "resolution", "camera", "lod")
#: what ``-e`` takes besides the experiments
FLOOR = "floor"


@dataclass(frozen=True)
class BenchConfig:
    experiment: str
    name: str
    trees: int = 1
    width: int = 1024
    height: int = 768
    shadow_size: int = 2048
    shading: str = "full"
    animated: bool = False
    animation_mode: str = "feedback"
    simplified: bool = False
    camera: str = "far"  # "far" (the scene's far camera, or the path of Fig. 6.10), "ground" (a forest walk)
    camera_t: float = 0.0  # 0 = far .. 1 = inside, along the path of Fig. 6.10
    lod: bool = False    # levels of detail (realtime.lod) in the renderer
    feedback_buffers: int = 1   # 2: ping-pong transform-feedback outputs (RenderOptions.feedback_buffers)
    scene: str = ""      # a catalogue scene by name (e.g. "forest-1000"); "" = the tree alone or in a grove of `trees`
    #: cascaded shadow maps (ShadowSettings.cascades): 1-4, or "auto" (the scene decides: forests
    #: FOREST_CASCADES, the tree and the groves 1); the forest walks set FOREST_CASCADES explicitly
    cascades: int | str = "auto"
    #: levels of detail: every switch size times this (``LodSettings.scaled``); above 1 the coarser
    #: levels and the impostors take over nearer the camera (fewer triangles, less fidelity)
    lod_scale: float = 1.0
    #: the pipeline's depth-first pass (PipelineSettings.depth_prepass): off draws the geometry once
    #: less, at the price of shading hidden fragments (a trade a geometry-bound GPU may prefer)
    depth_prepass: bool = True
    #: levels of detail: how many levels coarser the shadow pass draws (``LodSettings.shadow_offset``)
    shadow_lod_offset: int = 1
    #: levels of detail: the far level's impostors (False: the coarsest geometric level stays to the
    #: horizon, ``LodSettings.impostor = None``)
    impostors: bool = True


@dataclass
class Timing:
    """Medians of one configuration (module docstring), milliseconds."""

    throughput_ms: float = float("nan")
    latency_ms: float = float("nan")
    cpu_ms: float = float("nan")
    render_wall_ms: float = float("nan")


@dataclass
class BenchResult:
    config: BenchConfig
    frames: int
    timing: Timing = field(default_factory=Timing)
    gpu_ms: dict[str, float] = field(default_factory=dict)
    floor: Timing | None = None
    floor_gpu_ms: float | None = None
    triangles: int = 0
    skipped: str | None = None
    note: str | None = None

    @property
    def gpu_total_ms(self) -> float:
        return float(sum(self.gpu_ms.values()))

    @property
    def fps(self) -> float:
        t = self.timing.throughput_ms
        return 1000.0 / t if t > 0 else float("inf")

    @property
    def ratio_to_floor(self) -> float | None:
        if self.floor is None or not self.floor.throughput_ms > 0:
            return None
        return self.timing.throughput_ms / self.floor.throughput_ms

    def to_dict(self) -> dict:
        t = self.timing
        out = {**asdict(self.config), "frames": self.frames, "triangles": self.triangles,
               "throughput_ms": t.throughput_ms, "latency_ms": t.latency_ms, "cpu_ms": t.cpu_ms,
               "render_wall_ms": t.render_wall_ms, "gpu_ms": self.gpu_ms,
               "gpu_total_ms": self.gpu_total_ms if self.gpu_ms else None, "fps": self.fps, "skipped": self.skipped,
               "note": self.note}
        if self.floor is not None:
            out["floor"] = {**asdict(self.floor), "gpu_ms": self.floor_gpu_ms}
            out["ratio_to_floor"] = self.ratio_to_floor
        return out


def time_frames(render, finish, *, frames: int, warmup: int, flush_every: int = 8) -> Timing:
    """Throughput, latency and CPU medians (module docstring) of ``render()`` (one frame, no finish)
    and ``finish()`` (``glFinish``): ``warmup`` frames, then ``frames`` frames in batches of
    ``flush_every`` (at least one batch), then ``frames`` frames finished one by one."""
    for _ in range(warmup):
        render()
    finish()
    flush_every = max(1, min(int(flush_every), int(frames)))
    batches = max(1, int(frames) // flush_every)
    per_frame, cpu, wall = [], [], []
    for _ in range(batches):
        t0 = time.perf_counter()
        for _ in range(flush_every):
            c0, w0 = time.thread_time(), time.perf_counter()
            render()
            cpu.append(time.thread_time() - c0)
            wall.append(time.perf_counter() - w0)
        finish()
        per_frame.append((time.perf_counter() - t0) / flush_every)
    latency = []
    for _ in range(int(frames)):
        t0 = time.perf_counter()
        render()
        finish()
        latency.append(time.perf_counter() - t0)
    return Timing(throughput_ms=1e3 * statistics.median(per_frame), latency_ms=1e3 * statistics.median(latency),
                  cpu_ms=1e3 * statistics.median(cpu), render_wall_ms=1e3 * statistics.median(wall))


def bench_configs(*, experiments=EXPERIMENTS, tree_counts=(1, 4, 16, 100), resolutions=((1024, 768), (1920, 1080)),
                  shadow_sizes=(1024, 2048, 4096), camera_steps: int = 5, lod_tree_counts=(100, 1000)) -> list[BenchConfig]:
    out: list[BenchConfig] = []
    for e in experiments:
        if e == "shading":
            out += [BenchConfig(e, "full shading"), BenchConfig(e, "unshaded", shading="unshaded")]
        elif e == "animation":
            out += [BenchConfig(e, "static"), BenchConfig(e, "animated", animated=True),
                    BenchConfig(e, "animated per-pass", animated=True, animation_mode="per-pass"),
                    BenchConfig(e, "simplified animation", animated=True, simplified=True)]
        elif e == "targets":  # the GPU targets: the thesis's reference configuration, 100 trees
            out += [BenchConfig(e, "reference config", animated=True),
                    BenchConfig(e, "100 animated trees", trees=100, width=1920, height=1080, animated=True)]
        elif e == "trees":
            out += [BenchConfig(e, f"{n} trees", trees=n) for n in tree_counts]
        elif e == "shadow":
            out += [BenchConfig(e, f"shadow {n}", shadow_size=n) for n in shadow_sizes]
            if 2048 in shadow_sizes:   # what cascades cost: the same tree, its shadow casters drawn per cascade
                out.append(BenchConfig(e, f"shadow 2048 x{FOREST_CASCADES} cascades", cascades=FOREST_CASCADES))
        elif e == "resolution":
            out += [BenchConfig(e, f"{w}x{h}", width=w, height=h) for w, h in resolutions]
        elif e == "lod":
            out += [BenchConfig(e, f"{n} trees{' LOD' if lod else ''}", trees=n, width=1920, height=1080, animated=True,
                                camera="ground", lod=lod, cascades=FOREST_CASCADES)
                    for n in lod_tree_counts for lod in (True, False)]
        elif e == "camera":
            out += [BenchConfig(e, f"camera {t:.2f}", camera_t=t) for t in np.linspace(0.0, 1.0, camera_steps)]
        else:
            raise CanopyError(f"unknown bench experiment '{e}'; choose from {', '.join(EXPERIMENTS)}")
    return out


def config_scene(cfg: BenchConfig, *, tree: str) -> Scene:
    """The scene of a configuration: the catalogue's ``cfg.scene``, else ``tree`` alone or in a grove
    of ``cfg.trees`` (:func:`bench_scene`)."""
    if cfg.scene:
        from scenes.catalogue import get_scene

        return get_scene(cfg.scene)
    return bench_scene(tree, cfg.trees)


def bench_scene(tree: str, n_trees: int) -> Scene:
    """One tree, or a grove of ``n_trees`` (the smallest square grid holding them, first ``n_trees`` kept)."""
    from dataclasses import replace

    from scenes.catalogue import grove, tree_scene

    if n_trees == 1:
        return tree_scene(tree)
    side = int(np.ceil(np.sqrt(n_trees) - 1e-9))
    scene = grove(side, tree=tree)
    if side * side != n_trees:
        scene = replace(scene, name=f"grove-{n_trees}", trees=scene.trees[:n_trees]).validate()
    return scene


def ground_camera(scene: Scene) -> Camera:
    """A walker's view across a forest: from just outside the trees' bounds (south edge), eye at a
    quarter of the tree height, looking at the far side's mid-height."""
    from scenes.assets import scene_assets

    corners = np.concatenate([a.instance_corners() for a in scene_assets(scene)]).reshape(-1, 3)
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    h = float(hi[1] - lo[1])
    eye = (float(0.5 * (lo[0] + hi[0])), float(lo[1] + 0.25 * h), float(hi[2] + 0.05 * (hi[2] - lo[2])))
    target = (eye[0], float(lo[1] + 0.35 * h), float(lo[2]))
    return Camera(position=eye, target=target, up=(0.0, 1.0, 0.0), fov_y_deg=50.0)


def bench_camera(scene: Scene, cfg: BenchConfig) -> Camera:
    """The camera of a configuration: the walker's (``camera="ground"``), else a point on the far-to-
    inside path of thesis Fig. 6.10 (``camera_t``)."""
    if cfg.camera == "ground":
        return ground_camera(scene)
    if cfg.camera_t <= 0.0:
        return scene.camera("far")
    a, b = scene.camera("far"), scene.camera("inside")
    t = float(cfg.camera_t)
    lerp = lambda p, q: tuple(float(x) for x in (1 - t) * np.asarray(p) + t * np.asarray(q))  # noqa: E731
    return Camera(position=lerp(a.position, b.position), target=lerp(a.target, b.target), up=(0.0, 1.0, 0.0),
                  fov_y_deg=(1 - t) * a.fov_y_deg + t * b.fov_y_deg, width=a.width, height=a.height)


def lod_available() -> bool:
    """Whether the forward renderer draws levels of detail (``RenderOptions.lod``)."""
    from dataclasses import fields

    return any(f.name == "lod" for f in fields(RenderOptions))


def bench_render_options(cfg: BenchConfig, params) -> RenderOptions:
    """The forward renderer's options of a configuration (``params``: shading parameters or None)."""
    animation = None
    if cfg.animated:
        from realtime.animation import AnimationParams

        animation = AnimationParams(wind=(0.05, 0.0, 0.02), wind_strength=1.0, simplified=cfg.simplified)
    extra = {}
    if cfg.lod and lod_available():
        from realtime.lod import LodSettings

        extra["lod"] = LodSettings().adjusted(scale=cfg.lod_scale, shadow_offset=cfg.shadow_lod_offset,
                                              impostors=cfg.impostors)
    return RenderOptions(supersample=1, shading=cfg.shading, params=params, shadows=ShadowSettings(size=cfg.shadow_size,
                                                                                          cascades=cfg.cascades),
                         animation=animation, animation_mode=cfg.animation_mode,
                         feedback_buffers=cfg.feedback_buffers, **extra)


def _triangles(pipe) -> int:
    """Triangles of the last frame's colour pass (every mesh times the instances it drew; levels of
    detail: the last selection; frustum culling of trees without levels not counted)."""
    return pipe.renderer.drawn_triangles


def _median_timings(pipe, cam, *, frames: int, warmup: int) -> dict[str, float]:
    """GPU timer-query medians per pass of a pipeline built with ``timers=True`` (finished every frame)."""
    gpu: dict[str, list[float]] = {}
    for i in range(warmup + frames):
        frame = pipe.render(cam, dt=1.0 / 60.0)
        if i >= warmup:
            for p, ms in frame.timings_ms.items():
                gpu.setdefault(p, []).append(ms)
    return {p: statistics.median(v) for p, v in gpu.items() if v}


def _floor(pipe, cam, cfg: BenchConfig, ctx, *, frames: int, warmup: int, flush_every: int, timers: bool
           ) -> tuple[Timing, float | None]:
    from realtime.camera import view_projection
    from realtime.floor import FloorFrame
    from realtime.shadow import fit_sun_projection

    floor = FloorFrame(pipe, shadow_size=cfg.shadow_size, cascades=pipe.renderer.shadow.cascade_count)
    try:
        near, far = pipe.renderer.near_far(cam)
        vp = view_projection(cam, near=near, far=far).T.astype(np.float32).tobytes()
        light, _, _ = fit_sun_projection(pipe.renderer.world_points, pipe.scene.sun.unit_direction())
        lp = light.T.astype(np.float32).tobytes()
        timing = time_frames(lambda: floor.render(vp, lp), ctx.finish, frames=frames, warmup=warmup,
                             flush_every=flush_every)
        gpu = None
        if timers:
            query, samples = ctx.query(time=True), []
            for _ in range(max(3, frames)):
                with query:
                    floor.render(vp, lp)
                ctx.finish()
                samples.append(query.elapsed / 1e6)
            gpu = statistics.median(samples)
        return timing, gpu
    finally:
        floor.release()


def run_bench(*, tree: str = "tree-dense", configs: list[BenchConfig] | None = None, frames: int = 60,
              warmup: int = 10, progress=None, params=None, timers: bool = False, floor: bool = False,
              flush_every: int = 8, scene_for=None) -> dict:
    """Run the configurations; returns the report dictionary (see the module docstring). ``params``: a
    :class:`realtime.params.ShadingParams` for every configuration (None: the defaults); ``timers``:
    also GPU timer queries per pass; ``floor``: also the floor of every configuration;
    ``flush_every``: frames per ``glFinish`` in the throughput batches; ``scene_for(cfg)``: the scene
    of a configuration (None: ``tree`` alone or in a grove of ``cfg.trees``)."""
    from realtime.context import get_context, gl_info

    configs = configs if configs is not None else bench_configs()
    info = gl_info()
    ctx = get_context()
    results: list[BenchResult] = []
    scenes: dict[int | str, Scene] = {}
    for k, cfg in enumerate(configs):
        if progress is not None:
            progress(k, len(configs), cfg)
        if scene_for is not None:
            scene = scene_for(cfg)
        else:
            key = cfg.scene or cfg.trees
            if key not in scenes:
                scenes[key] = config_scene(cfg, tree=tree)
            scene = scenes[key]
        options = bench_render_options(cfg, params)
        settings = PipelineSettings(depth_prepass=cfg.depth_prepass)
        pipe = Pipeline(scene, width=cfg.width, height=cfg.height, settings=settings, render_options=options,
                        timers=False, ctx=ctx)
        cam = bench_camera(scene, cfg)
        try:
            timing = time_frames(lambda: pipe.render(cam, dt=1.0 / 60.0, finish=False), ctx.finish, frames=frames, warmup=warmup,
                                 flush_every=flush_every)
            result = BenchResult(cfg, frames, timing, triangles=_triangles(pipe))
            if cfg.lod and not lod_available():
                result.note = "LOD is not in the renderer yet: drawn at full detail"
            if floor:
                result.floor, result.floor_gpu_ms = _floor(pipe, cam, cfg, ctx, frames=frames, warmup=warmup,
                                                           flush_every=flush_every, timers=timers)
        finally:
            pipe.release()
        if timers:
            pipe = Pipeline(scene, width=cfg.width, height=cfg.height, settings=settings,
                            render_options=options, timers=True, ctx=ctx)
            try:
                result.gpu_ms = _median_timings(pipe, cam, frames=frames, warmup=warmup)
            finally:
                pipe.release()
        results.append(result)
    return {
        "gl_vendor": info.vendor,
        "gl_renderer": info.renderer,
        "gl_version": info.version,
        "machine": platform.node(),
        "platform": platform.platform(),
        "tree": tree,
        "shading_params": None if params is None else params.to_dict(),
        "frames": frames,
        "warmup": warmup,
        "flush_every": flush_every,
        "timers": bool(timers),
        "floor": bool(floor),
        "thesis_table_6_1": THESIS_TABLE_6_1,
        "results": [r.to_dict() for r in results],
    }


def write_bench(report: dict, path: str | Path) -> Path:
    from scenes.atomic import write_text

    def clean(x):
        if isinstance(x, float) and (x != x or x in (float("inf"), float("-inf"))):
            return None
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, list):
            return [clean(v) for v in x]
        return x

    return write_text(path, json.dumps(clean(report), indent=2))
