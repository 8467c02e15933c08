"""Validation suites as TOML files: ``canopy validate --suite FILE.toml`` and ``canopy check --suite``.

The bundled suites (``quick``, ``full``) are such files, shipped in ``comparison/suite_files/``; copy
one to start your own. A suite file::

    format_version = 1

    [suite]
    name = "my-trees"
    description = "Our oak against the path tracer."
    alpha = 0.01                        # family-wise level of the noise-aware test
    sections = ["animation"]            # optional report sections: animation, visibility, ao_probes, lod,
                                        # ground_shadow
    lod_study = "quick"                 # optional: the lod section's settings (comparison.lod_report.LOD_STUDIES)
    leaf_study = "quick"                # optional: the leaf study (comparison.leaf_study.STUDIES)

    [thresholds.trees]                  # named threshold sets; each metric takes min and/or max
    relmse = { max = 0.02 }
    psnr_ldr = { min = 24.0 }

    [[experiments]]
    name = "oak-near"
    scene = "oak.toml"                  # a bundled scene name or a scene file (relative to this file)
    camera = "near"
    thresholds = "trees"                # a set's name, or an inline table like the sets
    spp = 256                           # reference samples per pixel; also passes, seed
    width = 128                         # and height, supersample (real-time sub-pixels per axis)
    params = "tuned.toml"               # optional real-time parameter file (relative to this file)
    render = { leaf_shader = "thesis" } # realtime.forward.RenderOptions overrides (scalars)
    reference = { leaf_model = "thesis" } # reference.render.render_reference keywords (scalars)

    [golden]                            # optional: thresholds of `canopy check --suite`
    pixel_tolerance = 0.008             # per-channel tolerance of failing_pixel_share (tone-mapped)
    [golden.thresholds.default]
    relmse = { max = 1e-4 }
    [golden.thresholds.gpu]             # per renderer family (comparison.golden.renderer_family)
    relmse = { max = 1e-3 }

Metric names are :data:`comparison.metrics.METRIC_NAMES`. Every error is one line naming the file, the
line and the key (``suite.toml:12: experiments[1].spp: expected an integer >= 1, got 'many'``).
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import fields
from importlib import resources
from pathlib import Path

from comparison.suites import Experiment, GoldenThresholds, Suite, Threshold
from scenes.errors import CanopyError

__all__ = ["FORMAT_VERSION", "SECTIONS", "load_suite", "suite_from_toml", "suite_to_toml", "bundled_suite_path",
           "bundled_suite_names", "key_lines"]

FORMAT_VERSION = 1
#: optional report sections a suite may switch on (Suite attributes)
SECTIONS = ("animation", "visibility", "ao_probes", "lod", "ground_shadow")
_SUITE_KEYS = {"name", "description", "alpha", "sections", "leaf_study", "lod_study"}
_EXPERIMENT_INTS = {"spp": 2, "passes": 2, "width": 1, "height": 1, "supersample": 1, "seed": 0}
_EXPERIMENT_KEYS = {"name", "scene", "camera", "description", "thresholds", "render", "reference", "params",
                    *_EXPERIMENT_INTS}
_GOLDEN_KEYS = {"thresholds", "pixel_tolerance", "alpha"}


# ------------------------------------------------------------------------------------------------
# where each key sits in the file (tomllib gives values only)

_BARE = r"[A-Za-z0-9_-]+"
_KEY = rf"(?:{_BARE}|\"[^\"]*\"|'[^']*')"
_DOTTED = rf"{_KEY}(?:\s*\.\s*{_KEY})*"


def _split_key(dotted: str) -> list[str]:
    return [p.strip().strip("\"'") for p in re.findall(rf"{_KEY}", dotted)]


def key_lines(text: str) -> dict[tuple, int]:
    """Map each key path of a TOML document to its 1-based line.

    Paths use the array index for arrays of tables: ``("experiments", 2, "spp")``. Keys inside inline
    tables are found through their table's line (:meth:`_Where.line` walks up the path). A best-effort scanner:
    lines inside multi-line strings and arrays are skipped, which is all error messages need.
    """
    lines: dict[tuple, int] = {}
    counters: dict[tuple, int] = {}
    table: tuple = ()
    in_multiline: str | None = None
    depth = 0

    def resolve(parts: list[str]) -> tuple:
        out: tuple = ()
        for p in parts:
            out = out + (p,)
            if out in counters:
                out = out + (counters[out],)
        return out

    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if in_multiline is not None:
            if in_multiline in line:
                in_multiline = None
            continue
        if depth > 0:
            depth += _bracket_delta(line)
            continue
        if not line or line.startswith("#"):
            continue
        m = re.match(rf"^\[\[\s*({_DOTTED})\s*\]\]", line)
        if m:
            parts = _split_key(m.group(1))
            parent = resolve(parts[:-1])
            path = parent + (parts[-1],)
            counters[path] = counters.get(path, -1) + 1
            table = path + (counters[path],)
            lines.setdefault(path, number)
            lines[table] = number
            continue
        m = re.match(rf"^\[\s*({_DOTTED})\s*\]", line)
        if m:
            table = resolve(_split_key(m.group(1)))
            lines.setdefault(table, number)
            continue
        m = re.match(rf"^({_DOTTED})\s*=\s*(.*)$", line)
        if not m:
            continue
        path = table + tuple(_split_key(m.group(1)))
        lines.setdefault(path, number)
        value = m.group(2)
        for quote in ('"""', "'''"):
            if value.startswith(quote) and value.count(quote) == 1:
                in_multiline = quote
        depth = _bracket_delta(value) if value.startswith("[") else 0
    return lines


