"""Where the path-traced references run: in this process, on a local Dask cluster, or on a remote one.

The unit of work is one reference render (:class:`RenderTask`): a render function of ``reference``
(a scene render with :func:`reference.render.render_reference`, a volume leaf with
:func:`reference.leaf.render_volume_leaf`, irradiance probes with :func:`reference.probes.irradiance_probes`)
with all its arguments: scene, camera, sun, spp, seed, Mitsuba variant and the reference's options.
It returns the image and its variance to the client, which stores them in the content-addressed asset
cache (:mod:`scenes.cache`) under the task's hash, so workers need no shared file system. The real-time
renders stay on the client, which holds the one GL context.

* :class:`InProcess` (the default) renders each reference when it is asked for, in this process, as
  before: same tasks, same seeds, so the metrics of every path are bit-identical;
* :class:`DaskExecutor` submits every task of a run up front (:meth:`Executor.prefetch`) to a
  ``dask.distributed`` cluster: a ``LocalCluster`` of ``workers`` processes (``--workers N``) or an existing
  scheduler (``--scheduler tcp://HOST:PORT``); one rich bar is fed by task completions.

Each worker activates its own Mitsuba variant with the existing probe (:func:`reference.variant.activate`:
``cuda_ad_rgb`` on a GPU worker, ``llvm_ad_rgb`` otherwise) unless the run names one (``--variant``);
:attr:`Executor.records` keeps each task's host, process and variant for the report. Faults: a worker
killed mid-task is retried elsewhere by the scheduler, and nothing is cached until the client holds the
whole result (atomic entries); a scheduler that cannot be reached is a one-line :class:`CanopyError`
naming the address within :data:`CONNECT_TIMEOUT_S`; Ctrl-C (:class:`scenes.signals.Interrupted`) cancels
the outstanding tasks; a worker whose Canopy differs (:func:`canopy_version`: the package version and a
digest of the rendering sources) is refused with both versions named.
"""

from __future__ import annotations

import hashlib
import importlib
import json
import os
import socket
import threading
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field, fields, is_dataclass
from pathlib import Path

import numpy as np

from scenes.errors import CanopyError

__all__ = ["RenderTask", "Executor", "InProcess", "DaskExecutor", "open_executor", "check_executor_options",
           "canopy_version", "check_worker_versions", "run_task", "task_digest", "CONNECT_TIMEOUT_S", "MAX_WORKERS",
           "VersionMismatch"]

#: a scheduler that does not answer within this many seconds is reported unreachable
CONNECT_TIMEOUT_S = 5.0
#: most worker processes of ``--workers``
MAX_WORKERS = 512
#: the entry layout of a cached task result (a change re-renders every entry)
RESULT_FORMAT = 1
#: environment variable: Dr.Jit threads per worker process (set by ``--workers`` so N workers share the cores)
ENV_WORKER_THREADS = "CANOPY_WORKER_THREADS"

_version_cache: str | None = None


def _source_digest() -> str:
    """SHA-256 (12 hex digits) of the sources that determine a reference render: ``scenes``, ``reference``
    and this module."""
    import reference
    import scenes

    h = hashlib.sha256()
    files = []
    for pkg in (scenes, reference):
        root = Path(pkg.__file__).resolve().parent
        files += sorted(p for p in root.rglob("*") if p.suffix in (".py", ".toml") and "__pycache__" not in p.parts)
    files.append(Path(__file__).resolve())
    for p in files:
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:12]


def canopy_version() -> str:
    """``<package version>+<source digest>``: two workers render alike only when these are equal."""
    global _version_cache
    if _version_cache is None:
        from importlib import metadata

        try:
            v = metadata.version("canopy")
        except metadata.PackageNotFoundError:
            v = "unknown"
        _version_cache = f"{v}+{_source_digest()}"
    return _version_cache


class VersionMismatch(RuntimeError):
    """Raised on a worker whose :func:`canopy_version` differs from the client's."""


# ----------------------------------------------------------------------------------------------------
# the task and its hash


