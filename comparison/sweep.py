"""``canopy sweep SPEC.toml --out DIR``: the leaf comparison over a grid or a seeded random sample of
scene and render parameters (leaf thickness x sun elevation x leaf shader, ...).

Every point goes through the leaf study's harness (:mod:`comparison.leaf_study`, thesis section 3.5:
one procedural leaf lit by a sun of unit irradiance, seen from its unlit side; the path-traced volume
leaf with boundary next-event estimation against a real-time or NumPy leaf model,
:func:`comparison.leaf_study.leaf_point_scores`). The references are :class:`comparison.executor.RenderTask` s,
so ``--workers`` / ``--scheduler`` fan them out; the real-time renders stay here.

The spec::

    name = "thickness-sun-shader"
    mode = "grid"            # every combination; or "random": `samples` points drawn with `seed`
    samples = 12             # random only
    seed = 1                 # random only
    [base]                   # fixed values of the point (defaults: the quick leaf study)
    resolution = 32
    spp = 512
    [parameters]             # swept: a list of values; random mode also takes {min = , max = } (uniform)
    thickness_scale = [0.5, 1.0, 2.0]
    elevation_deg = [15.0, 45.0, 75.0]
    shader = ["hl2-510nm", "lambertian"]

Point parameters (:data:`PARAMETERS`): ``species``, ``thickness_scale`` (the leaf's thickness map
scaled, same coefficients), ``elevation_deg`` (above the lit side), ``azimuth_deg``, ``side`` (lit side),
``shader`` (:data:`comparison.leaf_study.POINT_SHADERS`), ``spp``, ``resolution`` (texels), ``seed``
(the reference's). Output: ``DIR/results.parquet`` and ``DIR/results.csv`` (one row per point: its
parameters, its metrics, the reference's host, variant and seconds), ``DIR/plots/METRIC-vs-PARAM.png``
(matplotlib) and ``DIR/report.html``; the folder is replaced atomically.
"""

from __future__ import annotations

import html
import itertools
import json
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from scenes.errors import CanopyError

__all__ = ["SweepSpec", "PARAMETERS", "METRICS", "load_sweep_spec", "sweep_points", "run_sweep"]

#: parameter -> (type, default); defaults are the quick leaf study's
PARAMETERS = {
    "species": (str, "broadleaf"),
    "thickness_scale": (float, 1.0),
    "elevation_deg": (float, 45.0),
    "azimuth_deg": (float, 30.0),
    "side": (str, "front"),
    "shader": (str, "hl2-510nm"),
    "spp": (int, 512),
    "resolution": (int, 32),
    "seed": (int, 1),
}
#: the metrics of each point (:func:`comparison.leaf_study.leaf_point_scores`)
METRICS = ("relmse", "flip_ldr", "ciede2000_mean", "within_3pct", "luminance_ratio", "within_3pct_noise_ceiling")
MAX_POINTS = 100_000


@dataclass(frozen=True)
class SweepSpec:
    name: str
    mode: str
    base: tuple
    parameters: tuple          # ((name, values list | (min, max)), ...)
    samples: int = 0
    seed: int = 0
    path: str = ""


def _check_value(name: str, value, where: str):
    from comparison.leaf_study import POINT_SHADERS
    from scenes.leaf_material import LEAF_MATERIALS

    kind, _ = PARAMETERS[name]
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if not isinstance(value, kind) or isinstance(value, bool):
        raise CanopyError(f"{where}: {name} = {value!r}: expected {kind.__name__}")
    bad = {
        "species": lambda v: v not in LEAF_MATERIALS,
        "thickness_scale": lambda v: not 0.05 <= v <= 20.0,
        "elevation_deg": lambda v: not 0.5 <= v <= 90.0,
        "azimuth_deg": lambda v: not -360.0 <= v <= 360.0,
        "side": lambda v: v not in ("front", "back"),
        "shader": lambda v: v not in POINT_SHADERS,
        "spp": lambda v: not 2 <= v <= 1 << 20,
        "resolution": lambda v: not 8 <= v <= 512,
        "seed": lambda v: not 0 <= v <= 400_000,
    }[name](value)
    if bad:
        allowed = {"species": ", ".join(sorted(LEAF_MATERIALS)), "thickness_scale": "0.05 to 20",
                   "elevation_deg": "0.5 to 90", "azimuth_deg": "-360 to 360", "side": "front, back",
                   "shader": ", ".join(POINT_SHADERS), "spp": "2 to 1048576", "resolution": "8 to 512",
                   "seed": "0 to 400000"}[name]
        raise CanopyError(f"{where}: {name} = {value!r} is out of range; use {allowed}")
    return value


