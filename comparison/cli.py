"""The ``canopy`` command.

``canopy doctor``, ``canopy validate``, ``canopy compare``, ``canopy check``, plus each package's own sub-commands:
``canopy scene ...`` (scenes), ``canopy realtime ...`` (realtime), ``canopy reference ...``
(reference). Bad input ends with one line ``canopy: error: ...`` on stderr and a non-zero exit.
"""

from __future__ import annotations

import json
from pathlib import Path

import typer

from realtime.cli import app as realtime_app
from realtime.cli_view import path_app, view
from reference.cli import app as reference_app
from scenes.cli import app as scene_app
from scenes.material_cli import app as material_app
from scenes.errors import CanopyError

app = typer.Typer(help="Canopy: real-time vegetation rendering, validated against path-traced ground truth.",
                  no_args_is_help=True, pretty_exceptions_enable=False, add_completion=False)
app.add_typer(scene_app, name="scene")
app.add_typer(material_app, name="material")
app.add_typer(realtime_app, name="realtime")
app.add_typer(reference_app, name="reference")
app.command("view")(view)
app.add_typer(path_app, name="path")


@app.command()
def doctor(variant: str = typer.Option(None, help="force this Mitsuba variant (also: CANOPY_MITSUBA_VARIANT)"),
           refresh: bool = typer.Option(False, "--refresh", help="probe again instead of reading the cache"),
           as_json: bool = typer.Option(False, "--json", help="print JSON")) -> None:
    """Check the OpenGL context and which Mitsuba variants really render here."""
    from rich.console import Console
    from rich.table import Table

    from realtime.context import gl_info
    from reference.variant import cache_dir, choose_variant, detect

    from scenes.mitsuba_variant import check_variant_name

    check_variant_name(variant)
    console = Console(stderr=True)
    gl_error = None
    try:
        info = gl_info()
    except CanopyError as exc:
        info, gl_error = None, str(exc)
    with console.status("probing Mitsuba variants in subprocesses"):
        detection = detect(refresh=refresh, progress=lambda v: console.log(f"probing {v}"))
    chosen = choose_variant(variant, detection=detection)
    report = {
        "gl": None if info is None else {"vendor": info.vendor, "renderer": info.renderer, "version": info.version},
        "gl_error": gl_error,
        "libllvm": detection.libllvm,
        "variants": {p.variant: {"ok": p.ok, "seconds": round(p.seconds, 2), "message": p.message}
                     for p in detection.probes},
        "chosen_variant": chosen,
        "cache": str(cache_dir() / "mitsuba-variants.json"),
    }
    if as_json:
        typer.echo(json.dumps(report, indent=2))
    else:
        out = Console()
        if info is not None:
            out.print(f"OpenGL vendor:   {info.vendor}\nOpenGL renderer: {info.renderer}\nOpenGL version:  {info.version}")
        else:
            out.print(f"[red]OpenGL: {gl_error}[/]")
        out.print(f"libLLVM for Dr.Jit: {detection.libllvm or 'none >= 16 found (apt-get install libllvm19)'}")
        table = Table("variant", "renders", "probe s", "message", title="Mitsuba variants")
        for p in detection.probes:
            table.add_row(p.variant, "[green]yes[/]" if p.ok else "[red]no[/]", f"{p.seconds:.1f}", p.message)
        out.print(table)
        out.print(f"chosen variant: [bold]{chosen}[/]  (cache: {report['cache']})")
    if gl_error:
        raise typer.Exit(code=2)