def _canonical(obj):
    """A JSON-serialisable, content-determined form of ``obj`` (arrays by checksum, dataclasses by fields)."""
    if obj is None or isinstance(obj, (bool, int, str)):
        return obj
    if isinstance(obj, float):
        return repr(obj)
    if isinstance(obj, (np.integer, np.floating, np.bool_)):
        return _canonical(obj.item())
    if isinstance(obj, np.ndarray):
        a = np.ascontiguousarray(obj)
        return {"__array__": hashlib.sha256(a.tobytes()).hexdigest(), "dtype": str(a.dtype), "shape": list(a.shape)}
    if isinstance(obj, Mapping):
        return {"__map__": sorted((str(k), _canonical(v)) for k, v in obj.items())}
    if isinstance(obj, (list, tuple)):
        return [_canonical(v) for v in obj]
    if isinstance(obj, (set, frozenset)):
        return sorted(json.dumps(_canonical(v), sort_keys=True) for v in obj)
    if callable(getattr(obj, "digest", None)):  # e.g. scenes.textures.LeafTextureSet
        return {"__type__": type(obj).__qualname__, "digest": obj.digest()}
    if is_dataclass(obj):
        return {"__type__": type(obj).__qualname__,
                "fields": [(f.name, _canonical(getattr(obj, f.name))) for f in fields(obj)]}
    if isinstance(obj, Path):
        return str(obj)
    return {"__type__": type(obj).__qualname__, "repr": repr(obj)}


def task_digest(*parts: object) -> str:
    """A 24-hex-digit hash of ``parts`` (:func:`_canonical`)."""
    blob = json.dumps([_canonical(p) for p in parts], sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:24]


@dataclass(frozen=True)
class RenderTask:
    """One reference render: ``fn`` (``"module:function"``, returning a mapping of arrays) called with
    ``kwargs`` on a worker whose Mitsuba variant is ``variant`` (None: the worker's best). ``label``
    names it in the progress and the report; ``kind`` is its asset-cache folder. ``key``: an explicit
    cache key (else :meth:`cache_key` hashes everything the result depends on)."""

    fn: str
    kwargs: dict
    label: str
    kind: str = "reference-task"
    variant: str | None = None
    key: str | None = None

    def cache_key(self) -> str:
        if self.key is not None:
            return self.key
        from importlib import metadata

        try:
            mitsuba = metadata.version("mitsuba")
        except metadata.PackageNotFoundError:
            mitsuba = "missing"
        return task_digest(RESULT_FORMAT, self.fn, self.kwargs, self.variant or "auto", canopy_version(), mitsuba)


# ----------------------------------------------------------------------------------------------------
# the worker side


_threads_set = False


def _activate(variant: str | None) -> str:
    from reference.variant import activate, active_variant

    global _threads_set
    current = active_variant()
    if current is None or (variant is not None and variant != current):
        current = activate(variant)
    if not _threads_set:
        _threads_set = True
        n = os.environ.get(ENV_WORKER_THREADS)
        if n and current != "scalar_rgb":
            import drjit as dr

            dr.set_thread_count(max(int(n), 1))
    return current


def run_task(task: RenderTask, client_version: str | None = None, *, progress=None) -> dict:
    """Run ``task`` here (on a worker, or in the client for :class:`InProcess`): its arrays plus where and how it
    ran (``host``, ``pid``, ``variant``, ``seconds``). A ``client_version`` unlike this process's
    :func:`canopy_version` raises :class:`VersionMismatch` naming both. ``progress`` (in process only) goes
    to the render function's own ``progress`` callback."""
    mine = canopy_version()
    if client_version is not None and client_version != mine:
        raise VersionMismatch(f"worker {socket.gethostname()} (pid {os.getpid()}) runs Canopy {mine}, the client "
                              f"Canopy {client_version}; install the same Canopy on every worker")
    variant = _activate(task.variant)
    module, name = task.fn.split(":")
    fn = getattr(importlib.import_module(module), name)
    t0 = time.perf_counter()
    extra = {"progress": progress} if progress is not None else {}
    arrays = {k: np.asarray(v) for k, v in fn(**task.kwargs, **extra).items()}
    return {"arrays": arrays, "host": socket.gethostname(), "pid": os.getpid(), "variant": variant,
            "seconds": time.perf_counter() - t0}


