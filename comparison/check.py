"""``canopy check``: renders against goldens for CI systems that do not run pytest.

``canopy check --goldens DIR --renders DIR [--suite FILE] [--update] [--junit OUT.xml] [--json OUT.json]
[--html DIR]`` matches images by name: ``NAME`` is an EXR's path below its folder without ``.exr``
(``goldens/leaf/front.exr`` is ``leaf/front``). With ``--suite`` the names are the suite's experiments,
a render is ``RENDERS/NAME.exr`` or ``RENDERS/NAME/realtime.exr`` (``canopy validate``'s layout), and
the suite's ``[golden]`` thresholds replace the goldens' own.

Every image is one test case: it passes, or fails with one message — a NaN or Inf pixel, a size
mismatch, a missing render, an extra image without a golden, an unreadable render, or the metrics
that miss their thresholds. Exit status: 0 when all pass, 1 when any fails, 2 on bad input (a missing
folder, a malformed suite or sidecar). ``--update`` writes every render as its golden (an unchanged
image keeps its file) and reports which changed and by how much.

The JUnit XML follows the schema CI dashboards read (GitHub test reporters, GitLab's
``artifacts:reports:junit``, Jenkins): one ``<testcase>`` per image with a ``<failure message=...>``
when it fails.
"""

from __future__ import annotations

import json
import platform
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

from comparison.golden import (Golden, GoldenResult, GoldenUpdate, check_image, environment, golden_thresholds,
                               read_golden, read_render, renderer_family, write_diff_page, write_golden)
from scenes.atomic import write_text
from scenes.errors import CanopyError

__all__ = ["CheckCase", "CheckReport", "run_check", "junit_xml"]


@dataclass
class CheckCase:
    name: str
    result: GoldenResult
    seconds: float
    render: str | None = None
    golden: str | None = None
    update: GoldenUpdate | None = None


@dataclass
class CheckReport:
    cases: list[CheckCase] = field(default_factory=list)
    family: str = "default"
    seconds: float = 0.0
    goldens: str = ""
    renders: str = ""
    html: str | None = None

    @property
    def passed(self) -> bool:
        return all(c.result.passed for c in self.cases)

    def to_json(self) -> dict:
        return {"passed": self.passed, "family": self.family, "seconds": self.seconds, "goldens": self.goldens,
                "renders": self.renders, "html": self.html,
                "images": {c.name: {**c.result.to_json(), "seconds": c.seconds, "render": c.render,
                                    "golden": c.golden,
                                    **({"update": {"status": c.update.status, "description": c.update.describe()}}
                                       if c.update else {})}
                           for c in self.cases}}


def _exrs(folder: Path) -> dict[str, Path]:
    return {p.relative_to(folder).with_suffix("").as_posix(): p for p in sorted(folder.rglob("*.exr"))
            if not p.name.startswith(".")}


def _suite_renders(renders: Path, names: list[str]) -> dict[str, Path]:
    out = {}
    for n in names:
        for candidate in (renders / f"{n}.exr", renders / n / "realtime.exr"):
            if candidate.is_file():
                out[n] = candidate
                break
    return out


def _fail(name: str, message: str, family: str) -> GoldenResult:
    return GoldenResult(name, False, [message], family=family)


