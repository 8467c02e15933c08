"""``canopy validate``: run a suite end to end and write the report.

For each experiment: render the real-time image (:mod:`realtime.forward`), render the reference with its
variance (:mod:`reference.render`), compute the metrics (:mod:`comparison.metrics`), check the
thresholds, and write every image as EXR and PNG. Then ``metrics.json`` and ``report.html``.
Every file is written atomically.
"""

from __future__ import annotations

import json
import platform
import sys
import time
from dataclasses import dataclass, field, replace
from importlib import metadata
from pathlib import Path

import numpy as np

from comparison.errormaps import heatmap
from comparison.metrics import compare_images, tonemap
from comparison.suites import Experiment, Suite, threshold_failures
from scenes.atomic import write_text
from scenes.errors import CanopyError
from scenes.imageio import write_exr, write_png

__all__ = ["ExperimentResult", "SuiteResult", "run_suite", "RenderHooks", "write_comparison_images"]


@dataclass
class RenderHooks:
    """What the runner renders with; tests swap in deliberately wrong renders."""

    translucency: bool = True
    flip_v: bool = False
    #: the real-time side's :class:`realtime.params.ShadingParams` (None: the defaults)
    params: object | None = None


@dataclass
class ExperimentResult:
    name: str
    description: str
    metrics: dict[str, float]
    thresholds: dict[str, dict]
    failures: list[str]
    images: dict[str, str]
    timings_s: dict[str, float]
    reference: dict

    @property
    def passed(self) -> bool:
        return not self.failures


@dataclass
class SuiteResult:
    suite: str
    environment: dict
    experiments: list[ExperimentResult] = field(default_factory=list)
    timings_s: dict[str, float] = field(default_factory=dict)
    animation: dict | None = None
    visibility: dict | None = None
    ao_probes: dict | None = None
    ground_shadow: dict | None = None
    leaf: dict | None = None
    #: where the references ran (:meth:`comparison.executor.Executor.report`: each task's host and variant)
    references: dict | None = None
    lod: dict | None = None

    @property
    def passed(self) -> bool:
        sections = [s for s in (self.animation, self.visibility, self.ao_probes, self.ground_shadow, self.leaf, self.lod)
                    if s is not None]
        return all(e.passed for e in self.experiments) and all(s["passed"] for s in sections)

    def to_json(self) -> dict:
        return {
            "suite": self.suite,
            "passed": self.passed,
            "environment": self.environment,
            "experiments": {
                e.name: {
                    "description": e.description,
                    "metrics": e.metrics,
                    "thresholds": e.thresholds,
                    "passed": e.passed,
                    "failures": e.failures,
                    "images": e.images,
                    "reference": e.reference,
                    "timings_s": e.timings_s,
                }
                for e in self.experiments
            },
            "timings_s": self.timings_s,
            **({"animation": self.animation} if self.animation is not None else {}),
            **({"visibility": self.visibility} if self.visibility is not None else {}),
            **({"ao_probes": self.ao_probes} if self.ao_probes is not None else {}),
            **({"ground_shadow": self.ground_shadow} if self.ground_shadow is not None else {}),
            **({"leaf": self.leaf} if self.leaf is not None else {}),
            **({"references": self.references} if self.references is not None else {}),
            **({"lod": self.lod} if self.lod is not None else {}),
        }


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "missing"


def _environment(variant: str) -> dict:
    from realtime.context import gl_info

    info = gl_info()
    return {
        "gl_renderer": info.renderer,
        "gl_vendor": info.vendor,
        "gl_version": info.version,
        "mitsuba_variant": variant,
        "mitsuba_version": _version("mitsuba"),
        "drjit_version": _version("drjit"),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "machine": platform.node(),
    }


#: upper ends of the error-map colour scales (None: the map's own maximum)
_MAP_RANGE = {"flip_ldr": 1.0, "z": 5.0, "ciede2000": 5.0, "failing_pixels": 1.0}


def _json_float(x: float) -> float | str:
    if x != x:
        return "nan"
    if x in (float("inf"), float("-inf")):
        return "inf" if x > 0 else "-inf"
    return float(x)