# the render functions a task names: small adapters returning arrays


def scene_reference(**kwargs) -> dict[str, np.ndarray]:
    """:func:`reference.render.render_reference` as arrays: ``mean``, ``variance``, ``spp``, ``passes``."""
    from reference.render import render_reference

    scene = kwargs.pop("scene")
    img = render_reference(scene, **kwargs)
    return {"mean": img.mean, "variance": img.variance, "spp": np.array(img.spp), "passes": np.array(img.passes)}


def volume_leaf(**kwargs) -> dict[str, np.ndarray]:
    """:func:`reference.leaf.render_volume_leaf` as arrays: ``mean``, ``variance``."""
    from reference.leaf import render_volume_leaf

    textures, material = kwargs.pop("textures"), kwargs.pop("material")
    mean, var = render_volume_leaf(textures, material, **kwargs)
    return {"mean": mean, "variance": var}


def probes(**kwargs) -> dict[str, np.ndarray]:
    """:func:`reference.probes.irradiance_probes` as arrays: ``E``, ``variance``."""
    from reference.probes import irradiance_probes

    scene, points, normals = kwargs.pop("scene"), kwargs.pop("points"), kwargs.pop("normals")
    e, var = irradiance_probes(scene, points, normals, **kwargs)
    return {"E": e, "variance": var}


# ----------------------------------------------------------------------------------------------------
# the client side


_META = ("host", "pid", "variant", "seconds")


def _load_entry(task: RenderTask) -> dict | None:
    from scenes.cache import cached_arrays

    class _Miss(Exception):
        pass

    def build():
        raise _Miss

    try:
        arrays, _ = cached_arrays(task.kind, task.cache_key(), build, version=RESULT_FORMAT,
                                  required=tuple(f"__{m}__" for m in _META))
    except _Miss:
        return None
    return _unpack(arrays)


def _store_entry(task: RenderTask, result: dict) -> None:
    from scenes.cache import cached_arrays

    packed = dict(result["arrays"])
    packed.update({f"__{m}__": np.array(result[m]) for m in _META})
    cached_arrays(task.kind, task.cache_key(), lambda: packed, refresh=True, version=RESULT_FORMAT)


def _unpack(arrays: Mapping[str, np.ndarray]) -> dict:
    out = {"arrays": {k: v for k, v in arrays.items() if not (k.startswith("__") and k.endswith("__"))}}
    for m in _META:
        v = arrays[f"__{m}__"].item()
        out[m] = v
    return out


