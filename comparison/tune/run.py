"""``canopy tune``: an optuna study of :class:`realtime.params.ShadingParams` against the references.

The study lives in SQLite (``DIR/study.db``, or any ``--storage`` URL optuna takes), so that:

* a run that stops resumes: ``--trials N`` is the number of *completed* trials the study should hold,
  and a new run adds only the missing ones. The first Ctrl-C (SIGINT) lets the trial in flight finish
  and be stored, then stops; a second one aborts that trial at once (optuna marks it failed, it does
  not count). SQLite commits each trial in one transaction, so the database stays readable;
* several processes (or machines sharing one database) can work on one study at once, optuna's
  usual pattern: each asks the storage for a trial, the total stops at N completed
  (``MaxTrialsCallback``). Give each its own ``--worker`` so that their samplers' seeds differ.

The sampler (TPE by default, CMA-ES or random) is seeded from the spec's seed, the worker and the
number of trials already in the study, so a resumed run does not re-propose the points of the first
one. The first trial of a new study is the spec's start point (every free parameter at its default),
so the best trial is never worse than the defaults on the training views.

After the trials: the default and the tuned parameters are rendered on every training and held-out
view and written to ``DIR/metrics.json``; ``DIR/tuned.toml`` holds the best values
(:func:`realtime.params.load_params` reads it); ``DIR/report.html`` (:mod:`comparison.tune.report`).
"""

from __future__ import annotations

import json
import os
import platform
import signal
import time
from importlib import metadata
from pathlib import Path

import numpy as np

from comparison.tune.engine import Evaluator, objective_value, reference_image, view_errors
from comparison.tune.spec import TuneSpec, View
from realtime.params import ShadingParams
from scenes.atomic import write_text
from scenes.errors import CanopyError

__all__ = ["run_tune", "TuneResult", "make_study"]


class TuneResult(dict):
    """``metrics.json`` as a dict, plus ``interrupted`` (True when the run stopped early)."""


def _sampler(name: str, seed: int):
    import optuna

    if name == "tpe":
        return optuna.samplers.TPESampler(seed=seed, n_startup_trials=8, multivariate=True, constant_liar=True)
    if name == "cmaes":
        return optuna.samplers.CmaEsSampler(seed=seed, n_startup_trials=1, warn_independent_sampling=False)
    return optuna.samplers.RandomSampler(seed=seed)


def make_study(spec: TuneSpec, storage_url: str, *, study_name: str | None = None, sampler: str | None = None,
               worker: int = 0):
    """Create or load the study (one-line errors for a storage that cannot be opened or a study made
    from another spec)."""
    import optuna
    from optuna.storages import RDBStorage

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    name = study_name or f"canopy-tune-{spec.name}"
    for attempt in range(6):
        try:
            storage = RDBStorage(storage_url, engine_kwargs={"connect_args": {"timeout": 60}}
                                 if storage_url.startswith("sqlite") else {})
            probe = optuna.create_study(study_name=name, storage=storage, direction="minimize", load_if_exists=True)
            break
        except Exception as exc:  # sqlalchemy / optuna errors: a bad URL, an unreadable file
            # two processes creating one new database race on its schema ("table ... already exists",
            # "UNIQUE constraint failed: alembic_version..."): the loser retries and finds it made
            from sqlalchemy.exc import IntegrityError, OperationalError

            if isinstance(exc, (IntegrityError, OperationalError)) and attempt < 5:
                time.sleep(0.3 * (attempt + 1))
                continue
            raise CanopyError(f"--storage {storage_url}: cannot open the study ({type(exc).__name__}: "
                              f"{str(exc).splitlines()[0]})") from None
    digest = probe.user_attrs.get("spec_digest")
    if digest is None:
        probe.set_user_attr("spec_digest", spec.digest())
        probe.set_user_attr("spec", json.loads(json.dumps(spec.to_dict(), default=str)))
    elif digest != spec.digest():
        raise CanopyError(f"study '{name}' in {storage_url} was made from another spec (digest {digest}, this one "
                          f"{spec.digest()}); use a new --out, --storage or --study-name")
    seed = (spec.seed * 1_000_003 + 7919 * len(probe.trials) + 104_729 * int(worker)) % (2 ** 31)
    return optuna.load_study(study_name=name, storage=storage, sampler=_sampler(sampler or spec.sampler, seed))


