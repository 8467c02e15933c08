"""Reference renders on a Dask cluster (comparison.executor): one 2-worker LocalCluster of processes for
the module. Metrics equal to the serial run's, a killed worker's task retried elsewhere with the same
result and no partial cache entry, an unreachable scheduler, a worker of another Canopy, Ctrl-C, and
the sweep's table and plots."""

from __future__ import annotations

import os
import signal
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from scenes.errors import CanopyError

pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def cluster(mitsuba_variant):
    """A LocalCluster of 2 worker processes (the variant probe is cached before they start)."""
    from comparison.executor import open_executor

    ex = open_executor(workers=2)
    yield ex
    ex.close()


def _leaf_task(*, spp: int = 64, resolution: int = 16, seed: int = 3, elevation: float = 40.0):
    from comparison.executor import RenderTask
    from comparison.leaf_study import sun_vector
    from reference.leaf import volume_leaf_mesh
    from scenes.leaf_material import leaf_material
    from scenes.textures import generate_leaf_textures

    textures = generate_leaf_textures(seed=1, resolution=resolution, species="broadleaf")
    return RenderTask(fn="comparison.executor:volume_leaf", label=f"test leaf e{elevation:g} s{spp}",
                      kwargs=dict(textures=textures, material=leaf_material("broadleaf"),
                                  sun_direction=sun_vector(elevation, 30.0, "front"), width=resolution,
                                  height=resolution, spp=spp, camera="orthographic-back", estimator="boundary-nee",
                                  mesh=volume_leaf_mesh(textures, grid=32), model="transport", seed=seed))


def _entries(root: Path, kind: str = "reference-task") -> tuple[list[str], list[str]]:
    folder = root / kind
    names = sorted(p.name for p in folder.iterdir()) if folder.is_dir() else []
    return [n for n in names if n.endswith(".npz") and not n.startswith(".")], [n for n in names if ".~" in n]


def _small_suite():
    from comparison.suites import get_suite

    s = get_suite("quick")
    return replace(s, leaf_study=None, visibility=False, ao_probes=False, animation=False, ground_shadow=False, lod=False,
                   experiments=tuple(e for e in s.experiments if e.name.startswith("leaf"))[:2])


def test_cluster_metrics_equal_the_serial_runs(cluster, tmp_path, monkeypatch):
    from comparison.validate import run_suite

    suite = _small_suite()
    monkeypatch.setenv("CANOPY_CACHE_DIR", str(tmp_path / "serial-cache"))
    serial = run_suite(suite, tmp_path / "serial", resolution=(24, 24), spp=8, quiet=True)
    monkeypatch.setenv("CANOPY_CACHE_DIR", str(tmp_path / "client-cache"))
    dist = run_suite(suite, tmp_path / "dist", resolution=(24, 24), spp=8, quiet=True, executor=cluster)
    assert [e.name for e in dist.experiments] == [e.name for e in serial.experiments]
    for a, b in zip(serial.experiments, dist.experiments):
        assert a.metrics == b.metrics, a.name
    assert serial.references["executor"] == "in-process"
    tasks = dist.references["tasks"]
    assert dist.references["executor"] == "LocalCluster of 2 processes" and len(tasks) == 2
    assert all(t["host"] and t["variant"] == serial.environment["mitsuba_variant"] and not t["cached"]
               and t["pid"] != os.getpid() for t in tasks)
    # the client stored each result under its task's hash; the workers wrote nothing there
    entries, temps = _entries(tmp_path / "client-cache")
    assert sorted(e[:-4] for e in entries) == sorted(t["key"] for t in tasks) and not temps
    assert all(e.reference["host"] for e in dist.experiments)


def test_killed_worker_task_is_retried_elsewhere(cluster, tmp_path, monkeypatch, mitsuba_variant):
    from comparison.executor import run_task

    monkeypatch.setenv("CANOPY_CACHE_DIR", str(tmp_path / "cache"))
    task = _leaf_task(spp=2048, seed=11)
    pids = cluster.client.run(os.getpid)
    cluster.prefetch([task])
    fut = cluster._futures[task.cache_key()]
    deadline, victim = time.time() + 60, None
    while time.time() < deadline and victim is None:
        for addr, keys in cluster.client.processing().items():
            if fut.key in keys:
                victim = addr
        time.sleep(0.05)
    assert victim is not None, "the task never started"
    time.sleep(0.5)  # mid-task: importing Mitsuba or rendering
    os.kill(pids[victim], signal.SIGKILL)
    arrays = cluster.get(task)
    rec = cluster.record_of(task)
    assert rec["pid"] != pids[victim] and not rec["cached"]
    local = run_task(task)["arrays"]
    assert np.array_equal(arrays["mean"], local["mean"]) and np.array_equal(arrays["variance"], local["variance"])
    entries, temps = _entries(tmp_path / "cache")
    assert entries == [f"{task.cache_key()}.npz"] and not temps


def test_unreachable_scheduler_is_one_line_within_10_s():
    import socket

    from comparison.executor import open_executor

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    t0 = time.perf_counter()
    with pytest.raises(CanopyError) as err:
        open_executor(scheduler=address)
    assert time.perf_counter() - t0 < 10.0
    msg = str(err.value)
    assert address in msg and "\n" not in msg


