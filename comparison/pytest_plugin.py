"""The Canopy pytest plugin: golden-image tests of real-time renders (entry point ``pytest11: canopy``).

Installed with Canopy, it gives every test two fixtures::

    def test_oak_near(canopy_render, canopy_golden):
        r = canopy_render("oak.toml", camera="near", width=128, height=128, leaf_shader="thesis")
        canopy_golden.check("oak-near", r)                      # against goldens/oak-near.exr + .json

    def test_leaf_against_path_tracer(canopy_render, canopy_golden):
        r = canopy_render("leaf", camera="back-lit")
        canopy_golden.check_reference("leaf-back-lit-pt", r, reference=lambda: render_my_reference())

* ``canopy_render(scene, *, camera=None, width=64, height=64, supersample=4, textures=None,
  bark_textures=None, **options)`` renders a bundled scene name, a scene file or a
  :class:`scenes.scene.Scene` with the real-time renderer (``options`` are
  :class:`realtime.forward.RenderOptions` fields) and returns a :class:`Render` (``image``: H x W x 4
  float32 linear radiance + coverage; ``params``: what was rendered, for the sidecar).
* ``canopy_golden.check(name, render, *, thresholds=None, pixel_tolerance=None)`` compares with the
  real-time golden ``name`` under thresholds on relMSE, FLIP, CIEDE2000 and the failing-pixel share
  (:mod:`comparison.golden`; default :data:`comparison.golden.DEFAULT_REALTIME`, or the sidecar's).
  ``thresholds`` may be per renderer family: ``{"llvmpipe": {...}, "gpu": {...}, "default": {...}}``.
* ``canopy_golden.check_reference(name, render, *, reference, thresholds=None, alpha=None)`` compares
  with a path-traced golden (mean + variance) through the noise-aware test; ``reference()`` is called
  only to (re)write the golden and returns a :class:`reference.render.ReferenceImage`.

Goldens live in ``goldens/`` beside the test file, or in the ``canopy_goldens`` ini folder (relative to
the rootdir). Options:

* ``--canopy-update-goldens``: rewrite the goldens (an unchanged image keeps its file) and print which
  changed and by how much;
* ``--canopy-diff-dir DIR``: where failing checks write their HTML diff page (slider, error maps,
  FLIP, metrics against thresholds; default ``<pytest basetemp>/canopy-diffs``); the assertion message
  names the failing metric, its threshold and the page;
* ``--canopy-family NAME``: the renderer family whose thresholds apply (default: from the GL renderer,
  ``llvmpipe`` or ``gpu``; also ``CANOPY_RENDERER_FAMILY``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

__all__ = ["Render", "GoldenChecker"]


@dataclass(frozen=True)
class Render:
    """A real-time render and what produced it."""

    image: np.ndarray
    params: dict = field(default_factory=dict)

    def scaled(self, factor: float) -> Render:
        """The same render with its radiance scaled (alpha kept): a deliberately wrong render for tests."""
        img = np.array(self.image, dtype=np.float32, copy=True)
        img[..., :3] *= np.float32(factor)
        return Render(img, {**self.params, "scaled": float(factor)})


@dataclass
class _State:
    update: bool
    diff_dir: Path | None
    family: str | None
    goldens_ini: str | None
    rootpath: Path
    updates: list = field(default_factory=list)
    pages: list = field(default_factory=list)


_STATE = pytest.StashKey[_State]()


def pytest_addoption(parser):
    group = parser.getgroup("canopy", "Canopy golden images")
    group.addoption("--canopy-update-goldens", action="store_true", default=False,
                    help="rewrite the Canopy goldens from the current renders and report what changed")
    group.addoption("--canopy-diff-dir", default=None, metavar="DIR",
                    help="folder for the HTML diff pages of failing golden checks (default: <basetemp>/canopy-diffs)")
    group.addoption("--canopy-family", default=None, metavar="NAME",
                    help="renderer family whose golden thresholds apply (default: from the GL renderer)")
    parser.addini("canopy_goldens", "folder of the Canopy goldens, relative to the rootdir (default: goldens/ "
                                    "beside each test file)", default=None)


def pytest_configure(config):
    diff = config.getoption("--canopy-diff-dir")
    config.stash[_STATE] = _State(update=bool(config.getoption("--canopy-update-goldens")),
                                  diff_dir=Path(diff).resolve() if diff else None,
                                  family=config.getoption("--canopy-family"),
                                  goldens_ini=config.getini("canopy_goldens") or None, rootpath=config.rootpath)


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    state = config.stash.get(_STATE, None)
    if state is None:
        return
    if state.updates:
        terminalreporter.section("canopy goldens updated")
        for u in state.updates:
            terminalreporter.write_line(f"{u.describe()}  [{u.path}]")
    if state.pages:
        terminalreporter.section("canopy diff pages")
        for name, page in state.pages:
            terminalreporter.write_line(f"{name}: {page}")


def _scene(scene):
    from scenes.catalogue import get_scene
    from scenes.scene import Scene

    if isinstance(scene, Scene):
        return scene, scene.name
    return get_scene(str(scene)), str(scene)


def _plain(value):
    if isinstance(value, (bool, int, float, str)) or value is None:
        return value
    return repr(value)


@pytest.fixture
def canopy_render():
    """``canopy_render(scene, *, camera=None, width=64, height=64, supersample=4, **options) -> Render``."""
    from dataclasses import replace

    def render(scene, *, camera: str | None = None, width: int = 64, height: int = 64, supersample: int = 4,
               textures=None, bark_textures=None, **options) -> Render:
        from realtime.forward import RenderOptions, render_scene

        sc, label = _scene(scene)
        cam_name = camera or sc.default_camera
        sc.cameras[cam_name] = replace(sc.camera(cam_name), width=int(width), height=int(height))
        opts = RenderOptions(supersample=supersample, **options)
        image = render_scene(sc, camera=cam_name, textures=textures, bark_textures=bark_textures, options=opts)
        params = {"scene": label, "camera": cam_name, "width": int(width), "height": int(height),
                  "supersample": int(supersample), "options": {k: _plain(v) for k, v in sorted(options.items())}}
        if textures is not None:
            params["textures"] = getattr(textures, "name", "custom")
        return Render(image, params)

    return render


class GoldenChecker:
    """The ``canopy_golden`` fixture: checks renders against goldens for one test."""

    def __init__(self, request, state: _State, basetemp: Path) -> None:
        self.request = request
        self.state = state
        self.basetemp = basetemp
        if state.goldens_ini:
            self.folder = (state.rootpath / state.goldens_ini).resolve()
        else:
            self.folder = Path(request.path).parent / "goldens"

    @property
    def family(self) -> str:
        from comparison.golden import renderer_family

        return self.state.family or renderer_family()

    def _diff_folder(self, name: str) -> Path:
        base = self.state.diff_dir or (self.basetemp / "canopy-diffs")
        node = re.sub(r"[^A-Za-z0-9_.-]+", "_", self.request.node.nodeid).strip("_")
        return base / node / re.sub(r"[^A-Za-z0-9_.-]+", "_", name)

    @staticmethod
    def _unpack(render, params):
        if isinstance(render, Render):
            return np.asarray(render.image, dtype=np.float32), {**render.params, **(params or {})}
        return np.asarray(render, dtype=np.float32), dict(params or {})

    def check(self, name: str, render, *, thresholds=None, pixel_tolerance: float | None = None,
              params: dict | None = None):
        """Assert that ``render`` matches the real-time golden ``name`` (or rewrite it when updating)."""
        from comparison.golden import DEFAULT_REALTIME

        image, params = self._unpack(render, params)
        return self._run(name, image, params, kind="realtime", thresholds=thresholds, base=DEFAULT_REALTIME,
                         pixel_tolerance=pixel_tolerance, alpha=None)

    def check_reference(self, name: str, render, *, reference, thresholds=None, alpha: float | None = None,
                        params: dict | None = None):
        """Assert that ``render`` agrees with the path-traced golden ``name`` within its Monte Carlo noise
        (noise-aware test at ``alpha``, pass fraction >= 0.9975 unless ``thresholds`` say otherwise).
        ``reference()`` renders the golden (mean, variance, dof); it runs only when updating."""
        from comparison.golden import DEFAULT_REFERENCE

        image, params = self._unpack(render, params)
        return self._run(name, image, params, kind="reference", thresholds=thresholds, base=DEFAULT_REFERENCE,
                         pixel_tolerance=None, alpha=alpha, reference=reference)

    def _run(self, name, image, params, *, kind, thresholds, base, pixel_tolerance, alpha, reference=None):
        from comparison.golden import (check_image, environment, golden_thresholds, read_golden, write_diff_page,
                                       write_golden)

        golden = read_golden(self.folder, name)
        explicit = thresholds is not None or pixel_tolerance is not None or alpha is not None
        if explicit:
            th = golden_thresholds(thresholds, base=golden.thresholds if (golden is not None and thresholds is None)
                                   else base, pixel_tolerance=pixel_tolerance, alpha=alpha, where=f"golden {name}")
        else:
            th = golden.thresholds if golden is not None else base
        if self.state.update:
            if kind == "reference":
                ref = reference()
                upd = write_golden(self.folder, name, np.asarray(ref.mean, np.float32), kind="reference",
                                   params={**params, "reference": {"spp": getattr(ref, "spp", None),
                                                                   "passes": getattr(ref, "passes", None)}},
                                   thresholds=th, renderer=environment(kind="reference",
                                                                       variant=getattr(ref, "variant", None)),
                                   family=self.family, variance=np.asarray(ref.variance, np.float32),
                                   dof=getattr(ref, "dof", None))
            else:
                upd = write_golden(self.folder, name, image, kind="realtime", params=params, thresholds=th,
                                   family=self.family)
            self.state.updates.append(upd)
            golden = read_golden(self.folder, name)
            if kind == "realtime":
                return check_image(name, image, golden, thresholds=th, family=self.family)
        if golden is None:
            pytest.fail(f"no golden '{name}' in {self.folder}; run pytest --canopy-update-goldens to create it",
                        pytrace=False)
        if golden.kind != kind:
            pytest.fail(f"golden '{name}' in {self.folder} is a {golden.kind} golden; use "
                        f"canopy_golden.{'check' if golden.kind == 'realtime' else 'check_reference'}", pytrace=False)
        result = check_image(name, image, golden, thresholds=th, family=self.family)
        if not result.passed:
            page = write_diff_page([(result, golden, image)], self._diff_folder(name),
                                   title=f"{self.request.node.nodeid} :: {name}",
                                   environment_info={"renderer_family": self.family, "golden": str(golden.exr),
                                                     "golden_family": golden.sidecar.get("family", "?")})
            self.state.pages.append((name, str(page)))
            pytest.fail(f"golden '{name}' ({kind}, renderer family {self.family}): {result.message()}; "
                        f"diff page: {page}", pytrace=False)
        return result


@pytest.fixture
def canopy_golden(request, tmp_path_factory) -> GoldenChecker:
    """Checks renders against the goldens (see the module docstring)."""
    return GoldenChecker(request, request.config.stash[_STATE], tmp_path_factory.getbasetemp())