def _complete(study) -> list:
    from optuna.trial import TrialState

    return [t for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))]


def _params_of(spec: TuneSpec, values: dict) -> ShadingParams:
    return spec.start_params().changed(**{k: float(v) for k, v in values.items()})


def _gl_info() -> dict:
    from realtime.context import gl_info

    info = gl_info()
    return {"gl_renderer": info.renderer, "gl_vendor": info.vendor, "gl_version": info.version}


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "missing"


def run_tune(spec: TuneSpec, out_dir: str | Path, *, trials: int | None = None, timeout: float | None = None,
             storage: str | None = None, study_name: str | None = None, sampler: str | None = None,
             worker: int = 0, variant: str | None = None, console=None, quiet: bool = False,
             report: bool = True, images: bool = True, workers: int | None = None,
             scheduler: str | None = None) -> TuneResult:
    """Run (or resume) the study of ``spec``, then write ``tuned.toml``, ``metrics.json`` and
    ``report.html`` in ``out_dir`` (module docstring). ``trials``: completed trials the study should hold
    (default: the spec's); ``timeout``: seconds for this run's trials. ``workers`` / ``scheduler``: the
    path-traced references render on a Dask cluster (:mod:`comparison.executor`); the trials stay here."""
    from comparison.executor import check_executor_options

    workers, scheduler = check_executor_options(workers=workers, scheduler=scheduler)
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    console = console or Console(stderr=True, quiet=quiet)
    n_trials = int(trials if trials is not None else spec.trials)
    if n_trials < 1:
        raise CanopyError(f"--trials {n_trials}: need at least 1")
    if timeout is not None and not timeout > 0:
        raise CanopyError(f"--timeout {timeout}: must be > 0 seconds")
    t_start = time.perf_counter()
    timings: dict[str, float] = {}
    chosen_variant = None
    if spec.reference_kind == "path":
        from reference.variant import activate

        with console.status("probing Mitsuba variants (cached after the first run)"):
            chosen_variant = activate(variant)
    storage_url = storage or f"sqlite:///{(out_dir / 'study.db').resolve()}"
    study = make_study(spec, storage_url, study_name=study_name, sampler=sampler, worker=worker)
    evaluator = Evaluator(spec)
    views = spec.train + spec.held_out
    terms = tuple(k for k, _ in spec.objective)
    try:
        # ---- references, once (cached on disk for path-traced ones)
        t0 = time.perf_counter()
        refs: dict[str, np.ndarray] = {}
        columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
        from comparison.executor import InProcess, open_executor

        with open_executor(workers=workers, scheduler=scheduler, variant=variant, console=console) as executor:
            if not isinstance(executor, InProcess) and spec.reference_kind == "path":
                executor.prefetch(_reference_task(spec, v, evaluator) for v in views)
                executor.wait_all(console=console)
            with Progress(*columns, console=console, transient=True) as bar:
                task = bar.add_task("references", total=len(views))
                for v in views:
                    bar.update(task, description=f"reference {v.name}")
                    refs[v.name] = _reference(spec, v, evaluator, executor)
                    bar.advance(task)
            references_on = executor.report()
        timings["references"] = time.perf_counter() - t0

        def score(params: ShadingParams, vs: tuple[View, ...]) -> tuple[float, dict]:
            per = {}
            for v in vs:
                e = view_errors(refs[v.name], evaluator.render(v, params), terms)
                per[v.name] = {**e, "objective": objective_value(e, spec.objective)}
            return float(np.mean([p["objective"] for p in per.values()])), per

        # ---- trials
        import optuna
        from optuna.study import MaxTrialsCallback
        from optuna.trial import TrialState

        done_before = len(_complete(study))
        if not study.trials:
            study.enqueue_trial({name: float(getattr(spec.start_params(), name)) for name, lo, hi in spec.free
                                 if lo <= getattr(spec.start_params(), name) <= hi}, skip_if_exists=True)
        mine: list[int] = []
        state = {"stop": False, "sigints": 0}

        def objective(trial) -> float:
            values = {name: trial.suggest_float(name, lo, hi) for name, lo, hi in spec.free}
            value, per = score(_params_of(spec, values), spec.train)
            trial.set_user_attr("views", per)
            trial.set_user_attr("worker", int(worker))
            trial.set_user_attr("pid", os.getpid())
            return value

        def on_sigint(signum, frame):
            state["sigints"] += 1
            if state["sigints"] >= 2:
                raise KeyboardInterrupt
            state["stop"] = True
            console.print("[yellow]interrupt: finishing the trial in flight, then stopping (Ctrl-C again "
                          "aborts it)[/]")

        t0 = time.perf_counter()
        remaining = max(n_trials - done_before, 0)
        interrupted = False
        if remaining:
            previous = signal.signal(signal.SIGINT, on_sigint)
            try:
                with Progress(*columns, TextColumn("best {task.fields[best]}"), console=console,
                              transient=False) as bar:
                    best0 = _best_value(study)
                    task = bar.add_task(f"tune {spec.name}", total=n_trials, completed=done_before,
                                        best="-" if best0 is None else f"{best0:.5g}")

                    def callback(st, trial):
                        if trial.state == TrialState.COMPLETE:
                            mine.append(trial.number)
                        b = _best_value(st)
                        bar.update(task, completed=len(_complete(st)), best="-" if b is None else f"{b:.5g}")
                        if state["stop"]:
                            st.stop()

                    study.optimize(objective, n_trials=remaining, timeout=timeout, catch=(),
                                   callbacks=[MaxTrialsCallback(n_trials, states=(TrialState.COMPLETE,)), callback],
                                   gc_after_trial=False)
            except KeyboardInterrupt:
                interrupted = True
            finally:
                signal.signal(signal.SIGINT, previous)
            interrupted = interrupted or state["stop"]
        timings["trials"] = time.perf_counter() - t0
        done_now = len(_complete(study))
        if interrupted:
            console.print(f"[yellow]stopped with {done_now} of {n_trials} trials completed; run the same "
                          f"command again to resume[/]")
            return TuneResult(interrupted=True, trials_completed=done_now, trials_this_run=mine)
        if not done_now:
            raise CanopyError("no trial completed; raise --timeout or --trials")
        # ---- the default and the tuned parameters on every view
        t0 = time.perf_counter()
        best = study.best_trial
        tuned = _params_of(spec, best.params)
        default = spec.start_params()
        result = {"spec": spec.name, "spec_digest": spec.digest(), "objective": dict(spec.objective),
                  "study": study.study_name, "storage": storage_url}
        per_view: dict[str, dict] = {}
        renders: dict[str, dict] = {}
        for which, vs in (("train", spec.train), ("held_out", spec.held_out)):
            block = {}
            for label, params in (("default", default), ("tuned", tuned)):
                value, per = score(params, vs)
                block[label] = value
                for v in vs:
                    per_view.setdefault(v.name, {"set": which})[label] = per[v.name]
                    renders.setdefault(v.name, {})[label] = evaluator.render(v, params)
            result[which] = block
        result["views"] = per_view
        result["params"] = {"default": default.to_dict(), "tuned": tuned.to_dict(),
                            "free": {n: [lo, hi] for n, lo, hi in spec.free}}
        result["trials"] = {"completed": done_now, "this_run": mine, "best": best.number,
                            "best_value": float(best.value), "values": [
                                [t.number, float(t.value)] for t in sorted(_complete(study), key=lambda t: t.number)]}
        result["importances"] = _importances(study)
        timings["final_renders"] = time.perf_counter() - t0
        env = {**_gl_info(), "mitsuba_variant": chosen_variant, "canopy_version": _version("canopy"),
               "optuna_version": _version("optuna"), "python": platform.python_version(),
               "platform": platform.platform(), "machine": platform.node()}
        env["references_on"] = references_on["executor"]
        result["environment"] = env
        result["references"] = references_on
        timings["total"] = time.perf_counter() - t_start
        result["timings_s"] = timings
        if timings["trials"] > 0 and mine:
            result["trials_per_minute"] = 60.0 * len(mine) / timings["trials"]
        info = {"spec": spec.name, "spec_digest": spec.digest(), "objective": best.value,
                "objective_terms": dict(spec.objective), "trial": best.number, "trials": done_now,
                "train_default": result["train"]["default"], "train_tuned": result["train"]["tuned"],
                "held_out_default": result["held_out"]["default"], "held_out_tuned": result["held_out"]["tuned"],
                "free": [n for n, _, _ in spec.free], **{k: str(v) for k, v in env.items()}}
        from realtime.params import write_params

        write_params(tuned, out_dir / "tuned.toml", info=info)
        if images:
            result["images"] = _write_images(out_dir, refs, renders)
        write_text(out_dir / "metrics.json", json.dumps(result, indent=2, default=float))
        if report:
            from comparison.tune.report import write_tune_report

            write_tune_report(result, out_dir)
        return TuneResult(result, interrupted=False)
    finally:
        evaluator.release()