def test_worker_of_another_canopy_version_is_refused(cluster):
    from comparison.executor import check_worker_versions, canopy_version

    with pytest.raises(CanopyError) as err:
        check_worker_versions(cluster.client, "0.0.1+differentsrc")
    assert canopy_version() in str(err.value) and "0.0.1+differentsrc" in str(err.value)
    # a task from a client of another version is refused by the worker that gets it, naming both
    fut = cluster.client.submit(__import__("comparison.executor", fromlist=["run_task"]).run_task,
                                _leaf_task(spp=8, seed=5), "0.0.1+differentsrc", pure=False)
    with pytest.raises(Exception) as err:
        fut.result(timeout=60)
    text = cluster._translate(err.value, _leaf_task(spp=8, seed=5))
    assert isinstance(text, CanopyError)
    assert "0.0.1+differentsrc" in str(text) and canopy_version() in str(text)


def test_ctrl_c_cancels_outstanding_tasks_and_caches_nothing_partial(cluster, tmp_path, monkeypatch):
    from scenes.signals import Interrupted, handle_signals

    monkeypatch.setenv("CANOPY_CACHE_DIR", str(tmp_path / "cache"))
    task = _leaf_task(spp=4096, seed=21, elevation=25.0)
    timer = threading.Timer(1.0, lambda: os.kill(os.getpid(), signal.SIGINT))
    with handle_signals():
        timer.start()
        with pytest.raises(Interrupted):
            cluster.get(task)
        fut = cluster._futures[task.cache_key()]
        cluster.cancel()  # what closing the executor does on the way out
    deadline = time.time() + 20
    while fut.status not in ("cancelled", "finished") and time.time() < deadline:
        time.sleep(0.1)
    assert fut.status == "cancelled"
    time.sleep(0.5)
    entries, temps = _entries(tmp_path / "cache")
    assert not entries and not temps
    assert task.cache_key() not in cluster.records


def test_sweep_table_plots_and_report(cluster, tmp_path, monkeypatch):
    import pyarrow.parquet as pq

    from comparison.sweep import METRICS, load_sweep_spec, run_sweep

    monkeypatch.setenv("CANOPY_CACHE_DIR", str(tmp_path / "cache"))
    spec_file = tmp_path / "sweep.toml"
    spec_file.write_text('name = "t"\nmode = "grid"\n[base]\nresolution = 16\nspp = 64\n'
                         '[parameters]\nelevation_deg = [30.0, 60.0]\nshader = ["hl2-510nm", "lambertian"]\n')
    spec = load_sweep_spec(spec_file)
    out = tmp_path / "out"
    result = run_sweep(spec, out, executor=cluster, quiet=True)
    table = pq.read_table(out / "results.parquet").to_pylist()
    assert len(table) == 4 and {r["shader"] for r in table} == {"hl2-510nm", "lambertian"}
    assert {"elevation_deg", "shader", "relmse", "reference_host", "reference_variant"} <= set(table[0])
    assert all(np.isfinite(r["relmse"]) and r["reference_host"] for r in table)
    # the two shaders share each elevation's reference: 2 tasks for 4 points
    assert len(result["references"]["tasks"]) == 2
    csv = (out / "results.csv").read_text().splitlines()
    assert len(csv) == 5 and csv[0].startswith("point,")
    for metric in ("relmse", "within_3pct", "luminance_ratio"):
        for param in ("elevation_deg", "shader"):
            assert (out / "plots" / f"{metric}-vs-{param}.png").stat().st_size > 1000
    html = (out / "report.html").read_text()
    assert html.count("<img") == len(result["plots"]) and len(result["plots"]) <= len(METRICS) * 2


def test_sweep_random_points_are_seeded(tmp_path):
    from comparison.sweep import load_sweep_spec, sweep_points

    f = tmp_path / "r.toml"
    f.write_text('mode = "random"\nsamples = 5\nseed = 7\n[parameters]\nelevation_deg = {min = 10.0, max = 80.0}\n'
                 'shader = ["hl2-510nm", "multipole"]\nspp = {min = 16, max = 64}\n')
    a, b = sweep_points(load_sweep_spec(f)), sweep_points(load_sweep_spec(f))
    assert a == b and len(a) == 5
    assert all(10.0 <= p["elevation_deg"] <= 80.0 and isinstance(p["spp"], int) for p in a)


@pytest.mark.parametrize("text, words", [
    ('[parameters]\nelevation_deg = [100.0]\n', "out of range"),
    ('[parameters]\nbogus = [1]\n', "unknown parameter"),
    ('mode = "grid"\n[parameters]\nelevation_deg = {min = 1.0, max = 2.0}\n', "random"),
    ('[parameters]\n', "empty"),
    ('mode = "mesh"\n[parameters]\nspp = [8]\n', "mode"),
])
def test_bad_sweep_specs_are_one_line(tmp_path, text, words):
    from comparison.sweep import load_sweep_spec

    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(CanopyError) as err:
        load_sweep_spec(f)
    assert words in str(err.value) and str(f) in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize("kw, words", [
    (dict(workers=2, scheduler="tcp://h:1"), "one of them"),
    (dict(workers=0), "--workers"),
    (dict(scheduler="localhost:8786"), "tcp://HOST"),
])
def test_executor_options_checked_first(kw, words):
    from comparison.executor import check_executor_options

    with pytest.raises(CanopyError) as err:
        check_executor_options(**kw)
    assert words in str(err.value)


def test_task_hash_follows_content():
    a, b = _leaf_task(seed=3), _leaf_task(seed=3)
    assert a.cache_key() == b.cache_key()
    assert _leaf_task(seed=4).cache_key() != a.cache_key()
    assert replace(a, variant="scalar_rgb").cache_key() != a.cache_key()