def load_sweep_spec(path: str | Path) -> SweepSpec:
    """Read and check a sweep spec (module docstring); one-line :class:`CanopyError` naming the file."""
    from scenes.tomlfile import read_toml

    path = Path(path)
    data = read_toml(path, missing="no such sweep spec; write one (docs in comparison/sweep.py, example "
                                   "docs/sweep-example.toml)")
    unknown = sorted(set(data) - {"name", "mode", "samples", "seed", "base", "parameters"})
    if unknown:
        raise CanopyError(f"{path}: unknown key(s) {', '.join(unknown)}; use name, mode, samples, seed, [base], "
                          f"[parameters]")
    mode = data.get("mode", "grid")
    if mode not in ("grid", "random"):
        raise CanopyError(f"{path}: mode = {mode!r}; use \"grid\" or \"random\"")
    base, params = data.get("base", {}), data.get("parameters", {})
    if not isinstance(base, dict) or not isinstance(params, dict):
        raise CanopyError(f"{path}: [base] and [parameters] must be tables")
    if not params:
        raise CanopyError(f"{path}: [parameters] is empty; name at least one parameter to sweep "
                          f"({', '.join(PARAMETERS)})")
    for name in list(base) + list(params):
        if name not in PARAMETERS:
            raise CanopyError(f"{path}: unknown parameter {name!r}; choose from {', '.join(PARAMETERS)}")
    both = sorted(set(base) & set(params))
    if both:
        raise CanopyError(f"{path}: {', '.join(both)} both in [base] and [parameters]; keep one")
    checked_base = tuple((k, _check_value(k, v, f"{path} [base]")) for k, v in base.items())
    checked = []
    for name, values in params.items():
        where = f"{path} [parameters]"
        if isinstance(values, dict):
            if mode != "random" or set(values) != {"min", "max"} or PARAMETERS[name][0] is str:
                raise CanopyError(f"{where}: {name} = {values!r}: a {{min, max}} range needs mode = \"random\" "
                                  f"and a numeric parameter; else give a list of values")
            lo, hi = (_check_value(name, values[k], where) for k in ("min", "max"))
            if lo > hi:
                raise CanopyError(f"{where}: {name}: min {lo!r} > max {hi!r}")
            checked.append((name, (lo, hi)))
        elif isinstance(values, list) and values:
            checked.append((name, [_check_value(name, v, where) for v in values]))
        else:
            raise CanopyError(f"{where}: {name} = {values!r}: give a non-empty list of values")
    samples = data.get("samples", 0)
    seed = data.get("seed", 0)
    if mode == "random":
        from scenes.limits import check_int, check_seed

        samples = check_int(samples, name=f"{path}: samples", minimum=1, maximum=MAX_POINTS)
        seed = check_seed(seed, name=f"{path}: seed")
    else:
        n = int(np.prod([len(v) for _, v in checked]))
        if n > MAX_POINTS:
            raise CanopyError(f"{path}: the grid has {n} points (most {MAX_POINTS}); sweep fewer values or use "
                              f"mode = \"random\"")
    name = data.get("name", path.stem)
    if not isinstance(name, str) or not name:
        raise CanopyError(f"{path}: name = {name!r}: give a non-empty string")
    return SweepSpec(name=name, mode=mode, base=checked_base, parameters=tuple(checked), samples=int(samples),
                     seed=int(seed), path=str(path))


def sweep_points(spec: SweepSpec) -> list[dict]:
    """The points of ``spec``: every grid combination, or ``samples`` seeded random draws (a list's values
    uniformly, a range uniformly in [min, max]; whole numbers rounded)."""
    fixed = {k: d for k, (_, d) in PARAMETERS.items()}
    fixed.update(dict(spec.base))
    names = [n for n, _ in spec.parameters]
    if spec.mode == "grid":
        combos = itertools.product(*[v for _, v in spec.parameters])
        return [{**fixed, **dict(zip(names, c))} for c in combos]
    rng = np.random.default_rng(spec.seed)
    points = []
    for _ in range(spec.samples):
        p = dict(fixed)
        for name, values in spec.parameters:
            if isinstance(values, tuple):
                v = float(rng.uniform(values[0], values[1]))
                p[name] = int(round(v)) if PARAMETERS[name][0] is int else v
            else:
                p[name] = values[int(rng.integers(len(values)))]
        points.append(p)
    return points


# ----------------------------------------------------------------------------------------------------
# one point