def _bracket_delta(text: str) -> int:
    """Open minus closed brackets of one line, outside strings and comments."""
    text = re.sub(r"\"(?:[^\"\\]|\\.)*\"|'[^']*'", "", text).split("#", 1)[0]
    return text.count("[") - text.count("]")


class _Where:
    """Formats ``FILE:LINE: key: message`` for a key path."""

    def __init__(self, path: str, lines: dict[tuple, int]) -> None:
        self.path = path
        self.lines = lines

    def line(self, key: tuple) -> int | None:
        for n in range(len(key), 0, -1):
            if key[:n] in self.lines:
                return self.lines[key[:n]]
        return None

    def error(self, key: tuple, message: str) -> CanopyError:
        line = self.line(key)
        name = "".join(f"[{k}]" if isinstance(k, int) else (f".{k}" if i else str(k)) for i, k in enumerate(key))
        loc = f"{self.path}:{line}" if line is not None else self.path
        return CanopyError(f"{loc}: {name or 'suite'}: {message}")


# ------------------------------------------------------------------------------------------------
# parsing


def _number(value, where: _Where, key: tuple) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise where.error(key, f"expected a finite number, got {value!r}")
    return float(value)


def _table(value, where: _Where, key: tuple, what: str = "a table") -> dict:
    if not isinstance(value, dict):
        raise where.error(key, f"expected {what}, got {value!r}")
    return value


def _unknown(data: dict, known: set, where: _Where, key: tuple) -> None:
    extra = sorted(set(data) - set(known))
    if extra:
        raise where.error(key + (extra[0],), f"unknown key '{extra[0]}'; known keys: {', '.join(sorted(known))}")


def _thresholds(data, where: _Where, key: tuple) -> tuple[Threshold, ...]:
    from comparison.metrics import METRIC_NAMES

    out = []
    for metric, bounds in _table(data, where, key).items():
        k = key + (metric,)
        if metric not in METRIC_NAMES:
            raise where.error(k, f"unknown metric '{metric}'; metrics: {', '.join(METRIC_NAMES)}")
        bounds = _table(bounds, where, k, "a table like { max = 0.01 } or { min = 40.0 }")
        _unknown(bounds, {"min", "max"}, where, k)
        if not bounds:
            raise where.error(k, "give min and/or max, e.g. { max = 0.01 }")
        lo = _number(bounds["min"], where, k + ("min",)) if "min" in bounds else None
        hi = _number(bounds["max"], where, k + ("max",)) if "max" in bounds else None
        if lo is not None and hi is not None and lo > hi:
            raise where.error(k, f"min {lo:g} exceeds max {hi:g}")
        out.append(Threshold(metric, max=hi, min=lo))
    return tuple(out)