@dataclass
class Executor:
    """Runs :class:`RenderTask` s and caches their results; :attr:`records` says where each ran."""

    description: str = "in-process"
    dashboard: str | None = None
    records: dict[str, dict] = field(default_factory=dict)
    #: whether results go through the asset cache (tests and benchmarks may turn it off)
    cache: bool = True
    #: the run's Mitsuba variant (``--variant``) for tasks that name none; None: each worker's best
    variant: str | None = None

    def prefetch(self, tasks: Iterable[RenderTask]) -> None:
        """Start ``tasks`` (a no-op in process: each renders when :meth:`get` asks for it)."""

    def wait_all(self, *, console=None) -> None:
        """Block until every prefetched task is done (a no-op in process)."""

    def get(self, task: RenderTask, *, progress=None) -> dict[str, np.ndarray]:
        """The arrays of ``task``: from the cache, else rendered (here or by the cluster) and cached.
        ``progress``: the render's own progress callback, where it runs in this process."""
        task = self.bind(task)
        if self.cache:
            hit = _load_entry(task)
            if hit is not None:
                self._record(task, hit, cached=True)
                return hit["arrays"]
        result = self._run(task, progress)
        if self.cache:
            _store_entry(task, result)
        self._record(task, result, cached=False)
        return result["arrays"]

    def bind(self, task: RenderTask) -> RenderTask:
        """``task`` with the run's Mitsuba variant (``--variant``) where it names none."""
        if task.variant is None and self.variant is not None:
            from dataclasses import replace

            return replace(task, variant=self.variant)
        return task

    def _run(self, task: RenderTask, progress=None) -> dict:
        return run_task(task, progress=progress)

    def record_of(self, task: RenderTask) -> dict | None:
        """Where ``task`` ran: ``label``, ``host``, ``pid``, ``variant``, ``seconds``, ``cached``."""
        rec = self.records.get(self.bind(task).cache_key())
        return None if rec is None else {k: v for k, v in rec.items() if k != "_seq"}

    def _record(self, task: RenderTask, result: dict, *, cached: bool) -> None:
        self._seq = getattr(self, "_seq", 0) + 1
        self.records[task.cache_key()] = {"label": task.label, "key": task.cache_key(), "host": result["host"],
                                          "pid": int(result["pid"]), "variant": result["variant"],
                                          "seconds": float(result["seconds"]), "cached": cached, "_seq": self._seq}

    def _touch(self, key: str) -> None:
        """Count ``key``'s record as used by the current run (:meth:`mark`)."""
        if key in self.records:
            self._seq = getattr(self, "_seq", 0) + 1
            self.records[key]["_seq"] = self._seq

    def mark(self) -> int:
        """A point in the executor's life: :meth:`report` ``since`` it lists only the tasks used after it
        (one executor may serve several runs)."""
        return getattr(self, "_seq", 0)

    def report(self, *, since: int = 0) -> dict:
        """For ``metrics.json``: where the references ran, and each task's host and variant."""
        tasks = [{k: v for k, v in r.items() if k != "_seq"} for r in self.records.values() if r["_seq"] > since]
        return {"executor": self.description, "dashboard": self.dashboard,
                "tasks": sorted(tasks, key=lambda r: r["label"])}

    def close(self) -> None:
        pass

    def __enter__(self) -> "Executor":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class InProcess(Executor):
    """Every reference rendered in this process when asked for (the default; as before)."""