class _Leaves:
    """Textures, material and volume mesh per (species, seed, resolution, thickness scale), built once."""

    def __init__(self):
        self._cache: dict = {}

    def get(self, p: dict):
        from comparison.leaf_study import QUICK_LEAF_STUDY
        from reference.leaf import volume_leaf_mesh
        from scenes.leaf_material import leaf_material
        from scenes.textures import generate_leaf_textures

        key = (p["species"], p["resolution"], p["thickness_scale"])
        if key not in self._cache:
            study = QUICK_LEAF_STUDY
            textures = generate_leaf_textures(seed=study.seed, resolution=p["resolution"], species=p["species"])
            if p["thickness_scale"] != 1.0:
                textures = replace(textures, thickness=(textures.thickness * p["thickness_scale"]).astype(
                    textures.thickness.dtype), name=f"{textures.name}-thick{p['thickness_scale']:g}")
            grid = max(study.grid * p["resolution"] // study.resolution, 16)
            self._cache[key] = (textures, leaf_material(p["species"]), volume_leaf_mesh(textures, grid=grid))
        return self._cache[key]


def _task(p: dict, leaves: _Leaves):
    from comparison.executor import RenderTask
    from comparison.leaf_study import sun_vector

    textures, material, mesh = leaves.get(p)
    seen = "back" if p["side"] == "front" else "front"
    return RenderTask(fn="comparison.executor:volume_leaf",
                      label=f"sweep e{p['elevation_deg']:g} a{p['azimuth_deg']:g} {p['side']} t{p['thickness_scale']:g}",
                      kwargs=dict(textures=textures, material=material,
                                  sun_direction=sun_vector(p["elevation_deg"], p["azimuth_deg"], p["side"]),
                                  width=p["resolution"], height=p["resolution"], spp=p["spp"],
                                  camera=f"orthographic-{seen}", estimator="boundary-nee", mesh=mesh,
                                  model="transport", seed=p["seed"] * 7919))


# ----------------------------------------------------------------------------------------------------
# the run


def check_sweep_options(spec_path: str | Path, out: str | Path) -> tuple[SweepSpec, Path]:
    """The spec and the output folder, checked before any work."""
    from comparison.validate import check_replaceable
    from scenes.limits import check_output_dir

    spec = load_sweep_spec(spec_path)
    out = check_output_dir(out, name="--out")
    check_replaceable(out)
    return spec, out


def run_sweep(spec: SweepSpec, out_dir: str | Path, *, workers: int | None = None, scheduler: str | None = None,
              variant: str | None = None, executor=None, console=None, quiet: bool = False) -> dict:
    """Run every point of ``spec`` and write the table, plots and report into ``out_dir`` (replaced
    atomically). Returns ``{"rows": [...], "table": path, ...}``."""
    from rich.console import Console

    from comparison.executor import check_executor_options, open_executor
    from comparison.validate import check_replaceable
    from scenes.atomic import atomic_dir

    workers, scheduler = check_executor_options(workers=workers, scheduler=scheduler)
    points = sweep_points(spec)
    out_dir = Path(out_dir)
    check_replaceable(out_dir)
    console = console or Console(stderr=True, quiet=quiet)
    with atomic_dir(out_dir) as staging:
        if executor is not None:
            return _run_into(spec, points, staging, out_dir, executor=executor, console=console, variant=variant)
        with open_executor(workers=workers, scheduler=scheduler, variant=variant, console=console) as ex:
            return _run_into(spec, points, staging, out_dir, executor=ex, console=console, variant=variant)


def _run_into(spec, points, staging: Path, final: Path, *, executor, console, variant) -> dict:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from comparison.executor import InProcess
    from comparison.leaf_study import leaf_point_scores, sun_vector
    from reference.variant import activate

    t0 = time.perf_counter()
    mark = executor.mark()
    with console.status("probing Mitsuba variants (cached after the first run)"):
        activate(variant)
    leaves = _Leaves()
    tasks = [_task(p, leaves) for p in points]
    if not isinstance(executor, InProcess):
        executor.prefetch(tasks)
        executor.wait_all(console=console)
    rows = []
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, console=console, transient=True) as bar:
        t = bar.add_task(f"sweep {spec.name}", total=len(points))
        for i, (p, task) in enumerate(zip(points, tasks)):
            bar.update(t, description=f"sweep {spec.name}: {task.label} {p['shader']}")
            arrays = executor.get(task)
            textures, material, _ = leaves.get(p)
            scores = leaf_point_scores(textures, material, sun_vector(p["elevation_deg"], p["azimuth_deg"], p["side"]),
                                       resolution=p["resolution"], shader=p["shader"], reference=arrays["mean"],
                                       variance=arrays["variance"], dof=p["spp"] - 1)
            where = executor.record_of(task) or {}
            rows.append({"point": i, **p, **{m: float(scores.get(m, float("nan"))) for m in METRICS},
                         "reference_host": where.get("host"), "reference_variant": where.get("variant"),
                         "reference_seconds": float(where.get("seconds", float("nan"))),
                         "reference_cached": bool(where.get("cached", False))})
            bar.advance(t)
    swept = [n for n, _ in spec.parameters]
    files = _write_table(staging, rows)
    plots = _plots(staging, rows, swept)
    seconds = time.perf_counter() - t0
    summary = {"name": spec.name, "mode": spec.mode, "points": len(rows), "swept": swept, "spec": spec.path,
               "seconds": seconds, "references": executor.report(since=mark)}
    from scenes.atomic import write_text

    write_text(staging / "sweep.json", json.dumps({**summary, "rows": rows}, indent=2, default=str))
    _report(staging, summary, rows, plots)
    return {**summary, "rows": rows, "table": str(final / files["parquet"]), "csv": str(final / files["csv"]),
            "plots": {k: str(final / v) for k, v in plots.items()}, "report": str(final / "report.html")}