def write_comparison_images(folder: Path, *, reference: np.ndarray, test: np.ndarray, result: dict,
                            variance: np.ndarray | None = None, names: tuple[str, str] = ("reference", "realtime")
                            ) -> dict[str, Path]:
    """Write one pair's images into ``folder``: both as EXR and tone-mapped PNG (the reference's scale,
    ``result["scale"]``), the variance EXR, and every error map of ``result`` (:func:`compare_images`)
    as a colour-mapped PNG and an EXR. Keys: ``reference_exr``, ``realtime_png``, ``flip_ldr_png``, ...
    (``names`` sets the file stems of the two images; the keys stay ``reference_*`` / ``realtime_*``)."""
    d = Path(folder)
    scale = float(result["scale"])
    ref_name, test_name = names
    images = {"reference_exr": write_exr(d / f"{ref_name}.exr", reference)}
    if variance is not None:
        images["reference_variance_exr"] = write_exr(d / f"{ref_name}_variance.exr", variance,
                                                     channels=("var.R", "var.G", "var.B"))
    images.update({
        "realtime_exr": write_exr(d / f"{test_name}.exr", test),
        "reference_png": write_png(d / f"{ref_name}.png", tonemap(reference[..., :3], scale=scale)),
        "realtime_png": write_png(d / f"{test_name}.png", tonemap(test[..., :3], scale=scale)),
    })
    f32_max = float(np.finfo(np.float32).max)
    for name, values in result["maps"].items():
        values = np.clip(np.nan_to_num(np.asarray(values, dtype=np.float64), posinf=f32_max), -f32_max, f32_max)
        vmax = _MAP_RANGE.get(name)
        images[f"{name}_png"] = write_png(d / f"{name}.png", heatmap(np.asarray(values), vmin=0.0, vmax=vmax))
        images[f"{name}_exr"] = write_exr(d / f"{name}.exr", np.asarray(values, dtype=np.float32), channels=("Y",))
    return images


def _experiment_params(exp: Experiment, hooks: RenderHooks):
    """The :class:`realtime.params.ShadingParams` an experiment renders with: its suite entry's
    ``params`` file where it names one, else the run's (``--params``; None: the defaults). A bad file
    raises a one-line :class:`CanopyError` naming it."""
    if exp.params is None:
        return hooks.params
    from realtime.params import load_params

    return load_params(exp.params)


