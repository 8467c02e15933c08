"""canopy tune: recovery of known parameters, the ao preset against real references, resume after
SIGINT, two processes on one study, and bad specs."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from scenes.errors import CanopyError

CANOPY = [sys.executable, "-c", "from comparison.cli import main; main()"]

#: the "reference" is the real-time renderer itself at these (non-default) values
TRUE = {"ao_strength": 1.6, "sky_scale": 1.3}

RECOVER_SPEC = f"""
name = "recover"
sampler = "cmaes"
seed = 3
trials = 70
[free]
ao_strength = [0.5, 2.5]
sky_scale = [0.5, 2.0]
[render]
leaf_shader = "thesis"
translucency_model = "lambertian"
supersample = 1
[reference]
kind = "realtime"
params = {{ ao_strength = {TRUE['ao_strength']}, sky_scale = {TRUE['sky_scale']} }}
[[train]]
scene = "tree-dense-ci"
camera = "near"
width = 32
height = 32
[[held_out]]
scene = "tree-dense-ci"
camera = "far"
width = 32
height = 32
"""


def _spec_file(tmp_path, text=RECOVER_SPEC, name="spec.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _trials(db: Path, name: str = "canopy-tune-recover"):
    import optuna
    from optuna.trial import TrialState

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.load_study(study_name=name, storage=f"sqlite:///{db}")
    return [t for t in study.trials if t.state == TrialState.COMPLETE]


def test_recovers_known_parameters(tmp_path, mitsuba_variant):
    """Tuning from the defaults finds the values the reference was rendered with, within 2 %."""
    from comparison.tune.run import run_tune
    from comparison.tune.spec import load_spec

    spec = load_spec(_spec_file(tmp_path))
    result = run_tune(spec, tmp_path / "out", trials=70, quiet=True, images=False, report=False)
    tuned = result["params"]["tuned"]
    for k, v in TRUE.items():
        assert tuned[k] == pytest.approx(v, rel=0.02), (k, tuned[k])
    assert result["train"]["tuned"] < 1e-3 * result["train"]["default"]
    assert result["held_out"]["tuned"] < result["held_out"]["default"]
    from realtime.params import load_params

    assert load_params(tmp_path / "out" / "tuned.toml").ao_strength == pytest.approx(tuned["ao_strength"])


@pytest.mark.slow
def test_ao_preset_lowers_the_held_out_error(tmp_path, mitsuba_variant):
    """Against path-traced references (small images, few samples, a small budget), the tuned AO, sky and
    indirect-sun parameters beat the defaults on the views the fit never saw."""
    from comparison.tune.presets import preset
    from comparison.tune.run import run_tune

    spec = preset("ao", size=64, spp=128)
    # with tree-dense-ci on its ground, 24 trials kept the defaults; 40 give held out 0.01127 -> 0.00968
    # (train 0.00845 -> 0.00817; CPU box, llvmpipe, llvm_ad_rgb, 38 s with the references)
    result = run_tune(spec, tmp_path / "ao", trials=40, quiet=True)
    assert result["held_out"]["tuned"] < result["held_out"]["default"]
    assert result["train"]["tuned"] <= result["train"]["default"]
    data = json.loads((tmp_path / "ao" / "metrics.json").read_text())
    assert set(data["train"]) == {"default", "tuned"} and set(data["held_out"]) == {"default", "tuned"}
    assert len(data["views"]) == 4
    html = (tmp_path / "ao" / "report.html").read_text()
    assert "Objective against trial" in html and "views/00/tuned_error.png" in html


def _wait_for(db: Path, n: int, proc, timeout: float = 240.0) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if db.exists():
            try:
                if len(_trials(db)) >= n:
                    return
            except Exception:  # the study may not exist yet
                pass
        if proc.poll() is not None:
            raise AssertionError(f"tune exited early: {proc.communicate()}")
        time.sleep(0.2)
    raise AssertionError("timed out waiting for trials")


def test_resume_after_sigint_loses_and_repeats_nothing(tmp_path):
    spec = _spec_file(tmp_path)
    out = tmp_path / "run"
    db = out / "study.db"
    cmd = CANOPY + ["tune", str(spec), "--out", str(out), "--trials", "14", "--sampler", "random", "--quiet"]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    _wait_for(db, 3, proc)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    first = {t.number: t.params for t in _trials(db)}
    assert 3 <= len(first) < 14
    assert not (out / "tuned.toml").exists()
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    final = _trials(db)
    assert len(final) == 14
    assert all(first[n] == t.params for t in final for n in [t.number] if n in first)
    assert set(first) <= {t.number for t in final}
    points = [tuple(sorted(t.params.items())) for t in final]
    assert len(set(points)) == len(points)          # no point sampled twice
    data = json.loads((out / "metrics.json").read_text())
    assert data["trials"]["completed"] == 14 and len(data["trials"]["this_run"]) == 14 - len(first)


def test_two_processes_share_one_study(tmp_path):
    spec = _spec_file(tmp_path)
    db = tmp_path / "shared.db"
    # 60 trials of a 32x32 real-time "reference" (a few seconds): enough that neither process can finish
    # the study alone while the other is still importing (with 12, a box under load let one do all)
    procs = [subprocess.Popen(CANOPY + ["tune", str(spec), "--out", str(tmp_path / f"w{k}"), "--trials", "60",
                                        "--storage", f"sqlite:///{db}", "--worker", str(k), "--sampler", "random",
                                        "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for k in (0, 1)]
    for p in procs:
        _, err = p.communicate(timeout=400)
        assert p.returncode == 0, err
    done = {t.number for t in _trials(db)}
    mine = [set(json.loads((tmp_path / f"w{k}" / "metrics.json").read_text())["trials"]["this_run"]) for k in (0, 1)]
    assert mine[0] and mine[1], "both processes ran trials"
    assert not mine[0] & mine[1]
    assert mine[0] | mine[1] == done
    assert len(done) >= 60


@pytest.mark.parametrize("change, needle", [
    (("ao_strength = [0.5, 2.5]", "ao_strenth = [0.5, 2.5]"), "unknown parameter 'ao_strenth'"),
    (("ao_strength = [0.5, 2.5]", "ao_strength = [1.5, 1.5]"), "empty range"),
    (("ao_strength = [0.5, 2.5]", "ao_strength = [0.5, 9.0]"), "leaves its allowed range [0, 4]"),
    (("[[held_out]]\nscene = \"tree-dense-ci\"\ncamera = \"far\"\nwidth = 32\nheight = 32\n", ""), "no held-out views"),
    (("scene = \"tree-dense-ci\"\ncamera = \"near\"", "scene = \"tree-nowhere\"\ncamera = \"near\""), "unknown scene 'tree-nowhere'"),
    (("camera = \"near\"", "camera = \"top\""), "has no camera 'top'"),
    (("sampler = \"cmaes\"", "sampler = \"grid\""), "sampler = 'grid'"),
])
def test_bad_specs(tmp_path, change, needle):
    from comparison.tune.spec import load_spec

    old, new = change
    assert old in RECOVER_SPEC
    path = _spec_file(tmp_path, RECOVER_SPEC.replace(old, new, 1))
    with pytest.raises(CanopyError) as info:
        load_spec(path)
    assert needle in str(info.value) and str(path) in str(info.value) and "\n" not in str(info.value)


def test_bad_spec_on_the_command_line(tmp_path):
    path = _spec_file(tmp_path, RECOVER_SPEC.replace("[[held_out]]", "[[held_outs]]"))
    r = subprocess.run(CANOPY + ["tune", str(path), "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.startswith("canopy: error:") and r.stderr.strip().count("\n") == 0
    assert not (tmp_path / "o" / "study.db").exists()


def test_a_study_from_another_spec_is_refused(tmp_path):
    from comparison.tune.run import make_study
    from comparison.tune.spec import load_spec

    url = f"sqlite:///{tmp_path / 's.db'}"
    make_study(load_spec(_spec_file(tmp_path)), url)
    other = load_spec(_spec_file(tmp_path, RECOVER_SPEC.replace("[0.5, 2.0]", "[0.5, 1.9]"), "other.toml"))
    with pytest.raises(CanopyError, match="made from another spec"):
        make_study(other, url)


def test_reference_cache_key_names_what_determines_it(mitsuba_variant):
    from comparison.tune.engine import reference_key
    from comparison.tune.presets import preset

    a = preset("ao", size=32, spp=16)
    b = preset("ao", size=32, spp=32)
    keys = {reference_key(a, v, mitsuba_variant) for v in a.train + a.held_out}
    assert len(keys) == 4                                      # camera and sun are in the key
    assert reference_key(a, a.train[0], mitsuba_variant) != reference_key(b, b.train[0], mitsuba_variant)
    assert reference_key(a, a.train[0], mitsuba_variant) != reference_key(a, a.train[0], "scalar_rgb")
    assert reference_key(a, a.train[0], mitsuba_variant) == reference_key(preset("ao", size=32, spp=16), a.train[0],
                                                                          mitsuba_variant)