def _best_value(study):
    try:
        return float(study.best_value)
    except ValueError:
        return None


def _importances(study) -> dict[str, float]:
    """optuna's fANOVA importances (empty with too few completed trials or a single free parameter)."""
    import optuna

    if len(_complete(study)) < 4:
        return {}
    try:
        return {k: float(v) for k, v in optuna.importance.get_param_importances(study).items()}
    except (RuntimeError, ValueError, ImportError):
        return {}


def _reference_task(spec: TuneSpec, view: View, evaluator: Evaluator):
    from comparison.tune.engine import reference_task
    from reference.variant import active_variant

    if view.scene == "leaf-study":
        return evaluator.leaf_target().reference_task(spec, view, active_variant())
    return reference_task(spec, view)


def _reference(spec: TuneSpec, view: View, evaluator: Evaluator, executor=None) -> np.ndarray:
    if spec.reference_kind == "realtime":
        values = dict(dict(spec.reference).get("params", ()))
        return evaluator.render(view, ShadingParams(**values))
    if view.scene == "leaf-study":
        from comparison.metrics.tonemap import REC709_LUMINANCE
        from reference.variant import active_variant

        ref = evaluator.leaf_target().reference(spec, view, active_variant(), executor)
        inside = ref[..., 3] >= 0.999
        k = 1.0 / max(float((ref[..., :3][inside] @ REC709_LUMINANCE).mean()), 1e-30)
        evaluator.view_scale[view.name] = k
        ref = ref.copy()
        ref[..., :3] *= k
        return ref
    return reference_image(spec, view, executor=executor)


