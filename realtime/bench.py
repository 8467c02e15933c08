"""``canopy bench``: GPU timings of the pipeline, reproducing the experiments of thesis section 6.4.

Every configuration renders ``warmup`` frames, then ``frames`` frames, each with GPU timer queries per
pass (:class:`realtime.pipeline.Pipeline`) and a CPU wall time around the whole frame (finished with
``glFinish``); the report keeps medians. Experiments (thesis Table 6.1, Figs. 6.10-6.13):

* ``shading``: full shading against unshaded (textures times the sky term);
* ``targets``: the thesis's reference configuration (1 tree, full shading, animated, 1024x768) and
  100 animated trees at 1920x1080;
* ``animation``: static against animated (transform feedback once per frame, and per pass), and the
  simplified animation of Table 6.1;
* ``trees``: 1, 4, 16 and 100 instanced trees (a grove of tree-dense);
* ``shadow``: shadow maps of 1024, 2048 and 4096 texels;
* ``resolution``: 1024x768 and 1920x1080;
* ``camera``: the camera moving from far to inside the crown (Fig. 6.10).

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
from realtime.pipeline import PASSES, Pipeline, PipelineSettings
from realtime.shadow import ShadowSettings
from scenes.errors import CanopyError
from scenes.scene import Camera, Scene

__all__ = ["BenchConfig", "BenchResult", "EXPERIMENTS", "bench_configs", "run_bench", "THESIS_TABLE_6_1"]

#: thesis Table 6.1 (GeForce 8800 GTX, 1024x768, one tree): frame times in ms
THESIS_TABLE_6_1 = {"static, full shading": "6.67-14.3 ms (70-150 FPS)", "4 trees": "16.67 ms (60 FPS)"}
EXPERIMENTS = ("targets", "shading", "animation", "trees", "shadow", "resolution", "camera")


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
    camera: str = "far"
    camera_t: float = 0.0  # 0 = far .. 1 = inside, along the path of Fig. 6.10


@dataclass
class BenchResult:
    config: BenchConfig
    frames: int
    cpu_ms_median: float
    gpu_ms_median: dict[str, float] = field(default_factory=dict)
    skipped: str | None = None

    @property
    def gpu_total_ms(self) -> float:
        return float(sum(self.gpu_ms_median.values()))

    @property
    def fps(self) -> float:
        return 1000.0 / self.cpu_ms_median if self.cpu_ms_median > 0 else float("inf")


def bench_configs(*, experiments=EXPERIMENTS, tree_counts=(1, 4, 16, 100), resolutions=((1024, 768), (1920, 1080)),
                  shadow_sizes=(1024, 2048, 4096), camera_steps: int = 5) -> list[BenchConfig]:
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
        elif e == "resolution":
            out += [BenchConfig(e, f"{w}x{h}", width=w, height=h) for w, h in resolutions]
        elif e == "camera":
            out += [BenchConfig(e, f"camera {t:.2f}", camera_t=t) for t in np.linspace(0.0, 1.0, camera_steps)]
        else:
            raise CanopyError(f"unknown bench experiment '{e}'; choose from {', '.join(EXPERIMENTS)}")
    return out


def _scene(tree: str, n_trees: int) -> Scene:
    from scenes.catalogue import grove, tree_scene

    if n_trees == 1:
        return tree_scene(tree)
    side = int(round(np.sqrt(n_trees)))
    if side * side != n_trees:
        raise CanopyError(f"{n_trees} trees: the grove is a square grid; use 1, 4, 16, 100, ...")
    return grove(side, tree=tree)


def _camera(scene: Scene, cfg: BenchConfig) -> Camera:
    if cfg.camera_t <= 0.0:
        return scene.camera("far")
    a, b = scene.camera("far"), scene.camera("inside")
    t = float(cfg.camera_t)
    lerp = lambda p, q: tuple(float(x) for x in (1 - t) * np.asarray(p) + t * np.asarray(q))  # noqa: E731
    return Camera(position=lerp(a.position, b.position), target=lerp(a.target, b.target), up=(0.0, 1.0, 0.0),
                  fov_y_deg=(1 - t) * a.fov_y_deg + t * b.fov_y_deg, width=a.width, height=a.height)


def run_bench(*, tree: str = "tree-dense", configs: list[BenchConfig] | None = None, frames: int = 60,
              warmup: int = 10, progress=None, params=None) -> dict:
    """Run the configurations; returns the report dictionary (see the module docstring). ``params``: a
    :class:`realtime.params.ShadingParams` for every configuration (None: the defaults)."""
    from realtime.context import gl_info

    configs = configs if configs is not None else bench_configs()
    info = gl_info()
    results: list[BenchResult] = []
    scenes: dict[int, Scene] = {}
    for k, cfg in enumerate(configs):
        if progress is not None:
            progress(k, len(configs), cfg)
        if cfg.trees not in scenes:
            scenes[cfg.trees] = _scene(tree, cfg.trees)
        scene = scenes[cfg.trees]
        animation = None
        if cfg.animated:
            from realtime.animation import AnimationParams

            animation = AnimationParams(wind=(0.05, 0.0, 0.02), wind_strength=1.0, simplified=cfg.simplified)
        options = RenderOptions(supersample=1, shading=cfg.shading, params=params,
                                shadows=ShadowSettings(size=cfg.shadow_size),
                                animation=animation, animation_mode=cfg.animation_mode)
        pipe = Pipeline(scene, width=cfg.width, height=cfg.height, settings=PipelineSettings(), render_options=options)
        cam = _camera(scene, cfg)
        cpu, gpu = [], {p: [] for p in PASSES}
        try:
            for i in range(warmup + frames):
                t0 = time.perf_counter()
                frame = pipe.render(cam, dt=1.0 / 60.0)
                elapsed = (time.perf_counter() - t0) * 1e3
                if i >= warmup:
                    cpu.append(elapsed)
                    for p, ms in frame.timings_ms.items():
                        gpu.setdefault(p, []).append(ms)
        finally:
            pipe.release()
        results.append(BenchResult(cfg, frames, statistics.median(cpu),
                                   {p: statistics.median(v) for p, v in gpu.items() if v}))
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
        "thesis_table_6_1": THESIS_TABLE_6_1,
        "results": [{**asdict(r.config), "frames": r.frames, "cpu_ms_median": r.cpu_ms_median,
                     "gpu_ms_median": r.gpu_ms_median, "gpu_total_ms": r.gpu_total_ms,
                     "fps": r.fps, "skipped": r.skipped} for r in results],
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