@app.command()
def validate(suite: str = typer.Option("quick", help="bundled suite name (quick, full) or a suite .toml file"),
             out: Path = typer.Option(Path("out/quick"), help="output folder"),
             variant: str = typer.Option(None, help="Mitsuba variant (default: detected)"),
             spp: int = typer.Option(None, help="override every experiment's samples per pixel"),
             resolution: int = typer.Option(None, help="override the image size (square, pixels)"),
             only: str = typer.Option(None, help="run only the experiments (and sections: leaf, the leaf study) whose name starts with this"),
             quiet: bool = typer.Option(False, "--quiet", help="no progress output"),
             seed: int = typer.Option(None, help="the references' random seed (default: each experiment's own)"),
             params: Path = typer.Option(None, "--params", help="shading parameters TOML for the real-time side (e.g. canopy tune's tuned.toml)"),
             workers: int = typer.Option(None, "--workers", help="render the references on a local Dask cluster of N worker processes"),
             scheduler: str = typer.Option(None, "--scheduler", help="render the references on the Dask cluster at this address (tcp://HOST:PORT)")) -> None:
    """Run a validation suite; write OUT/report.html, OUT/metrics.json and every image. Exits 1 on failure."""
    from comparison.executor import check_executor_options

    workers, scheduler = check_executor_options(workers=workers, scheduler=scheduler)
    from comparison.suites import get_suite
    from comparison.validate import check_validate_options, run_suite

    from scenes.mitsuba_variant import check_variant_name

    check_variant_name(variant)
    if seed is not None:
        from scenes.limits import check_seed

        seed = check_seed(seed, name="--seed", maximum=(2**32 - 1) // 1000003 - 1)
    if params is not None:
        from realtime.params import load_params

        load_params(params)  # a bad file fails here, before any rendering
    picked = get_suite(suite)
    out, spp, resolution = check_validate_options(picked, out=out, spp=spp, resolution=resolution, only=only)
    result = run_suite(picked, out, variant=variant, spp=spp,
                       resolution=(resolution, resolution) if resolution is not None else None, quiet=quiet,
                       only=only, seed=seed, params_file=params, workers=workers, scheduler=scheduler)
    verdict = "passed" if result.passed else "FAILED"
    typer.echo(f"suite {result.suite} {verdict} in {result.timings_s['total']:.1f} s "
               f"({result.environment['mitsuba_variant']}, {result.environment['gl_renderer']})")
    for exp in result.experiments:
        if not exp.passed:
            typer.echo(f"  {exp.name}: " + "; ".join(exp.failures))
    typer.echo(f"report: {(Path(out) / 'report.html').resolve()}")
    if not result.passed:
        raise typer.Exit(code=1)


@app.command()
def compare(reference: Path = typer.Argument(..., help="reference image (.exr or .png)"),
            test: Path = typer.Argument(..., help="test image (.exr or .png)"),
            as_json: bool = typer.Option(False, "--json", help="print JSON"),
            variance: Path = typer.Option(None, help="per-pixel variance of the reference mean (.exr, var.R/G/B)"),
            dof: int = typer.Option(None, help="degrees of freedom of the variance estimate (passes - 1)")) -> None:
    """Compare two images and print the metrics."""
    from comparison.metrics import compare_images
    from scenes.imageio import read_exr, read_image
    from scenes.limits import check_int

    if dof is not None and variance is None:
        raise CanopyError("compare: --dof is the degrees of freedom of --variance; pass --variance "
                          "REF_variance.exr too, or leave --dof out")
    if dof is not None:
        check_int(dof, name="--dof", minimum=1, why="passes - 1 of a reference with 2 passes or more")
    ref, tst = read_image(reference), read_image(test)
    if ref.shape[:2] != tst.shape[:2]:
        raise CanopyError(f"{test}: size {tst.shape[1]}x{tst.shape[0]} differs from {reference} "
                          f"({ref.shape[1]}x{ref.shape[0]}); render both at one size")
    var = read_exr(variance, channels=("var.R", "var.G", "var.B")) if variance else None
    if var is not None and var.shape[:2] != ref.shape[:2]:
        raise CanopyError(f"{variance}: size {var.shape[1]}x{var.shape[0]} differs from {reference} "
                          f"({ref.shape[1]}x{ref.shape[0]}); pass the variance file of that reference")
    try:
        metrics = compare_images(ref, tst, reference_variance=var, variance_dof=dof)["metrics"]
    except CanopyError as exc:
        raise CanopyError(f"compare {reference} {test}: {exc}") from None
    if as_json:
        typer.echo(json.dumps({k: (v if v == v and abs(v) != float("inf") else str(v)) for k, v in metrics.items()},
                              indent=2))
    else:
        for k, v in metrics.items():
            typer.echo(f"{k:28s} {v:.6g}")


@app.command()
def check(goldens: Path = typer.Option(..., help="folder of goldens (NAME.exr + NAME.json)"),
          renders: Path = typer.Option(..., help="folder of renders (NAME.exr, or NAME/realtime.exr with --suite)"),
          suite: str = typer.Option(None, help="suite (.toml or bundled name): its experiments are the names, its "
                                               "[golden] table the thresholds"),
          update: bool = typer.Option(False, "--update", help="write every render as its golden; report what changed"),
          junit: Path = typer.Option(None, help="write JUnit XML (one test case per image)"),
          json_out: Path = typer.Option(None, "--json", help="write the results as JSON"),
          html: Path = typer.Option(None, help="write a diff page (slider, error maps, metrics) into this folder"),
          family: str = typer.Option(None, help="renderer family for the thresholds (default: this machine's GL: "
                                                "llvmpipe or gpu; also CANOPY_RENDERER_FAMILY)")) -> None:
    """Check renders against goldens by name. Exits 0 when all pass, 1 when any fails, 2 on bad input."""
    from comparison.check import run_check

    report = run_check(goldens, renders, suite=suite, update=update, junit=junit, json_out=json_out, html=html,
                       family=family)
    for c in report.cases:
        if c.update is not None:
            typer.echo(f"updated {c.update.describe()}")
    for c in report.cases:
        typer.echo(f"{'pass' if c.result.passed else 'FAIL'}  {c.name}" + ("" if c.result.passed else f": {c.result.message()}"))
    failed = sum(not c.result.passed for c in report.cases)
    typer.echo(f"{len(report.cases) - failed}/{len(report.cases)} images passed in {report.seconds:.1f} s "
               f"(renderer family {report.family})" + (f"; diff page: {Path(report.html).resolve()}" if report.html else ""))
    if failed:
        raise typer.Exit(code=1)


@app.command()
def bench(tree: str = typer.Option("tree-dense", help="the tree every configuration draws"),
          experiment: list[str] = typer.Option(None, "--experiment", "-e",
                                               help="targets, shading, animation, trees, shadow, resolution, camera, lod "
                                                    "(repeatable; default all); 'floor' adds the floor to each"),
          frames: int = typer.Option(60, help="timed frames per configuration (and per way of timing)"),
          warmup: int = typer.Option(10, help="untimed frames first"),
          flush_every: int = typer.Option(8, help="frames in flight per glFinish in the throughput timing"),
          timers: bool = typer.Option(False, "--timers", help="also GPU timer queries per pass (a separate run)"),
          max_trees: int = typer.Option(100, help="largest grove of the trees experiment"),
          size: str = typer.Option(None, help="render every configuration at WxH instead (quick runs)"),
          out: Path = typer.Option(Path("out/bench.json"), help="JSON report"),
          params: Path = typer.Option(None, "--params", help="shading parameters TOML (realtime.params)"),
          lod_scale: float = typer.Option(1.0, "--lod-scale",
                                          help="configurations with levels of detail: every switch size times this "
                                               "(above 1: coarser levels nearer; 1/16 to 16)"),
          lod_shadow_offset: int = typer.Option(1, "--lod-shadow-offset",
                                                help="configurations with levels of detail: the shadow pass draws "
                                                     "this many levels coarser"),
          lod_impostors: bool = typer.Option(True, "--lod-impostors/--no-lod-impostors",
                                             help="configurations with levels of detail: the far level's impostors "
                                                  "(off: the coarsest mesh level to the horizon)")) -> None:
    """Throughput, latency and CPU time per configuration (GPU timer queries per pass with --timers;
    the floor with -e floor): the experiments of thesis section 6.4."""
    from rich.console import Console
    from rich.progress import Progress
    from rich.table import Table

    from realtime.bench import EXPERIMENTS, FLOOR, bench_configs, run_bench, write_bench
    from realtime.forward import MAX_FRAMEBUFFER
    from scenes.limits import MAX_FRAMES, check_image_size, check_int, check_output_file
    from scenes.trees import tree_params

    out = check_output_file(out, name="--out", suffixes=(".json",))
    frames = check_int(frames, name="--frames", minimum=1, maximum=MAX_FRAMES, why="timed frames per configuration")
    warmup = check_int(warmup, name="--warmup", minimum=0, maximum=MAX_FRAMES)
    flush_every = check_int(flush_every, name="--flush-every", minimum=1, maximum=MAX_FRAMES)
    max_trees = check_int(max_trees, name="--max-trees", minimum=1, maximum=10_000)
    from realtime.lod import LOD_SCALE_RANGE, check_lod_options
    from scenes.limits import check_float

    lod_scale = check_float(lod_scale, name="--lod-scale", minimum=LOD_SCALE_RANGE[0], maximum=LOD_SCALE_RANGE[1])
    check_lod_options(shadow_offset=lod_shadow_offset, impostors=lod_impostors)
    chosen = list(experiment or ())
    unknown = sorted(set(chosen) - set(EXPERIMENTS) - {FLOOR})
    if unknown:
        raise CanopyError(f"bench: unknown experiment(s) {', '.join(unknown)}; choose from "
                          f"{', '.join(EXPERIMENTS)} (and '{FLOOR}')")
    tree_params(tree)  # a known tree (or a tree .toml) before any configuration runs
    shading_params = None
    if params is not None:
        from realtime.params import load_params

        shading_params = load_params(params)
    floor = FLOOR in chosen
    experiments = tuple(e for e in chosen if e != FLOOR) or EXPERIMENTS
    configs = [c for c in bench_configs(experiments=experiments, tree_counts=tuple(n for n in (1, 4, 16, 100) if n <= max_trees),
                                        lod_tree_counts=tuple(n for n in (100, 1000) if n <= max_trees) or (max_trees,))
               if c.trees <= max_trees]
    from dataclasses import replace as _replace

    configs = [_replace(c, lod_scale=lod_scale, shadow_lod_offset=lod_shadow_offset, impostors=lod_impostors)
               if c.lod else c for c in configs]
    if size:
        try:
            w, h = (int(x) for x in size.lower().split("x"))
        except ValueError:
            raise CanopyError(f"--size {size!r}: write WIDTHxHEIGHT, e.g. 320x240") from None
        w, h = check_image_size(w, h, name="--size", max_side=MAX_FRAMEBUFFER, fix="give a smaller --size")
        configs = [_replace(c, width=w, height=h) for c in configs]
    with Progress(transient=True, console=Console(stderr=True)) as bar:
        task = bar.add_task("bench", total=len(configs))
        report = run_bench(tree=tree, configs=configs, frames=frames, warmup=warmup, params=shading_params,
                           timers=timers, floor=floor, flush_every=flush_every,
                           progress=lambda k, n, cfg: bar.update(task, completed=k, description=cfg.name))
    table = Table("experiment", "configuration", "throughput ms", "FPS", "latency ms", "CPU ms", "floor ms",
                  "x floor", "GPU ms", title=f"canopy bench — {report['gl_renderer']}")
    for r in report["results"]:
        if r["skipped"]:
            table.add_row(r["experiment"], r["name"], *("-",) * 6, f"skipped: {r['skipped']}")
            continue
        fl = r.get("floor")
        table.add_row(r["experiment"], r["name"], f"{r['throughput_ms']:.2f}", f"{r['fps']:.1f}",
                      f"{r['latency_ms']:.2f}", f"{r['cpu_ms']:.2f}",
                      f"{fl['throughput_ms']:.2f}" if fl else "-",
                      f"{r['ratio_to_floor']:.2f}" if fl else "-",
                      f"{r['gpu_total_ms']:.2f}" if r["gpu_total_ms"] is not None else "-")
    Console().print(table)
    typer.echo(f"wrote {write_bench(report, out)} ({report['gl_renderer']})")


@app.command()
def tune(spec: Path = typer.Argument(None, help="tuning spec .toml (see docs/tuning.md); or use --preset"),
         out: Path = typer.Option(..., "--out", help="output folder: study.db, tuned.toml, metrics.json, report.html"),
         preset: str = typer.Option(None, help="a bundled spec: ao, leaf or shadows"),
         trials: int = typer.Option(None, help="completed trials the study should hold (default: the spec's)"),
         timeout: float = typer.Option(None, help="stop starting new trials after this many seconds"),
         storage: str = typer.Option(None, help="optuna storage URL (default: sqlite:///OUT/study.db)"),
         study_name: str = typer.Option(None, "--study-name", help="study name (default: canopy-tune-SPECNAME)"),
         sampler: str = typer.Option(None, help="tpe, cmaes or random (default: the spec's, else tpe)"),
         worker: int = typer.Option(0, help="this process's index when several share one study (seeds differ)"),
         size: int = typer.Option(None, help="presets only: image side in pixels (default 128)"),
         spp: int = typer.Option(None, help="presets only: reference samples per pixel"),
         variant: str = typer.Option(None, help="Mitsuba variant (default: detected)"),
         quiet: bool = typer.Option(False, "--quiet", help="no progress output"),
         workers: int = typer.Option(None, "--workers", help="render the references on a local Dask cluster of N worker processes"),
         scheduler: str = typer.Option(None, "--scheduler", help="render the references on the Dask cluster at this address (tcp://HOST:PORT)")) -> None:
    """Fit the real-time shading parameters to path-traced references (optuna; resumable SQLite study)."""
    from comparison.executor import check_executor_options

    workers, scheduler = check_executor_options(workers=workers, scheduler=scheduler)
    from comparison.tune.run import run_tune
    from comparison.tune.spec import SAMPLERS, load_spec

    if (spec is None) == (preset is None):
        raise CanopyError("canopy tune: give a SPEC.toml or --preset ao|leaf|shadows (one of them)")
    if sampler is not None and sampler not in SAMPLERS:
        raise CanopyError(f"--sampler {sampler!r}: use {', '.join(SAMPLERS)}")
    if worker < 0:
        raise CanopyError(f"--worker {worker}: must be >= 0")
    if spec is not None:
        if size is not None or spp is not None:
            raise CanopyError("--size and --spp apply to --preset only; a spec file names its own sizes and spp")
        the_spec = load_spec(spec)
    else:
        from comparison.tune.presets import preset as get_preset

        if size is not None and not 16 <= size <= 4096:
            raise CanopyError(f"--size {size}: use 16 to 4096 pixels")
        if spp is not None and spp < 8:
            raise CanopyError(f"--spp {spp}: use at least 8")
        the_spec = get_preset(preset, size=size or 128, spp=spp)
    result = run_tune(the_spec, out, trials=trials, timeout=timeout, storage=storage, study_name=study_name,
                      sampler=sampler, worker=worker, variant=variant, quiet=quiet, workers=workers,
                      scheduler=scheduler)
    if result.get("interrupted"):
        raise typer.Exit(code=130)
    typer.echo(f"tune {the_spec.name}: train {result['train']['default']:.5g} -> {result['train']['tuned']:.5g}, "
               f"held out {result['held_out']['default']:.5g} -> {result['held_out']['tuned']:.5g} "
               f"({result['trials']['completed']} trials)")
    typer.echo(f"tuned: {(Path(out) / 'tuned.toml').resolve()}")
    typer.echo(f"report: {(Path(out) / 'report.html').resolve()}")


@app.command()
def sweep(spec: Path = typer.Argument(..., help="sweep spec .toml: a grid or a seeded random sample (comparison/sweep.py)"),
          out: Path = typer.Option(..., "--out", help="output folder: results.parquet, results.csv, plots/, report.html"),
          variant: str = typer.Option(None, help="Mitsuba variant (default: detected, per worker)"),
          quiet: bool = typer.Option(False, "--quiet", help="no progress output"),
          workers: int = typer.Option(None, "--workers", help="render the references on a local Dask cluster of N worker processes"),
          scheduler: str = typer.Option(None, "--scheduler", help="render the references on the Dask cluster at this address (tcp://HOST:PORT)")) -> None:
    """The leaf comparison over a grid or random sample of parameters: a tidy table and plots per metric."""
    from comparison.executor import check_executor_options
    from comparison.sweep import check_sweep_options, run_sweep
    from scenes.mitsuba_variant import check_variant_name

    check_variant_name(variant)
    workers, scheduler = check_executor_options(workers=workers, scheduler=scheduler)
    the_spec, out = check_sweep_options(spec, out)
    result = run_sweep(the_spec, out, workers=workers, scheduler=scheduler, variant=variant, quiet=quiet)
    typer.echo(f"sweep {result['name']}: {result['points']} points in {result['seconds']:.1f} s")
    typer.echo(f"table: {Path(result['table']).resolve()}")
    typer.echo(f"report: {Path(result['report']).resolve()}")


def main() -> None:
    """Console-script entry point: run the app; bad input ends in one line and exit 2, SIGINT / SIGTERM in a
    clean stop with exit 130 / 143 (:func:`scenes.signals.run_cli`)."""
    from scenes.signals import main as run_main

    run_main(app)


if __name__ == "__main__":
    main()