class DaskExecutor(Executor):
    """Tasks on a ``dask.distributed`` cluster (:func:`open_executor` makes one)."""

    def __init__(self, client, *, description: str, cluster=None, dashboard: str | None = None, cache: bool = True,
                 retries: int = 0, variant: str | None = None):
        super().__init__(description=description, dashboard=dashboard, cache=cache, variant=variant)
        self.client = client
        self.cluster = cluster
        self.retries = retries
        self._futures: dict[str, object] = {}
        self._tasks: dict[str, RenderTask] = {}
        self._done: dict[str, dict] = {}
        self._errors: dict[str, BaseException] = {}
        self._cond = threading.Condition()
        self._collectors: list[threading.Thread] = []
        self._on_done: list[Callable[[int, int, str], None]] = []
        self.version = canopy_version()

    # -- submission

    def prefetch(self, tasks: Iterable[RenderTask]) -> None:
        new = []
        for task in map(self.bind, tasks):
            key = task.cache_key()
            if key in self._tasks:
                continue
            self._tasks[key] = task
            if self.cache:
                hit = _load_entry(task)
                if hit is not None:
                    self._record(task, hit, cached=True)
                    with self._cond:
                        self._done[key] = hit
                    continue
            new.append((key, task))
        if not new:
            return
        import warnings

        with warnings.catch_warnings():  # the tasks carry their textures and meshes (a few MB): intended
            warnings.filterwarnings("ignore", message="Sending large graph")
            futures = self.client.map(run_task, [t for _, t in new], client_version=self.version, key=[
                f"canopy-{t.label[:60]}-{k}".replace(" ", "_") for k, t in new], pure=False, retries=self.retries)
        for (key, _), fut in zip(new, futures):
            self._futures[key] = fut
        th = threading.Thread(target=self._collect, args=(dict(zip((k for k, _ in new), futures)),), daemon=True)
        th.start()
        self._collectors.append(th)

    def _collect(self, futures: dict) -> None:
        from distributed import as_completed

        by_future = {f.key: k for k, f in futures.items()}
        for fut in as_completed(list(futures.values())):
            key = by_future[fut.key]
            with self._cond:
                task = self._tasks.get(key)
            if task is None:  # cancelled and forgotten
                continue
            try:
                result = fut.result()
            except BaseException as exc:  # noqa: BLE001 (re-raised in the main thread by get)
                with self._cond:
                    self._errors[key] = exc
                    self._cond.notify_all()
                continue
            try:
                if self.cache:
                    _store_entry(task, result)
            except BaseException as exc:  # noqa: BLE001
                with self._cond:
                    self._errors[key] = exc
                    self._cond.notify_all()
                continue
            self._record(task, result, cached=False)
            with self._cond:
                self._done[key] = result
                done = len(self._done) + len(self._errors)
                total = len(self._tasks)
                self._cond.notify_all()
            for cb in list(self._on_done):
                cb(done, total, f"{task.label} ({result['host']}, {result['variant']})")

    def _wait(self, key: str) -> dict:
        while True:
            with self._cond:
                if key in self._done:
                    return self._done[key]
                if key in self._errors:
                    raise self._translate(self._errors[key], self._tasks[key])
                self._cond.wait(timeout=0.2)  # short waits: a signal reaches the main thread in between

    def _translate(self, exc: BaseException, task: RenderTask) -> BaseException:
        if isinstance(exc, CanopyError):
            return exc
        name = type(exc).__name__
        if isinstance(exc, VersionMismatch) or name == "VersionMismatch":
            return CanopyError(str(exc))
        if name == "KilledWorker":
            return CanopyError(f"reference task {task.label}: its workers died repeatedly ({exc}); check the workers' "
                               f"memory and logs")
        return CanopyError(f"reference task {task.label} failed on the cluster: {name}: "
                           f"{' '.join(str(exc).split())[:300]}")

    def wait_all(self, *, console=None) -> None:
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        keys = list(self._tasks)
        if not keys:
            return
        console = console or Console(stderr=True)
        columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
        with Progress(*columns, console=console, transient=False) as bar:
            with self._cond:
                done0 = len(self._done) + len(self._errors)
            t = bar.add_task(f"references on {self.description}", total=len(keys), completed=done0)

            def update(done: int, total: int, what: str) -> None:
                bar.update(t, completed=done, total=total, description=f"references: {what}")

            self._on_done.append(update)
            try:
                for key in keys:
                    self._wait(key)
            finally:
                self._on_done.remove(update)
            bar.update(t, completed=len(keys), description=f"references on {self.description}: done")

    def get(self, task: RenderTask, *, progress=None) -> dict[str, np.ndarray]:
        task = self.bind(task)
        key = task.cache_key()
        if key not in self._tasks:
            self.prefetch([task])
        arrays = self._wait(key)["arrays"]
        self._touch(key)
        return arrays

    # -- shutdown

    def cancel(self) -> None:
        """Cancel every task not finished yet (Ctrl-C; a failure) and forget it: asked for again, it is
        submitted again. Nothing of a cancelled task reaches the cache."""
        with self._cond:
            pending = {k: f for k, f in self._futures.items() if k not in self._done}
            for k in pending:
                self._futures.pop(k, None)
                self._tasks.pop(k, None)
                self._errors.pop(k, None)
        if pending:
            try:
                self.client.cancel(list(pending.values()), force=True)
            except Exception:  # noqa: BLE001 (the cluster may be gone already)
                pass

    def close(self) -> None:
        self.cancel()
        try:
            self.client.close(timeout=10)
        except Exception:  # noqa: BLE001
            pass
        if self.cluster is not None:
            try:
                self.cluster.close(timeout=10)
            except Exception:  # noqa: BLE001
                pass

    def __exit__(self, *exc) -> None:
        self.close()


# ----------------------------------------------------------------------------------------------------
# choosing one