def run_experiment(exp: Experiment, out_dir: Path, *, hooks: RenderHooks, progress=None,
                   spp: int | None = None, resolution: tuple[int, int] | None = None,
                   texture_cache: dict | None = None, reference_cache: dict | None = None,
                   seed: int | None = None, alpha: float = 0.01, executor=None) -> ExperimentResult:
    from comparison.executor import InProcess
    from comparison.tasks import experiment_scene, reference_task
    from realtime.forward import RenderOptions, render_scene
    from reference.render import ReferenceImage

    scene, textures, (width, height) = experiment_scene(exp, resolution, texture_cache)
    timings: dict[str, float] = {}

    t0 = time.perf_counter()
    overrides = dict(exp.render)
    params = _experiment_params(exp, hooks)
    # the hooks' deliberate errors apply on top of the suite's own options
    overrides["translucency"] = hooks.translucency and overrides.get("translucency", True)
    overrides["flip_v"] = hooks.flip_v != overrides.get("flip_v", False)
    test = render_scene(scene, camera=exp.camera, textures=textures,
                        options=RenderOptions(supersample=exp.supersample, params=params, **overrides))
    timings["realtime"] = time.perf_counter() - t0

    n_spp = spp or exp.spp
    passes = min(exp.passes, n_spp)
    t0 = time.perf_counter()
    ref_kwargs = dict(exp.reference)
    ref_seed = exp.seed if seed is None else int(seed)
    ref_key = (exp.scene, exp.camera, width, height, n_spp, passes, ref_seed, tuple(sorted(ref_kwargs.items())))
    reference_cache = reference_cache if reference_cache is not None else {}
    if ref_key not in reference_cache:  # several experiments may measure against one reference
        executor = executor if executor is not None else InProcess()
        task = reference_task(exp, scene, textures, n_spp=n_spp, passes=passes, seed=ref_seed)
        arrays = executor.get(task, progress=progress)
        where = executor.record_of(task) or {}
        reference_cache[ref_key] = (ReferenceImage(
            mean=arrays["mean"], variance=arrays["variance"], spp=int(arrays["spp"]), passes=int(arrays["passes"]),
            variant=where.get("variant", "unknown"), seconds=float(where.get("seconds", 0.0))), where)
    elif progress is not None:
        progress(passes, passes)
    ref, where = reference_cache[ref_key]
    timings["reference"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    result = compare_images(ref.mean, test, reference_variance=ref.variance, variance_dof=ref.dof, noise_alpha=alpha)
    timings["metrics"] = time.perf_counter() - t0
    metrics = {k: float(v) for k, v in result["metrics"].items()}
    failures = threshold_failures(exp.thresholds, metrics)

    t0 = time.perf_counter()
    scale = float(result["scale"])
    images = write_comparison_images(out_dir / exp.name, reference=ref.mean, test=test, result=result,
                                     variance=ref.variance)
    timings["write"] = time.perf_counter() - t0
    return ExperimentResult(
        name=exp.name, description=exp.description,
        metrics={k: _json_float(v) for k, v in metrics.items()},
        thresholds={t.metric: t.to_json() for t in exp.thresholds}, failures=failures,
        images={k: str(Path(v).relative_to(out_dir)) for k, v in images.items()},
        timings_s=timings,
        reference={"spp": ref.spp, "passes": ref.passes, "variant": ref.variant, "width": width, "height": height,
                   "tonemap_scale": scale, "seed": ref_seed, "host": where.get("host"),
                   "leaf_model": _REFERENCE_LEAF_MODELS[ref_kwargs.get("leaf_model", "lambert")]},
    )


#: what each reference leaf model is, for the report (reference.scene_dict.leaf_bsdf); the volume leaf
#: with the forward-peaked medium is the leaf study's (comparison.leaf_study)
_REFERENCE_LEAF_MODELS = {
    "lambert": "lambert: two-sided Lambertian reflection and transmission of the texture maps",
    "thesis": "thesis: back albedo on the back, Cook-Torrance on the front, Lambertian transmission of the "
              "translucency map (what the real-time thesis shader with Lambertian translucency computes)",
}


#: files that mark a folder as the output of an earlier run (which a new run may replace)
_OUTPUT_MARKERS = ("metrics.json", "report.html")


def check_validate_options(suite: Suite, *, out: str | Path, spp: int | None = None,
                           resolution: int | None = None, only: str | None = None) -> tuple[Path, int | None, int | None]:
    """The options of ``canopy validate`` checked before any work: ``spp`` >= 2 (two passes at least),
    ``resolution`` >= 1 and small enough for the framebuffer and memory, ``out`` a folder that can be
    written (or replaced: an empty folder or an earlier run's output). Returns them."""
    from realtime.forward import MAX_FRAMEBUFFER
    from reference.render import MAX_SPP
    from scenes.limits import check_image_size, check_int, check_output_dir

    if spp is not None:
        spp = check_int(spp, name="--spp", minimum=2, maximum=MAX_SPP,
                        why="the reference needs two passes of one sample at least")
    if resolution is not None:
        resolution = check_int(resolution, name="--resolution", minimum=1, unit="pixels")
        exps = suite.experiments or (None,)
        s = max((e.supersample for e in exps if e is not None), default=1)
        passes = max((e.passes for e in exps if e is not None), default=16)
        check_image_size(resolution * s, resolution * s, name="--resolution (supersampled) framebuffer",
                         max_side=MAX_FRAMEBUFFER, bytes_per_pixel=16, fix="lower --resolution")
        check_image_size(resolution, resolution, name="--resolution image", bytes_per_pixel=32 * passes + 256,
                         fix="lower --resolution")
    if only is not None and not only:
        raise CanopyError("--only '': give an experiment name prefix, or leave --only out")
    out = check_output_dir(out, name="--out")
    check_replaceable(out)
    return out, spp, resolution


def check_replaceable(out: Path) -> None:
    """``out`` may be replaced by a new run: missing, empty, or an earlier run's output; its parent is
    writable (the new run is written beside it, then swapped in)."""
    import os

    from scenes.limits import check_output_dir

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise CanopyError(f"--out {out}: is a file, not a folder; choose a folder (it is created if missing)")
    if out.is_dir():
        entries = [e.name for e in os.scandir(out)]
        if entries and not any(m in entries for m in _OUTPUT_MARKERS):
            raise CanopyError(f"--out {out}: holds other files, not an earlier validation output; a run replaces "
                              f"its whole folder, so choose a new or empty folder")
        parent = Path(os.path.abspath(out)).parent
        if not os.access(parent, os.W_OK | os.X_OK):
            raise CanopyError(f"--out {out}: cannot write in {parent} (read-only file system or no permission), "
                              f"where the new run is prepared; choose another folder")
    else:
        check_output_dir(out, name="--out")


def run_suite(suite: Suite, out_dir: str | Path, *, variant: str | None = None, hooks: RenderHooks | None = None,
              spp: int | None = None, resolution: tuple[int, int] | None = None, console=None,
              quiet: bool = False, only: str | None = None, seed: int | None = None,
              params_file: str | Path | None = None, workers: int | None = None, scheduler: str | None = None,
              executor=None) -> SuiteResult:
    """Run ``suite``, write ``out_dir/metrics.json``, ``out_dir/report.html`` and every image.

    ``only``: run just the experiments whose name starts with this prefix (e.g. ``"leaf"``), plus the
    leaf study when ``"leaf"`` starts with it; the animation, visibility and AO-probe sections run only
    without ``only``. ``seed``: the references' random seed instead of each experiment's own.
    ``params_file``: a :mod:`realtime.params` TOML file (e.g. ``canopy tune``'s ``tuned.toml``) whose
    values the experiments' real-time renders use (an experiment's own ``params`` wins); the report
    names it. ``workers`` / ``scheduler``: render the references on a local Dask cluster of that many
    processes, or on the cluster of that scheduler (:mod:`comparison.executor`); ``executor``: one already
    open (kept open); none of them: in this process, as before.

    The run writes into a temporary folder beside ``out_dir`` that replaces ``out_dir`` at the end
    (:func:`scenes.atomic.atomic_dir`): a report never mixes two runs, and an interrupted or failed run
    leaves ``out_dir`` as it was. ``out_dir`` must be missing, empty or an earlier run's output.
    """
    from scenes.atomic import atomic_dir

    if only:
        picked = tuple(e for e in suite.experiments if e.name.startswith(only))
        if not picked and not ("leaf".startswith(only) and suite.leaf_study):
            raise CanopyError(f"suite '{suite.name}' has no experiment starting with '{only}'; it has "
                              f"{', '.join(e.name for e in suite.experiments)}")
    check_replaceable(Path(out_dir))
    from comparison.executor import check_executor_options, open_executor

    workers, scheduler = check_executor_options(workers=workers, scheduler=scheduler)
    with atomic_dir(out_dir) as staging:
        if executor is not None:
            return _run_suite_into(suite, staging, variant=variant, hooks=hooks, spp=spp, resolution=resolution,
                                   console=console, quiet=quiet, only=only, seed=seed, params_file=params_file,
                                   executor=executor)
        from rich.console import Console

        with open_executor(workers=workers, scheduler=scheduler, variant=variant,
                           console=console or Console(stderr=True, quiet=quiet)) as ex:
            return _run_suite_into(suite, staging, variant=variant, hooks=hooks, spp=spp, resolution=resolution,
                                   console=console, quiet=quiet, only=only, seed=seed, params_file=params_file,
                                   executor=ex)


def _suite_tasks(suite: Suite, *, only: str | None, spp: int | None, resolution: tuple[int, int] | None,
                 seed: int | None, texture_cache: dict) -> list:
    """Every reference task of a run of ``suite`` (``only`` already applied to its experiments)."""
    from comparison.tasks import experiment_reference_task

    tasks = [experiment_reference_task(e, spp=spp, resolution=resolution, seed=seed, texture_cache=texture_cache)
             for e in suite.experiments]
    if suite.visibility and not only:
        from comparison.visibility import visibility_reference_task

        tasks.append(visibility_reference_task())
    if suite.leaf_study and (not only or "leaf".startswith(only)):
        from comparison.leaf_study import STUDIES, study_reference_tasks

        tasks += study_reference_tasks(STUDIES[suite.leaf_study])
    if suite.ao_probes and not only:
        from comparison.ao_probe import ao_probe_task

        tasks.append(ao_probe_task())
    return tasks


def _run_suite_into(suite: Suite, out_dir: Path, *, variant: str | None = None, hooks: RenderHooks | None = None,
                    spp: int | None = None, resolution: tuple[int, int] | None = None, console=None,
                    quiet: bool = False, only: str | None = None, seed: int | None = None,
                    params_file: str | Path | None = None, executor=None) -> SuiteResult:
    """:func:`run_suite`'s work, written into ``out_dir`` (the temporary folder)."""
    from comparison.executor import InProcess

    executor = executor if executor is not None else InProcess(variant=variant)
    mark = executor.mark()
    if only:
        picked = tuple(e for e in suite.experiments if e.name.startswith(only))
        if not picked and not ("leaf".startswith(only) and suite.leaf_study):
            raise CanopyError(f"suite '{suite.name}' has no experiment starting with '{only}'; it has "
                              f"{', '.join(e.name for e in suite.experiments)}")
        suite = replace(suite, experiments=picked)
    for exp in suite.experiments:  # bad parameter files fail before any rendering
        _experiment_params(exp, RenderHooks())
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from comparison.report import write_report
    from reference.variant import activate

    hooks = hooks or RenderHooks()
    if params_file is not None:
        from realtime.params import load_params

        hooks = replace(hooks, params=load_params(params_file))
    out_dir = Path(out_dir)
    console = console or Console(stderr=True, quiet=quiet)
    t_start = time.perf_counter()
    with console.status("probing Mitsuba variants (cached after the first run)"):
        chosen = activate(variant)
    result = SuiteResult(suite=suite.name, environment=_environment(chosen))
    if hooks.params is not None:
        from realtime.params import ShadingParams, params_digest

        result.environment["shading_params_file"] = str(Path(params_file).resolve()) if params_file else "(in-process)"
        result.environment["shading_params"] = ", ".join(
            f"{k} = {v:g}" for k, v in hooks.params.to_dict().items() if v != getattr(ShadingParams(), k)) or "defaults"
        result.environment["shading_params_digest"] = params_digest(hooks.params)
    result.timings_s["setup"] = time.perf_counter() - t_start
    texture_cache: dict = {}
    reference_cache: dict = {}
    if not isinstance(executor, InProcess):  # a cluster: every reference of the run starts now
        t0 = time.perf_counter()
        executor.prefetch(_suite_tasks(suite, only=only, spp=spp, resolution=resolution, seed=seed,
                                       texture_cache=texture_cache))
        executor.wait_all(console=console)
        result.timings_s["references"] = time.perf_counter() - t0
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, console=console, transient=False) as bar:
        overall = bar.add_task(f"suite {suite.name}", total=len(suite.experiments))
        for exp in suite.experiments:
            task = bar.add_task(f"  {exp.name}: reference passes", total=exp.passes)
            res = run_experiment(exp, out_dir, hooks=hooks, spp=spp, resolution=resolution,
                                 texture_cache=texture_cache, reference_cache=reference_cache,
                                 seed=seed, alpha=suite.alpha, executor=executor,
                                 progress=lambda done, total, task=task: bar.update(task, completed=done,
                                                                                     total=total))
            result.experiments.append(res)
            status = "[green]pass[/]" if res.passed else "[red]FAIL[/] " + "; ".join(res.failures)
            bar.update(task, description=f"  {exp.name}: {status}")
            bar.advance(overall)
    if suite.animation and not only:
        from comparison.animation_report import animation_section

        with console.status("animation: beam fit, length correction, spectra, GPU against NumPy, frame strips"):
            result.animation = animation_section(out_dir)
        result.animation["metrics"] = {k: _json_float(v) for k, v in result.animation["metrics"].items()}
        result.timings_s["animation"] = result.animation["seconds"]
    if suite.visibility and not only:
        from comparison.visibility import visibility_table

        t0 = time.perf_counter()
        with console.status("sun visibility: shadow-map filters and sizes against ray-traced shadows"):
            table = visibility_table(executor=executor)
        default = next(r for r in table["rows"] if r["filter"] == "poisson12" and r["size"] == 2048)
        # measured 0.042 on tree-dense-ci near (128x128), 0.039 after issue 16 (the tree alone: the section
        # leaves the ground out, comparison.visibility): the bound leaves headroom for noise
        table["thresholds"] = {"poisson12@2048 wrong_fraction": {"max": 0.08}}
        table["passed"] = default["wrong_fraction"] <= 0.08
        table["failures"] = [] if table["passed"] else [f"poisson12@2048 wrong_fraction = {default['wrong_fraction']:.4g} (needs <= 0.08)"]
        result.visibility = table
        result.timings_s["visibility"] = time.perf_counter() - t0
    if suite.ground_shadow and not only:
        from comparison.ground_shadow import GROUND_SHADOW_MAX_WRONG, ground_shadow_table

        t0 = time.perf_counter()
        with console.status("leaf shadows on the ground: shadow map against ray-traced visibility"):
            table = ground_shadow_table(out_dir=out_dir, executor=executor)
        default = next(r for r in table["rows"] if r["filter"] == "poisson12" and r["size"] == 2048)
        bound = GROUND_SHADOW_MAX_WRONG
        table["thresholds"] = {"poisson12@2048 wrong_fraction": {"max": bound}}
        table["passed"] = default["wrong_fraction"] <= bound and table["pixels"] > 0
        table["failures"] = [] if table["passed"] else [
            f"poisson12@2048 wrong_fraction = {default['wrong_fraction']:.4g} (needs <= {bound}) on {table['pixels']} "
            f"ground pixels"]
        result.ground_shadow = table
        result.timings_s["ground_shadow"] = time.perf_counter() - t0
    if suite.leaf_study and (not only or "leaf".startswith(only)):
        from comparison.leaf_study import STUDIES, leaf_section

        t0 = time.perf_counter()
        task = None
        with Progress(*columns, console=console, transient=True) as bar:
            task = bar.add_task("leaf study", total=1)
            result.leaf = leaf_section(out_dir, study=STUDIES[suite.leaf_study], executor=executor,
                                       progress=lambda what, done, total: bar.update(task, description=what,
                                                                                     completed=done, total=total))
        result.leaf["metrics"] = {k: _json_float(v) for k, v in result.leaf["metrics"].items()}
        result.leaf["summary"] = result.leaf["metrics"]
        status = "[green]pass[/]" if result.leaf["passed"] else "[red]FAIL[/] " + "; ".join(result.leaf["failures"])
        console.print(f"leaf study: {status}")
        result.timings_s["leaf"] = time.perf_counter() - t0
    if suite.ao_probes and not only:
        from comparison.ao_probe import ao_probe_section

        t0 = time.perf_counter()
        with console.status("AO against path-traced irradiance probes at the vertices"):
            result.ao_probes = ao_probe_section(out_dir, executor=executor)
        result.ao_probes["metrics"] = {k: _json_float(v) for k, v in result.ao_probes["metrics"].items()}
        result.timings_s["ao_probes"] = time.perf_counter() - t0
    if suite.lod and not only:
        from comparison.lod_report import LOD_THRESHOLDS, lod_section

        study = suite.lod_study or "quick"
        with console.status(f"levels of detail ({study}): each level at its switching distance, popping along a path"):
            result.lod = lod_section(out_dir, study=study, thresholds=LOD_THRESHOLDS[study])
        result.lod["metrics"] = {k: _json_float(v) for k, v in result.lod["metrics"].items()}
        result.timings_s["lod"] = result.lod["seconds"]
    result.timings_s["total"] = time.perf_counter() - t_start
    result.references = executor.report(since=mark)
    result.environment["references_on"] = executor.description
    if not result.experiments and result.leaf is None:
        raise CanopyError(f"suite '{suite.name}' has no experiments")
    write_text(out_dir / "metrics.json", json.dumps(result.to_json(), indent=2))
    write_report(result, out_dir / "report.html")
    return result