def _alpha(value, where: _Where, key: tuple) -> float:
    a = _number(value, where, key)
    if not 0.0 < a < 1.0:
        raise where.error(key, f"expected a level strictly between 0 and 1, got {value!r}")
    return a


def _scalar_overrides(data, allowed: dict[str, object], where: _Where, key: tuple,
                      what: str) -> tuple[tuple[str, object], ...]:
    out = []
    for name, value in _table(data, where, key).items():
        k = key + (name,)
        if name not in allowed:
            raise where.error(k, f"unknown {what} '{name}'; known: {', '.join(sorted(allowed))}")
        default = allowed[name]
        if isinstance(default, bool):
            ok = isinstance(value, bool)
        elif isinstance(default, int):
            ok = isinstance(value, int) and not isinstance(value, bool)
        elif isinstance(default, float):
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
            value = float(value) if ok else value
        else:  # str or None defaults take strings
            ok = isinstance(value, str)
        if not ok:
            raise where.error(k, f"expected a {type(default).__name__ if default is not None else 'string'}, "
                                 f"got {value!r}")
        out.append((name, value))
    return tuple(out)


def _render_options() -> dict[str, object]:
    from realtime.forward import RenderOptions

    defaults = RenderOptions()
    return {f.name: getattr(defaults, f.name) for f in fields(RenderOptions) if f.name != "supersample" and (
            isinstance(getattr(defaults, f.name), (bool, int, float, str)) or getattr(defaults, f.name) is None)}


def _reference_options() -> dict[str, object]:
    import inspect

    from reference.render import render_reference

    skip = {"scene", "camera", "spp", "passes", "seed", "textures", "progress", "bark_textures", "ground_textures"}
    return {n: p.default for n, p in inspect.signature(render_reference).parameters.items()
            if n not in skip and p.kind is inspect.Parameter.KEYWORD_ONLY}


def _relative(value: str, base: Path | None) -> str:
    if base is None or Path(value).is_absolute():
        return value
    # bundled scene names stay names; files (``x.toml``, ``dir/x``) are found beside the suite
    return str(base / value) if (value.endswith(".toml") or "/" in value) else value


def _experiment(data, index: int, sets: dict, base: Path | None, where: _Where) -> Experiment:
    key = ("experiments", index)
    data = _table(data, where, key, "a table ([[experiments]])")
    _unknown(data, _EXPERIMENT_KEYS, where, key)
    for req in ("name", "scene", "camera"):
        if req not in data:
            raise where.error(key, f"missing key '{req}'")
    for name in ("name", "scene", "camera", "description", "params"):
        if name in data and not isinstance(data[name], str):
            raise where.error(key + (name,), f"expected a string, got {data[name]!r}")
    kwargs: dict = {}
    for name, low in _EXPERIMENT_INTS.items():
        if name in data:
            v = data[name]
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise where.error(key + (name,), f"expected an integer >= {low}, got {v!r}")
            kwargs[name] = v
    if kwargs.get("passes", 16) > kwargs.get("spp", 512):
        raise where.error(key + ("passes",), f"passes {kwargs.get('passes', 16)} exceeds spp {kwargs.get('spp', 512)}")
    th = data.get("thresholds", {})
    if isinstance(th, str):
        if th not in sets:
            raise where.error(key + ("thresholds",), f"no threshold set '{th}'; sets: {', '.join(sorted(sets)) or 'none'}"
                                                     f" (define [thresholds.{th}])")
        thresholds = sets[th]
    else:
        thresholds = _thresholds(th, where, key + ("thresholds",))
    render = _scalar_overrides(data.get("render", {}), _render_options(), where, key + ("render",),
                               "real-time option") if "render" in data else ()
    reference = _scalar_overrides(data.get("reference", {}), _reference_options(), where, key + ("reference",),
                                  "reference option") if "reference" in data else ()
    params = None
    if "params" in data:
        params = _relative(data["params"], base)
        if not Path(params).is_file():
            raise where.error(key + ("params",), f"no parameter file {params}; fix the path (relative to the suite)")
    return Experiment(name=data["name"], scene=_relative(data["scene"], base), camera=data["camera"],
                      thresholds=thresholds, description=data.get("description", ""), render=render,
                      reference=reference, params=params, **kwargs)