def _columns(rows: list[dict]) -> list[str]:
    return list(rows[0]) if rows else []


def _write_table(out: Path, rows: list[dict]) -> dict[str, str]:
    """``results.parquet`` (pyarrow) and ``results.csv``: one row per point, tidy."""
    import csv
    import io

    import pyarrow as pa
    import pyarrow.parquet as pq

    from scenes.atomic import atomic_path, write_text

    cols = _columns(rows)
    table = pa.table({c: [r[c] for r in rows] for c in cols})
    with atomic_path(out / "results.parquet") as tmp:
        pq.write_table(table, tmp)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})
    write_text(out / "results.csv", buf.getvalue())
    return {"parquet": "results.parquet", "csv": "results.csv"}


def _plots(out: Path, rows: list[dict], swept: list[str]) -> dict[str, str]:
    """One PNG per metric and swept parameter: the metric at each value (categorical parameters as
    positions), every point shown, the mean per value joined by a line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from scenes.atomic import atomic_path

    files = {}
    for metric in METRICS:
        for param in swept:
            values = [r[param] for r in rows]
            ys = np.array([r[metric] for r in rows], dtype=np.float64)
            if not np.isfinite(ys).any():
                continue
            categorical = isinstance(values[0], str)
            levels = sorted(set(values), key=lambda v: (str(type(v)), v))
            xs = np.array([levels.index(v) if categorical else float(v) for v in values], dtype=np.float64)
            fig, ax = plt.subplots(figsize=(4.6, 3.2))
            ax.scatter(xs, ys, s=14, alpha=0.7)
            lx = np.arange(len(levels), dtype=np.float64) if categorical else np.array(levels, dtype=np.float64)
            means = [np.nanmean(ys[xs == x]) if np.isfinite(ys[xs == x]).any() else np.nan for x in lx]
            ax.plot(lx, means, "-", lw=1.0, color="C1", label="mean")
            if categorical:
                ax.set_xticks(lx, [str(v) for v in levels], fontsize=7)
            ax.set_xlabel(param)
            ax.set_ylabel(metric)
            if metric == "relmse" and np.nanmin(ys) > 0:
                ax.set_yscale("log")
            ax.legend(fontsize=7)
            fig.tight_layout()
            name = f"plots/{metric}-vs-{param}.png"
            with atomic_path(out / name) as tmp:
                fig.savefig(tmp, dpi=100, format="png")
            plt.close(fig)
            files[f"{metric} vs {param}"] = name
    return files


def _report(out: Path, summary: dict, rows: list[dict], plots: dict[str, str]) -> None:
    from scenes.atomic import write_text

    cols = _columns(rows)

    def cell(v) -> str:
        return f"{v:.4g}" if isinstance(v, float) else html.escape(str(v))

    head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
    body = "\n".join("<tr>" + "".join(f"<td>{cell(r[c])}</td>" for c in cols) + "</tr>" for r in rows)
    figs = "\n".join(f'<figure><img src="{html.escape(p)}" alt="{html.escape(k)}"><figcaption>{html.escape(k)}'
                     f"</figcaption></figure>" for k, p in plots.items())
    hosts = sorted({(t["host"], t["variant"]) for t in summary["references"]["tasks"]})
    text = f"""<!doctype html>
<html><head><meta charset="utf-8"><title>canopy sweep {html.escape(summary['name'])}</title>
<style>body{{font-family:sans-serif;margin:1.5em}} table{{border-collapse:collapse;font-size:12px}}
td,th{{border:1px solid #ccc;padding:2px 6px}} figure{{display:inline-block;margin:6px}}</style></head>
<body><h1>canopy sweep: {html.escape(summary['name'])}</h1>
<p>{summary['points']} points ({html.escape(summary['mode'])}) over {html.escape(', '.join(summary['swept']))};
the leaf study's harness (thesis section 3.5) per point; {summary['seconds']:.1f} s. References on
{html.escape(summary['references']['executor'])}: {html.escape('; '.join(f'{h} ({v})' for h, v in hosts))}.
Table: <a href="results.parquet">results.parquet</a>, <a href="results.csv">results.csv</a>.</p>
<h2>Each metric against each swept parameter</h2>
{figs}
<h2>Points</h2>
<table><tr>{head}</tr>
{body}
</table></body></html>
"""
    write_text(out / "report.html", text)
