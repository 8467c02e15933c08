"""The reference task of a suite experiment (:class:`comparison.executor.RenderTask`), apart from
:mod:`comparison.validate` so that a machine without the metric libraries (a GPU benchmark host) can
build and render them (benchmarks/gpu_cluster_bench.py)."""

from __future__ import annotations

from dataclasses import replace

from comparison.suites import Experiment
from scenes.catalogue import get_scene
from scenes.textures import texture_set_for

__all__ = ["experiment_scene", "reference_task", "experiment_reference_task"]


def experiment_scene(exp: Experiment, resolution: tuple[int, int] | None, texture_cache: dict | None):
    """The experiment's scene (its camera at the run's size) and leaf textures."""
    scene = get_scene(exp.scene)
    width, height = resolution or (exp.width, exp.height)
    scene.cameras[exp.camera] = replace(scene.camera(exp.camera), width=width, height=height)
    key = (repr(scene.leaf_textures), scene.base_dir)
    texture_cache = texture_cache if texture_cache is not None else {}
    if key not in texture_cache:
        texture_cache[key] = texture_set_for(scene.leaf_textures, scene.base_dir)
    return scene, texture_cache[key], (width, height)


def reference_task(exp: Experiment, scene, textures, *, n_spp: int, passes: int, seed: int):
    """The experiment's reference render as a :class:`comparison.executor.RenderTask`."""
    from comparison.executor import RenderTask

    return RenderTask(fn="comparison.executor:scene_reference", label=f"{exp.name} reference",
                      kwargs=dict(scene=scene, camera=exp.camera, spp=n_spp, passes=passes, seed=seed,
                                  textures=textures, **dict(exp.reference)))


def experiment_reference_task(exp: Experiment, *, spp: int | None = None, resolution: tuple[int, int] | None = None,
                              seed: int | None = None, texture_cache: dict | None = None):
    """The reference task :func:`run_experiment` asks its executor for (what a cluster run prefetches)."""
    scene, textures, _ = experiment_scene(exp, resolution, texture_cache)
    n_spp = spp or exp.spp
    return reference_task(exp, scene, textures, n_spp=n_spp, passes=min(exp.passes, n_spp),
                           seed=exp.seed if seed is None else int(seed))