def _golden(data, where: _Where) -> GoldenThresholds:
    key = ("golden",)
    data = _table(data, where, key)
    _unknown(data, _GOLDEN_KEYS, where, key)
    fams = _table(data.get("thresholds", {}), where, key + ("thresholds",),
                  "a table of renderer families ([golden.thresholds.default], [golden.thresholds.gpu])")
    by_family = tuple((fam, _thresholds(th, where, key + ("thresholds", fam))) for fam, th in fams.items())
    kwargs = {}
    if "pixel_tolerance" in data:
        tol = _number(data["pixel_tolerance"], where, key + ("pixel_tolerance",))
        if tol < 0:
            raise where.error(key + ("pixel_tolerance",), f"expected a number >= 0, got {tol!r}")
        kwargs["pixel_tolerance"] = tol
    if "alpha" in data:
        kwargs["alpha"] = _alpha(data["alpha"], where, key + ("alpha",))
    return GoldenThresholds(by_family=by_family, **kwargs)


def suite_from_toml(text: str, *, path: str = "suite.toml", base_dir: str | Path | None = None) -> Suite:
    """Parse a suite document; errors name ``path``, the line and the key."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"line (\d+)", str(exc))
        loc = f"{path}:{m.group(1)}" if m else path
        raise CanopyError(f"{loc}: malformed TOML ({exc}); fix the syntax") from exc
    where = _Where(path, key_lines(text))
    base = Path(base_dir) if base_dir is not None else None
    _unknown(data, {"format_version", "suite", "thresholds", "experiments", "golden"}, where, ())
    version = data.get("format_version", FORMAT_VERSION)
    if version != FORMAT_VERSION:
        raise where.error(("format_version",), f"format_version {version!r} is not supported (this Canopy reads "
                                               f"{FORMAT_VERSION})")
    head = _table(data.get("suite", {}), where, ("suite",))
    _unknown(head, _SUITE_KEYS, where, ("suite",))
    for name in ("name", "description", "leaf_study", "lod_study"):
        if name in head and not isinstance(head[name], str):
            raise where.error(("suite", name), f"expected a string, got {head[name]!r}")
    sections = head.get("sections", [])
    if not isinstance(sections, list) or not all(isinstance(s, str) for s in sections):
        raise where.error(("suite", "sections"), f"expected a list of strings, got {sections!r}")
    for s in sections:
        if s not in SECTIONS:
            raise where.error(("suite", "sections"), f"unknown section '{s}'; sections: {', '.join(SECTIONS)}")
    if "leaf_study" in head:
        from comparison.leaf_study import STUDIES

        if head["leaf_study"] not in STUDIES:
            raise where.error(("suite", "leaf_study"), f"unknown leaf study '{head['leaf_study']}'; studies: "
                                                        f"{', '.join(sorted(STUDIES))}")
    if "lod_study" in head:
        from comparison.lod_report import LOD_STUDIES

        if head["lod_study"] not in LOD_STUDIES:
            raise where.error(("suite", "lod_study"), f"unknown lod study '{head['lod_study']}'; studies: "
                                                       f"{', '.join(sorted(LOD_STUDIES))}")
    alpha = _alpha(head["alpha"], where, ("suite", "alpha")) if "alpha" in head else 0.01
    sets_raw = _table(data.get("thresholds", {}), where, ("thresholds",))
    sets = {name: _thresholds(th, where, ("thresholds", name)) for name, th in sets_raw.items()}
    raw = data.get("experiments", [])
    if not isinstance(raw, list):
        raise where.error(("experiments",), "expected an array of tables ([[experiments]])")
    experiments = tuple(_experiment(e, i, sets, base, where) for i, e in enumerate(raw))
    names = [e.name for e in experiments]
    for i, n in enumerate(names):
        if n in names[:i]:
            raise where.error(("experiments", i, "name"), f"experiment name '{n}' is used twice; names must differ")
    if not experiments and "leaf_study" not in head:
        raise where.error(("experiments",), "the suite has no [[experiments]] (and no leaf_study)")
    golden = _golden(data["golden"], where) if "golden" in data else None
    return Suite(name=head.get("name", Path(path).stem), description=head.get("description", ""),
                 experiments=experiments, leaf_study=head.get("leaf_study"), lod_study=head.get("lod_study"),
                 alpha=alpha, golden=golden,
                 path=str(path), **{s: s in sections for s in SECTIONS})


def load_suite(path: str | Path) -> Suite:
    """Read a suite file (scene and parameter paths in it are relative to its folder)."""
    p = Path(path)
    if not p.is_file():
        raise CanopyError(f"{p}: no such suite file; pass a bundled suite name ({', '.join(bundled_suite_names())}) "
                          f"or a suite .toml path")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise CanopyError(f"{p}: cannot read the suite ({exc}); pass a UTF-8 TOML file") from exc
    return suite_from_toml(text, path=str(p), base_dir=p.parent)


def bundled_suite_path(name: str) -> Path:
    return Path(str(resources.files("comparison") / "suite_files" / f"{name}.toml"))


def bundled_suite_names() -> list[str]:
    folder = Path(str(resources.files("comparison") / "suite_files"))
    return sorted(p.stem for p in folder.glob("*.toml"))


# ------------------------------------------------------------------------------------------------
# writing


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(v)


def _inline(pairs) -> str:
    return "{ " + ", ".join(f"{k} = {_toml_value(v)}" for k, v in pairs) + " }"


def _threshold_lines(ths: tuple[Threshold, ...]) -> list[str]:
    return [f"{t.metric} = {_inline(t.to_json().items())}" for t in ths]


def suite_to_toml(suite: Suite) -> str:
    """A suite file for ``suite`` (threshold sets shared by several experiments are written once)."""
    out = [f"format_version = {FORMAT_VERSION}", "", "[suite]", f"name = {_toml_value(suite.name)}",
           f"description = {_toml_value(suite.description)}", f"alpha = {_toml_value(suite.alpha)}"]
    sections = [s for s in SECTIONS if getattr(suite, s)]
    if sections:
        out.append(f"sections = {_toml_value(sections)}")
    if suite.leaf_study:
        out.append(f"leaf_study = {_toml_value(suite.leaf_study)}")
    if suite.lod_study:
        out.append(f"lod_study = {_toml_value(suite.lod_study)}")
    sets: dict[tuple, str] = {}
    for e in suite.experiments:
        if e.thresholds not in sets:
            sets[e.thresholds] = f"set{len(sets) + 1}"
    for ths, name in sets.items():
        out += ["", f"[thresholds.{name}]", *_threshold_lines(ths)]
    default = Experiment("", "", "", ())
    for e in suite.experiments:
        out += ["", "[[experiments]]", f"name = {_toml_value(e.name)}", f"scene = {_toml_value(e.scene)}",
                f"camera = {_toml_value(e.camera)}"]
        if e.description:
            out.append(f"description = {_toml_value(e.description)}")
        out.append(f"thresholds = {_toml_value(sets[e.thresholds])}")
        for name in _EXPERIMENT_INTS:
            if getattr(e, name) != getattr(default, name):
                out.append(f"{name} = {getattr(e, name)}")
        if e.params:
            out.append(f"params = {_toml_value(e.params)}")
        if e.render:
            out.append(f"render = {_inline(e.render)}")
        if e.reference:
            out.append(f"reference = {_inline(e.reference)}")
    if suite.golden is not None:
        g = suite.golden
        out += ["", "[golden]", f"pixel_tolerance = {_toml_value(g.pixel_tolerance)}", f"alpha = {_toml_value(g.alpha)}"]
        for fam, ths in g.by_family:
            out += ["", f"[golden.thresholds.{fam}]", *_threshold_lines(ths)]
    return "\n".join(out) + "\n"