def _write_images(out_dir: Path, refs: dict, renders: dict) -> dict:
    """reference / default / tuned PNGs (tone mapped with the reference's exposure) and the relative
    error maps of both, per view."""
    from comparison.errormaps import heatmap
    from comparison.metrics import tonemap
    from comparison.metrics.compare import RELATIVE_EPSILON
    from comparison.metrics.tonemap import REC709_LUMINANCE, exposure_scale
    from scenes.imageio import write_png

    out = {}
    for k, (name, ref) in enumerate(refs.items()):
        d = out_dir / "views" / f"{k:02d}"
        scale = exposure_scale(ref[..., :3])
        files = {"reference": write_png(d / "reference.png", tonemap(ref[..., :3], scale=scale))}
        y_ref = ref[..., :3] @ REC709_LUMINANCE
        errs = {}
        for label, img in renders[name].items():
            files[label] = write_png(d / f"{label}.png", tonemap(img[..., :3], scale=scale))
            errs[label] = np.abs(img[..., :3] @ REC709_LUMINANCE - y_ref) / np.sqrt(y_ref ** 2 + RELATIVE_EPSILON)
        vmax = float(max(np.percentile(e, 99) for e in errs.values())) or 1.0
        for label, e in errs.items():
            files[f"{label}_error"] = write_png(d / f"{label}_error.png", heatmap(e, vmin=0.0, vmax=vmax))
        out[name] = {"files": {k2: str(Path(v).relative_to(out_dir)) for k2, v in files.items()},
                     "error_map_max": vmax}
    return out
