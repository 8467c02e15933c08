"""Which Mitsuba variant renders on this machine, found once and cached.

Dr.Jit 1.5's LLVM backend emits ``llvm.minimum``/``llvm.maximum``; LLVM 14/15 cannot lower them and
the process aborts ("LLVM ERROR: Cannot select ... fminimum"). So:

1. :func:`find_libllvm` looks for a libLLVM >= 16 (Debian 12: ``apt-get install libllvm19`` gives
   ``/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1``) and :func:`configure_llvm` points
   ``DRJIT_LIBLLVM_PATH`` at it before Mitsuba is imported.
2. :func:`detect` probes each RGB variant in a subprocess (:mod:`scenes._mitsuba_probe`) with a tiny render:
   an abort kills only the probe. Results are cached per machine in ``<cache>/mitsuba-variants.json``,
   keyed by a fingerprint of the interpreter, the Mitsuba and Dr.Jit versions, the libLLVM path and
   the presence of an NVIDIA device.
3. :func:`choose_variant` takes, in order: an explicit ``variant`` argument (``--variant``), the
   ``CANOPY_MITSUBA_VARIANT`` environment variable, else the first working one of
   cuda_ad_rgb, llvm_ad_rgb, scalar_rgb.

:func:`activate_variant` does all of this and sets the variant; every command that renders or bakes
calls it (``reference.variant.activate`` adds the reference's Python plugins on top). It lives in ``scenes``
because both sides use Mitsuba: the reference renders with it, the real-time bakes cast rays with it.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import re
import socket
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field
from importlib import metadata
from pathlib import Path

from scenes.atomic import write_text
from scenes.cache import cache_dir, cache_entry_path, can_store
from scenes.errors import CanopyError

__all__ = ["VARIANT_ORDER", "ENV_VARIANT", "ProbeResult", "Detection", "find_libllvm", "configure_llvm",
           "cache_dir", "probe_variant", "detect", "choose_variant", "check_variant_name", "activate_variant",
           "active_variant"]

VARIANT_ORDER = ("cuda_ad_rgb", "llvm_ad_rgb", "scalar_rgb")
ENV_VARIANT = "CANOPY_MITSUBA_VARIANT"
MIN_LLVM_MAJOR = 16
PROBE_TIMEOUT_S = 240.0
_LLVM_DIRS = ("/usr/lib/x86_64-linux-gnu", "/usr/lib/aarch64-linux-gnu", "/usr/lib64", "/usr/lib",
              "/usr/local/lib", "/opt/homebrew/opt/llvm/lib", "/usr/local/opt/llvm/lib")

_active: str | None = None


@dataclass
class ProbeResult:
    variant: str
    ok: bool
    seconds: float
    message: str


@dataclass
class Detection:
    fingerprint: str
    libllvm: str | None
    probes: list[ProbeResult] = field(default_factory=list)
    created: float = field(default_factory=time.time)

    def working(self) -> list[str]:
        return [p.variant for p in self.probes if p.ok]


def _llvm_major(path: Path) -> int | None:
    m = re.search(r"libLLVM(?:-(\d+))?[^/]*?\.(?:so|dylib)(?:\.(\d+))?", path.name)
    if not m:
        return None
    major = m.group(1) or m.group(2)
    return int(major) if major else None


def find_libllvm(min_major: int = MIN_LLVM_MAJOR) -> Path | None:
    """The newest libLLVM with major version >= ``min_major`` on this machine, or None.

    An existing ``DRJIT_LIBLLVM_PATH`` wins if it points at a compatible file.
    """
    env = os.environ.get("DRJIT_LIBLLVM_PATH")
    if env and Path(env).is_file() and (_llvm_major(Path(env)) or 0) >= min_major:
        return Path(env)
    candidates: list[tuple[int, Path]] = []
    dirs = list(_LLVM_DIRS) + [str(p / "lib") for p in sorted(Path("/usr/lib").glob("llvm-*"))]
    for d in dirs:
        base = Path(d)
        if not base.is_dir():
            continue
        for p in base.glob("libLLVM*"):
            major = _llvm_major(p)
            if major is not None and major >= min_major and p.is_file():
                candidates.append((major, p))
    if not candidates:
        return None
    candidates.sort(key=lambda c: (c[0], len(c[1].name)))
    return candidates[-1][1]


def configure_llvm() -> Path | None:
    """Point ``DRJIT_LIBLLVM_PATH`` at a compatible libLLVM (call before importing Mitsuba)."""
    lib = find_libllvm()
    if lib is not None:
        os.environ["DRJIT_LIBLLVM_PATH"] = str(lib)
    return lib


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "missing"


def _fingerprint(libllvm: Path | None) -> str:
    parts = [socket.gethostname(), platform.machine(), sys.executable, _version("mitsuba"), _version("drjit"),
             str(libllvm), str(Path("/dev/nvidia0").exists() or Path("/dev/nvidiactl").exists())]
    return hashlib.sha256("|".join(parts).encode()).hexdigest()[:16]


def _first_line(text: str) -> str:
    for line in text.splitlines():
        if "LLVM ERROR" in line:
            return line.strip()
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    return lines[-1] if lines else ""


def probe_variant(variant: str, *, timeout_s: float = PROBE_TIMEOUT_S) -> ProbeResult:
    """Render a tiny scene with ``variant`` in a subprocess; never raises, never aborts the caller."""
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parent.parent)
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([sys.executable, "-m", "scenes._mitsuba_probe", variant], env=env, capture_output=True,
                              text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return ProbeResult(variant, False, timeout_s, f"timed out after {timeout_s:.0f} s")
    seconds = time.perf_counter() - t0
    if proc.returncode == 0:
        for line in reversed(proc.stdout.splitlines()):
            if line.startswith("{"):
                data = json.loads(line)
                return ProbeResult(variant, bool(data["ok"]), seconds, data["message"])
    why = _first_line(proc.stderr + "\n" + proc.stdout) or f"exit code {proc.returncode}"
    if proc.returncode < 0:
        why = f"crashed (signal {-proc.returncode}): {why}"
    if "cuda" in variant and ("CUDA" in why or "cuda" in why):
        why = f"no usable CUDA device or driver ({why[:90]}{'...' if len(why) > 90 else ''})"
    return ProbeResult(variant, False, seconds, why)


def _load_cache(path: Path, fingerprint: str) -> Detection | None:
    try:
        data = json.loads(path.read_text())
        if not isinstance(data, dict) or data.get("fingerprint") != fingerprint:
            return None
        probes = [ProbeResult(**p) for p in data["probes"]]
        ok = (all(isinstance(p.variant, str) and isinstance(p.ok, bool) and isinstance(p.message, str)
                  and isinstance(p.seconds, (int, float)) for p in probes)
              and {p.variant for p in probes} == set(VARIANT_ORDER)
              and (data["libllvm"] is None or isinstance(data["libllvm"], str)))
        if not ok:
            return None
        return Detection(fingerprint=data["fingerprint"], libllvm=data["libllvm"], probes=probes,
                         created=float(data["created"]))
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None  # missing or corrupt (not the object this module writes): probe again


def _store(path: Path, detection: Detection) -> None:
    """Write the detection to the cache when it can be stored (a read-only cache just probes again)."""
    if can_store(path):
        write_text(path, json.dumps(asdict(detection), indent=2))


def detect(*, refresh: bool = False, progress=None) -> Detection:
    """Probe the variants (or read the cached result for this machine).

    ``progress(variant)`` is called before each probe, for a status line.
    """
    lib = configure_llvm()
    fingerprint = _fingerprint(lib)
    path = cache_entry_path(".", "mitsuba-variants.json")
    if not refresh:
        cached = _load_cache(path, fingerprint)
        if cached is not None:
            return cached
    try:
        import mitsuba  # noqa: F401  (only to list the compiled variants; no variant is set)

        available = set(mitsuba.variants())
    except ImportError as exc:
        raise CanopyError(f"Mitsuba is not installed ({exc}); run 'make test' or 'pip install mitsuba'") from exc
    detection = Detection(fingerprint=fingerprint, libllvm=str(lib) if lib else None)
    for variant in VARIANT_ORDER:
        if variant not in available:
            detection.probes.append(ProbeResult(variant, False, 0.0, "not compiled into this Mitsuba build"))
            continue
        if variant.startswith("llvm") and lib is None:
            detection.probes.append(ProbeResult(
                variant, False, 0.0,
                f"no libLLVM >= {MIN_LLVM_MAJOR} found (Dr.Jit aborts with older ones); "
                f"install it: apt-get install libllvm19"))
            continue
        if progress is not None:
            progress(variant)
        detection.probes.append(probe_variant(variant))
    _store(path, detection)
    return detection


def check_variant_name(variant: str | None) -> str | None:
    """``variant`` (or ``$CANOPY_MITSUBA_VARIANT``) checked by name before any probing; None stays None."""
    wanted = variant or os.environ.get(ENV_VARIANT) or None
    if wanted and wanted not in VARIANT_ORDER:
        where = "--variant" if variant else ENV_VARIANT
        raise CanopyError(f"{where} = '{wanted}': unknown Mitsuba variant; choose one of {', '.join(VARIANT_ORDER)}")
    return variant


def choose_variant(variant: str | None = None, *, detection: Detection | None = None) -> str:
    """The variant to render with: ``variant``, else ``$CANOPY_MITSUBA_VARIANT``, else the best working."""
    wanted = variant or os.environ.get(ENV_VARIANT) or None
    detection = detection or detect()
    working = detection.working()
    if wanted:
        if wanted not in VARIANT_ORDER:
            raise CanopyError(f"unknown Mitsuba variant '{wanted}'; choose one of {', '.join(VARIANT_ORDER)}")
        if wanted not in working:
            probe = next(p for p in detection.probes if p.variant == wanted)
            raise CanopyError(f"Mitsuba variant '{wanted}' does not render here: {probe.message}; "
                              f"working variants: {', '.join(working) or 'none'} (run 'canopy doctor')")
        return wanted
    if not working:
        reasons = "; ".join(f"{p.variant}: {p.message}" for p in detection.probes)
        raise CanopyError(f"no Mitsuba variant renders on this machine ({reasons}); run 'canopy doctor --refresh'")
    return working[0]


def activate_variant(variant: str | None = None) -> str:
    """Find libLLVM, choose a working variant and set it in this process; returns its name. (No plugins:
    :func:`reference.variant.activate` registers the reference's BSDFs too.)

    Falls back to scalar_rgb with a one-line message on stderr when llvm is unavailable.
    """
    global _active
    detection = detect()
    import mitsuba as mi

    while True:
        chosen = choose_variant(variant, detection=detection)
        try:
            mi.set_variant(chosen)
            break
        except (ImportError, RuntimeError, OSError) as exc:  # cached as working, but does not load here
            from scenes.signals import check_interrupted

            check_interrupted()  # a signal inside the import is not the variant's fault
            why = " ".join(str(exc).split())[:120] or type(exc).__name__
            print(f"canopy: warning: Mitsuba variant {chosen} was cached as working but fails to load ({why}); "
                  f"marked unusable in the cache", file=sys.stderr)
            for p in detection.probes:
                if p.variant == chosen:
                    p.ok, p.message = False, f"fails to load: {why}"
            _store(cache_entry_path(".", "mitsuba-variants.json"), detection)
    if chosen == "scalar_rgb" and not (variant or os.environ.get(ENV_VARIANT)):
        llvm = next((p for p in detection.probes if p.variant == "llvm_ad_rgb"), None)
        if llvm is not None and not llvm.ok:
            print(f"canopy: using Mitsuba scalar_rgb (slow): llvm_ad_rgb unavailable: {llvm.message}",
                  file=sys.stderr)
    _active = chosen
    return chosen


def active_variant() -> str | None:
    return _active