def check_executor_options(*, workers: int | None = None, scheduler: str | None = None) -> tuple[int | None, str | None]:
    """``--workers`` and ``--scheduler`` checked before any work (one-line :class:`CanopyError`)."""
    from scenes.limits import check_int

    if workers is not None and scheduler is not None:
        raise CanopyError("--workers and --scheduler: give one of them (a local cluster of N processes, or an "
                          "existing scheduler's address)")
    if workers is not None:
        workers = check_int(workers, name="--workers", minimum=1, maximum=MAX_WORKERS, why="worker processes")
    if scheduler is not None:
        import re

        if not re.fullmatch(r"(tcp|tls|inproc|ucx|ws|wss)://[^\s/:]+(:\d{1,5})?/?", scheduler):
            raise CanopyError(f"--scheduler {scheduler!r}: give the scheduler's address, e.g. tcp://HOST:8786 (what "
                              f"'dask scheduler' prints)")
    return workers, scheduler


def _dashboard(client) -> str | None:
    try:
        import bokeh  # noqa: F401
    except ImportError:
        return None
    try:
        return client.dashboard_link
    except Exception:  # noqa: BLE001
        return None


def open_executor(*, workers: int | None = None, scheduler: str | None = None, console=None, cache: bool = True,
                  variant: str | None = None, threads_per_worker: int | None = None) -> Executor:
    """The executor of ``--workers`` / ``--scheduler`` (none: :class:`InProcess`). Prints the dashboard's
    address when there is one (it needs bokeh; without it, says so)."""
    workers, scheduler = check_executor_options(workers=workers, scheduler=scheduler)
    if workers is None and scheduler is None:
        return InProcess(cache=cache, variant=variant)
    import logging

    from rich.console import Console

    console = console or Console(stderr=True)
    try:
        from distributed import Client, LocalCluster
    except ImportError as exc:
        raise CanopyError(f"--workers / --scheduler need dask.distributed ({exc}); pip install distributed") from None
    cluster = None
    if workers is not None:
        cores = os.cpu_count() or 1
        threads = threads_per_worker or max(cores // workers, 1)
        for name in ("distributed", "distributed.worker", "distributed.nanny", "distributed.scheduler"):
            logging.getLogger(name).setLevel(logging.ERROR)
        with console.status(f"starting a local Dask cluster of {workers} worker processes"):
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address=":0", silence_logs=logging.ERROR,
                                   env={ENV_WORKER_THREADS: str(threads)})  # the workers' env, not ours
            client = Client(cluster)
        description = f"LocalCluster of {workers} processes"
    else:
        t0 = time.perf_counter()
        try:
            client = Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s")
        except (OSError, TimeoutError) as exc:
            raise CanopyError(f"--scheduler {scheduler}: cannot reach the Dask scheduler within "
                              f"{time.perf_counter() - t0:.0f} s ({type(exc).__name__}); start it with 'dask scheduler' "
                              f"or check the address") from None
        except ValueError as exc:
            raise CanopyError(f"--scheduler {scheduler}: {exc}") from None
        description = f"scheduler {scheduler}"
    ex = DaskExecutor(client, description=description, cluster=cluster, dashboard=_dashboard(client), cache=cache,
                      variant=variant)
    try:
        check_worker_versions(client, ex.version)
    except BaseException:
        ex.close()
        raise
    if ex.dashboard:
        console.print(f"Dask dashboard: {ex.dashboard}")
    else:
        console.print("Dask dashboard: not available (install bokeh for it: pip install 'bokeh>=3.1')")
    return ex


def _has_bokeh() -> bool:
    try:
        import bokeh  # noqa: F401
    except ImportError:
        return False
    return True


def check_worker_versions(client, version: str) -> None:
    """Refuse the run (a one-line CanopyError) when a worker connected to ``client`` (a Dask client) runs
    a Canopy other than ``version`` (:func:`canopy_version`); workers joining later are checked per task."""
    try:
        versions = client.run(canopy_version)
    except Exception as exc:  # noqa: BLE001 (a worker without Canopy at all)
        raise CanopyError(f"the Dask workers cannot run Canopy ({type(exc).__name__}: {exc}); install Canopy "
                          f"{version} on every worker") from None
    bad = {w: v for w, v in versions.items() if v != version}
    if bad:
        w, v = next(iter(sorted(bad.items())))
        raise CanopyError(f"Dask worker {w} runs Canopy {v}, this client Canopy {version}"
                          f"{f' ({len(bad) - 1} more workers differ)' if len(bad) > 1 else ''}; install the same "
                          f"Canopy on every worker")