def run_check(goldens: str | Path, renders: str | Path, *, suite: str | Path | None = None, update: bool = False,
              junit: str | Path | None = None, json_out: str | Path | None = None, html: str | Path | None = None,
              family: str | None = None, progress=None) -> CheckReport:
    """Check every render in ``renders`` against its golden in ``goldens`` (see the module docstring)."""
    t_start = time.perf_counter()
    goldens, renders = Path(goldens), Path(renders)
    if not renders.is_dir():
        raise CanopyError(f"--renders {renders}: no such folder; pass the folder your renders were written to")
    if not goldens.is_dir():
        if not update:
            raise CanopyError(f"--goldens {goldens}: no such folder; pass the goldens' folder, or --update to create it")
        goldens.mkdir(parents=True)
    thresholds = None
    if suite is not None:
        from comparison.suites import get_suite

        s = get_suite(str(suite))
        names = [e.name for e in s.experiments]
        render_files = _suite_renders(renders, names)
        golden_names = [n for n in _exrs(goldens)]
        extra = [n for n in golden_names if n not in names]
        if s.golden is not None:
            thresholds = s.golden
    else:
        render_files = _exrs(renders)
        golden_names = list(_exrs(goldens))
        names = sorted(set(render_files) | set(golden_names))
        extra = []
    if not names and not extra:
        raise CanopyError(f"no EXR images in {renders} or {goldens}; write the renders as NAME.exr")
    fam = family or renderer_family()
    report = CheckReport(family=fam, goldens=str(goldens), renders=str(renders))
    pages: list[tuple[GoldenResult, Golden | None, object]] = []
    for k, name in enumerate(names + extra):
        t0 = time.perf_counter()
        golden_file = goldens / f"{name}.exr"
        render_file = render_files.get(name)
        case_update = None
        image = None
        golden = read_golden(goldens, name) if golden_file.is_file() else None
        if name in extra:
            result = _fail(name, f"extra golden: {golden_file} is not an experiment of the suite", fam)
        elif render_file is None:
            result = _fail(name, f"missing render: no {renders / (name + '.exr')} for golden {golden_file}"
                           if golden is not None else f"missing render and golden for experiment {name}", fam)
        else:
            try:
                image, variance = read_render(render_file)
            except CanopyError as exc:
                result = _fail(name, f"unreadable render: {exc}", fam)
            else:
                if update:
                    th = thresholds or (golden.thresholds if golden is not None else None)
                    kind = "reference" if variance is not None else "realtime"
                    try:
                        case_update = write_golden(goldens, name, image, kind=kind, thresholds=th, family=fam,
                                                   variance=variance,
                                                   params={"render": str(render_file)},
                                                   renderer={**environment(kind=kind), "recorded_by": "canopy check --update"})
                        golden = read_golden(goldens, name)
                    except CanopyError as exc:
                        result = _fail(name, f"cannot update: {exc}", fam)
                        golden = None
                if golden is None and not update:
                    result = _fail(name, f"extra image: {render_file} has no golden {golden_file}; run with --update "
                                         f"to add it", fam)
                elif golden is not None:
                    th = golden_thresholds(thresholds, base=golden.thresholds) if thresholds is not None else None
                    result = check_image(name, image, golden, thresholds=th, family=fam, maps=html is not None)
        report.cases.append(CheckCase(name, result, time.perf_counter() - t0,
                                      render=str(render_file) if render_file else None,
                                      golden=str(golden_file) if golden_file.is_file() else None, update=case_update))
        pages.append((result, golden, image))
        if progress is not None:
            progress(k + 1, len(names) + len(extra), name)
    if html is not None:
        env = {"renderer_family": fam, "goldens": str(goldens), "renders": str(renders), "machine": platform.node()}
        report.html = str(write_diff_page(pages, html, title="canopy check", environment_info=env))
    report.seconds = time.perf_counter() - t_start
    if junit is not None:
        write_text(junit, junit_xml(report))
    if json_out is not None:
        write_text(json_out, json.dumps(report.to_json(), indent=2))
    return report


def junit_xml(report: CheckReport) -> str:
    """JUnit XML: one ``<testcase>`` per image in one ``<testsuite>``."""
    failures = sum(not c.result.passed for c in report.cases)
    root = ET.Element("testsuites", name="canopy check", tests=str(len(report.cases)), failures=str(failures),
                      errors="0", time=f"{report.seconds:.3f}")
    suite = ET.SubElement(root, "testsuite", name="canopy check", tests=str(len(report.cases)),
                          failures=str(failures), errors="0", skipped="0", time=f"{report.seconds:.3f}",
                          timestamp=time.strftime("%Y-%m-%dT%H:%M:%S"), hostname=platform.node())
    props = ET.SubElement(suite, "properties")
    for k, v in (("renderer_family", report.family), ("goldens", report.goldens), ("renders", report.renders),
                 ("html", report.html or "")):
        ET.SubElement(props, "property", name=k, value=v)
    for c in report.cases:
        case = ET.SubElement(suite, "testcase", classname="canopy.check", name=c.name, time=f"{c.seconds:.3f}")
        if not c.result.passed:
            fail = ET.SubElement(case, "failure", message=c.result.message(), type="GoldenMismatch")
            lines = [c.result.message(), f"render: {c.render}", f"golden: {c.golden}"]
            if report.html:
                lines.append(f"diff page: {report.html}#{c.name}")
            fail.text = "\n".join(lines)
        out = ET.SubElement(case, "system-out")
        out.text = json.dumps(c.result.to_json()["metrics"])
    ET.indent(root)
    return '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
