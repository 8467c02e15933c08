"""Camera paths: key frames recorded while flying, interpolated, saved, and played back to images.

A :class:`CameraPath` is a list of :class:`CameraKey` (time in seconds, position, target, up, vertical
field of view). :meth:`CameraPath.sample` interpolates it at any time:

* position: Catmull-Rom through the keys (the non-uniform variant: tangents from the neighbouring keys'
  positions divided by their time spacing, one-sided at the ends), or linear;
* orientation: the unit view directions are slerped and the look distance ``|target - position|`` is
  interpolated linearly, so the target follows the view direction, not a straight line between targets;
* up and field of view: linear (up renormalised).

At a key's time the sample is that key exactly. Before the first key and after the last the path
holds still.

Files are TOML (``.toml``) or JSON (``.json``), chosen by the suffix::

    format = "canopy-camera-path"
    version = 1
    interpolation = "catmull-rom"     # or "linear"
    scene = "tree-dense"              # optional: the scene it was recorded in
    [[keys]]
    time = 0.0
    position = [1.0, 2.0, 8.0]
    target = [0.0, 2.0, 0.0]
    up = [0.0, 1.0, 0.0]              # optional, default +y
    fov_y_deg = 40.0

:func:`render_sequence` plays a path back through the demo pipeline (headless, no window) into numbered
PNGs at a fixed frame rate; ``canopy path play`` is its command line. :class:`CameraRecorder` is the
viewer's recorder (continuous key frames at a fixed interval while recording, or one key on demand).
"""

from __future__ import annotations

import json
import math
import os
from bisect import bisect_right
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from scenes.errors import CanopyError
from scenes.imageio import write_png_u8
from scenes.scene import Camera

__all__ = ["CameraKey", "CameraPath", "CameraRecorder", "INTERPOLATIONS", "PATH_FORMAT", "PATH_VERSION",
           "check_pattern", "frame_count", "render_sequence", "slerp"]

PATH_FORMAT = "canopy-camera-path"
PATH_VERSION = 1
INTERPOLATIONS = ("catmull-rom", "linear")
_SUFFIXES = (".toml", ".json")


@dataclass
class CameraKey:
    """One key frame: ``time`` in seconds, world-space ``position`` / ``target`` / ``up``, ``fov_y_deg``."""

    time: float
    position: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 1.0, 0.0)
    fov_y_deg: float = 40.0

    @classmethod
    def from_camera(cls, camera: Camera, time: float) -> "CameraKey":
        return cls(time=float(time), position=_vec3(camera.position), target=_vec3(camera.target),
                   up=_vec3(camera.up), fov_y_deg=float(camera.fov_y_deg))

    def camera(self, width: int = 256, height: int = 256) -> Camera:
        return Camera(position=self.position, target=self.target, up=self.up, fov_y_deg=self.fov_y_deg,
                      width=int(width), height=int(height))

    def to_dict(self) -> dict:
        return {"time": float(self.time), "position": list(self.position), "target": list(self.target),
                "up": list(self.up), "fov_y_deg": float(self.fov_y_deg)}


def _vec3(v) -> tuple[float, float, float]:
    a = np.asarray(v, dtype=np.float64).reshape(3)
    return (float(a[0]), float(a[1]), float(a[2]))


def slerp(a: np.ndarray, b: np.ndarray, u: float) -> np.ndarray:
    """Spherical interpolation of unit vectors ``a`` -> ``b`` (``u`` in [0, 1]); opposite vectors turn
    about an axis perpendicular to ``a``."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    d = float(np.clip(a @ b, -1.0, 1.0))
    if d > 1.0 - 1e-10:
        v = a + u * (b - a)
        return v / np.linalg.norm(v)
    if d < -1.0 + 1e-10:   # antipodal: any great circle; pick one through a perpendicular axis
        axis = np.cross(a, [0.0, 1.0, 0.0] if abs(a[1]) < 0.9 else [1.0, 0.0, 0.0])
        axis /= np.linalg.norm(axis)
        b_perp = np.cross(axis, a)
        theta = math.pi * u
        return a * math.cos(theta) + b_perp * math.sin(theta)
    theta = math.acos(d)
    s = math.sin(theta)
    return (math.sin((1.0 - u) * theta) * a + math.sin(u * theta) * b) / s


@dataclass
class CameraPath:
    """Key frames sorted by time; see the module docstring for the interpolation."""

    keys: list[CameraKey] = field(default_factory=list)
    interpolation: str = "catmull-rom"
    scene: str | None = None

    # -- basic properties -------------------------------------------------------------------------
    @property
    def start(self) -> float:
        return float(self.keys[0].time) if self.keys else 0.0

    @property
    def end(self) -> float:
        return float(self.keys[-1].time) if self.keys else 0.0

    @property
    def duration(self) -> float:
        return self.end - self.start

    def __len__(self) -> int:
        return len(self.keys)

    def add(self, camera: Camera, time: float) -> CameraKey:
        """Append a key for ``camera`` at ``time`` (which must be later than the last key)."""
        if self.keys and not time > self.keys[-1].time:
            raise CanopyError(f"camera path: key time {time:g} s is not after the last key "
                              f"({self.keys[-1].time:g} s); times must increase")
        key = CameraKey.from_camera(camera, time)
        self.keys.append(key)
        return key

    def validate(self, where: str = "camera path") -> "CameraPath":
        if self.interpolation not in INTERPOLATIONS:
            raise CanopyError(f"{where}: interpolation '{self.interpolation}': choose one of "
                              f"{', '.join(INTERPOLATIONS)}")
        if not self.keys:
            raise CanopyError(f"{where}: no key frames; add at least one [[keys]] table")
        for i, k in enumerate(self.keys):
            for name in ("time", "fov_y_deg"):
                v = getattr(k, name)
                if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                    raise CanopyError(f"{where}: keys[{i}].{name} = {v!r}: needs a finite number")
            if abs(k.time) > MAX_KEY_TIME_S:
                raise CanopyError(f"{where}: keys[{i}].time = {k.time:g} s: use |time| <= {MAX_KEY_TIME_S:g} s")
            if not 0.0 < k.fov_y_deg < 180.0:
                raise CanopyError(f"{where}: keys[{i}].fov_y_deg = {k.fov_y_deg}: must lie in (0, 180) degrees")
            try:
                k.camera().validate()
            except CanopyError as exc:
                raise CanopyError(f"{where}: keys[{i}]: {exc}") from None
            if i and not k.time > self.keys[i - 1].time:
                raise CanopyError(f"{where}: keys[{i}].time = {k.time:g} s is not after keys[{i - 1}].time = "
                                  f"{self.keys[i - 1].time:g} s; key times must increase strictly")
        return self

    # -- interpolation ----------------------------------------------------------------------------
    def sample(self, t: float, *, width: int = 256, height: int = 256) -> Camera:
        """The camera at time ``t`` (seconds, clamped to the path's range)."""
        if not self.keys:
            raise CanopyError("camera path: no key frames to sample; record or load a path first")
        keys = self.keys
        t = float(t)
        if len(keys) == 1 or t <= keys[0].time:
            return keys[0].camera(width, height)
        if t >= keys[-1].time:
            return keys[-1].camera(width, height)
        times = [k.time for k in keys]
        i = bisect_right(times, t) - 1          # keys[i].time <= t < keys[i + 1].time
        k0, k1 = keys[i], keys[i + 1]
        if t == k0.time:
            return k0.camera(width, height)
        h = k1.time - k0.time
        u = (t - k0.time) / h
        p = [np.asarray(k.position, dtype=np.float64) for k in keys]
        if self.interpolation == "linear":
            pos = p[i] + u * (p[i + 1] - p[i])
        else:
            m0, m1 = self._tangent(p, times, i), self._tangent(p, times, i + 1)
            u2, u3 = u * u, u * u * u
            pos = ((2 * u3 - 3 * u2 + 1) * p[i] + (u3 - 2 * u2 + u) * h * m0
                   + (-2 * u3 + 3 * u2) * p[i + 1] + (u3 - u2) * h * m1)
        d0 = np.subtract(k0.target, k0.position)
        d1 = np.subtract(k1.target, k1.position)
        l0, l1 = float(np.linalg.norm(d0)), float(np.linalg.norm(d1))
        forward = slerp(d0 / l0, d1 / l1, u)
        distance = l0 + u * (l1 - l0)
        up = np.asarray(k0.up, dtype=np.float64) + u * (np.subtract(k1.up, k0.up))
        n = float(np.linalg.norm(up))
        up = up / n if n > 1e-9 else np.asarray(k0.up, dtype=np.float64)
        if abs(float(forward @ up)) > 1.0 - 1e-6:   # looking straight along up: borrow the keys' up
            up = np.asarray(k0.up if abs(float(forward @ np.asarray(k0.up))) < 1 - 1e-6 else k1.up)
        fov = k0.fov_y_deg + u * (k1.fov_y_deg - k0.fov_y_deg)
        return Camera(position=_vec3(pos), target=_vec3(pos + forward * distance), up=_vec3(up),
                      fov_y_deg=float(fov), width=int(width), height=int(height))

    @staticmethod
    def _tangent(p: Sequence[np.ndarray], times: Sequence[float], i: int) -> np.ndarray:
        """dp/dt at key ``i``: central difference over the neighbours, one-sided at the ends."""
        lo, hi = max(i - 1, 0), min(i + 1, len(p) - 1)
        return (p[hi] - p[lo]) / (times[hi] - times[lo])

    def frame_times(self, fps: float) -> np.ndarray:
        """Sample times of a playback at ``fps``: start, start + 1/fps, ... up to and including the end."""
        return self.start + np.arange(frame_count(self.duration, fps)) / float(fps)

    # -- files ------------------------------------------------------------------------------------
    def to_dict(self) -> dict:
        d = {"format": PATH_FORMAT, "version": PATH_VERSION, "interpolation": self.interpolation}
        if self.scene:
            d["scene"] = self.scene
        d["keys"] = [k.to_dict() for k in self.keys]
        return d

    def save(self, path: str | os.PathLike) -> Path:
        """Write the path as TOML or JSON (by the suffix), atomically; returns the path."""
        from scenes.atomic import write_text

        path = Path(path)
        suffix = path.suffix.lower()
        if suffix not in _SUFFIXES:
            raise CanopyError(f"{path}: unsupported camera path type '{suffix}'; use .toml or .json")
        self.validate(str(path))
        if suffix == ".toml":
            text = _toml(self.to_dict())
        else:
            text = json.dumps(self.to_dict(), indent=2) + "\n"
        return write_text(path, text)

    @classmethod
    def from_dict(cls, data, where: str = "camera path") -> "CameraPath":
        if not isinstance(data, dict):
            raise CanopyError(f"{where}: expected a table with a 'keys' list, got {type(data).__name__}")
        fmt = data.get("format", PATH_FORMAT)
        if fmt != PATH_FORMAT:
            raise CanopyError(f"{where}: format = {fmt!r} is not a camera path (expected {PATH_FORMAT!r})")
        version = data.get("version", PATH_VERSION)
        if version != PATH_VERSION:
            raise CanopyError(f"{where}: camera path version {version!r}; this Canopy reads version {PATH_VERSION}")
        unknown = set(data) - {"format", "version", "interpolation", "scene", "keys"}
        if unknown:
            raise CanopyError(f"{where}: unknown field(s) {', '.join(sorted(unknown))}; expected format, version, "
                              f"interpolation, scene, keys")
        interpolation = data.get("interpolation", "catmull-rom")
        if not isinstance(interpolation, str):
            raise CanopyError(f"{where}: interpolation must be a string ({', '.join(INTERPOLATIONS)})")
        scene = data.get("scene")
        if scene is not None and not isinstance(scene, str):
            raise CanopyError(f"{where}: scene must be a string (a scene name)")
        raw_keys = data.get("keys")
        if raw_keys is None:
            raise CanopyError(f"{where}: no 'keys' list; add [[keys]] tables with time, position, target, fov_y_deg")
        if not isinstance(raw_keys, list):
            raise CanopyError(f"{where}: 'keys' must be a list of tables")
        keys = [_key_from_dict(k, f"{where}: keys[{i}]") for i, k in enumerate(raw_keys)]
        return cls(keys=keys, interpolation=interpolation, scene=scene).validate(where)

    @classmethod
    def load(cls, path: str | os.PathLike) -> "CameraPath":
        """Read a TOML or JSON camera path; malformed files raise :class:`CanopyError` naming the problem."""
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix not in _SUFFIXES:
            raise CanopyError(f"{path}: unsupported camera path type '{suffix}'; use .toml or .json")
        if not path.is_file():
            raise CanopyError(f"{path}: no such camera path file; record one with 'canopy view' (R) or check the name")
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise CanopyError(f"{path}: cannot read the camera path ({exc})") from None
        try:
            if suffix == ".toml":
                import tomllib

                data = tomllib.loads(text)
            else:
                data = json.loads(text)
        except (ValueError, TypeError) as exc:   # TOMLDecodeError and JSONDecodeError are ValueErrors
            kind = "TOML" if suffix == ".toml" else "JSON"
            raise CanopyError(f"{path}: malformed {kind} ({exc}); fix the file or record it again") from None
        return cls.from_dict(data, str(path))


def _toml(d: dict) -> str:
    """The path as compact TOML (one line per vector, so that files stay easy to edit by hand)."""
    def value(v):
        if isinstance(v, str):
            return json.dumps(v)            # a JSON string is a valid TOML basic string
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(float(v)) if isinstance(v, float) else str(v)

    lines = [f"{k} = {value(v)}" for k, v in d.items() if k != "keys"]
    for key in d.get("keys", []):
        lines += ["", "[[keys]]"] + [f"{k} = {value(v)}" for k, v in key.items()]
    return "\n".join(lines) + "\n"


def _key_from_dict(d, where: str) -> CameraKey:
    if not isinstance(d, dict):
        raise CanopyError(f"{where}: expected a table with time, position, target, fov_y_deg")
    missing = [k for k in ("time", "position", "target", "fov_y_deg") if k not in d]
    if missing:
        raise CanopyError(f"{where}: missing {', '.join(missing)}")
    unknown = set(d) - {"time", "position", "target", "up", "fov_y_deg"}
    if unknown:
        raise CanopyError(f"{where}: unknown field(s) {', '.join(sorted(unknown))}")

    def number(name):
        v = d[name]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise CanopyError(f"{where}.{name} = {v!r}: needs a finite number")
        return float(v)

    def vec(name, default=None):
        v = d.get(name, default)
        if (not isinstance(v, (list, tuple)) or len(v) != 3
                or any(isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) for x in v)):
            raise CanopyError(f"{where}.{name} = {v!r}: needs 3 finite numbers [x, y, z]")
        return tuple(float(x) for x in v)

    return CameraKey(time=number("time"), position=vec("position"), target=vec("target"),
                     up=vec("up", [0.0, 1.0, 0.0]), fov_y_deg=number("fov_y_deg"))


#: largest |time| of a key frame, seconds (a day: a path is a flight, not a calendar)
MAX_KEY_TIME_S = 86400.0


def frame_count(duration: float, fps: float) -> int:
    """Frames of a playback of ``duration`` seconds at ``fps``, both ends included (at most
    :data:`scenes.limits.MAX_FRAMES`)."""
    from scenes.limits import MAX_FRAMES

    if not (fps > 0 and math.isfinite(fps)):
        raise CanopyError(f"fps = {fps}: must be a positive number")
    frames = max(duration, 0.0) * fps
    if not math.isfinite(frames) or frames + 1 > MAX_FRAMES:
        raise CanopyError(f"a {duration:g} s path at {fps:g} fps is {frames:.3g} frames; the limit is {MAX_FRAMES}: "
                          f"lower the fps or shorten the path")
    return int(math.floor(frames + 1e-9)) + 1


def check_pattern(pattern: str) -> str:
    """A frame file-name pattern: one ``{}`` field for the frame number, a plain ``.png`` file name (no
    folder part, so every frame stays inside the output folder), distinct names per frame."""
    if not isinstance(pattern, str) or "{" not in pattern:
        raise CanopyError(f"frame name pattern {pattern!r} needs a '{{}}' field for the frame number")
    try:
        names = [pattern.format(k) for k in (0, 1, 12345)]
    except (IndexError, KeyError, ValueError, TypeError) as exc:
        raise CanopyError(f"frame name pattern {pattern!r}: {exc}; use one field such as '{{:05d}}'") from None
    if len(set(names)) != len(names):
        raise CanopyError(f"frame name pattern {pattern!r} gives every frame the same name; use a '{{}}' field")
    for name in names:
        if "/" in name or "\\" in name or os.sep in name or name in (".", "..") or name.startswith(".."):
            raise CanopyError(f"frame name pattern {pattern!r}: gives {name!r}, not a plain file name; frames are "
                              f"written inside --out, so leave folders out of the pattern")
        if not name.lower().endswith(".png"):
            raise CanopyError(f"frame name pattern {pattern!r}: frames are PNG; end the pattern with .png")
        if len(os.fsencode(name)) > 200:
            raise CanopyError(f"frame name pattern {pattern!r}: names of {len(os.fsencode(name))} bytes are too long")
    return pattern


class CameraRecorder:
    """Builds a :class:`CameraPath` while flying.

    While :attr:`recording`, :meth:`tick` advances the path clock by the frame time and adds a key every
    ``interval`` seconds; :meth:`add_key` adds one key now (when not recording, the clock first moves on
    by ``manual_spacing`` seconds, so that hand-placed keys are that far apart in the playback).
    """

    def __init__(self, path: CameraPath | None = None, *, interval: float = 0.5, manual_spacing: float = 1.0):
        self.path = path if path is not None else CameraPath()
        self.interval = float(interval)
        self.manual_spacing = float(manual_spacing)
        self.recording = False
        self.clock = self.path.end
        self._since_key = 0.0

    def start(self, camera: Camera) -> None:
        self.recording = True
        self._since_key = 0.0
        if self.path.keys:
            self.clock = self.path.end + self.interval
        self.path.add(camera, self.clock)

    def stop(self, camera: Camera | None = None) -> None:
        if self.recording and camera is not None and self._since_key > 1e-3:
            self.path.add(camera, self.clock)
        self.recording = False

    def toggle(self, camera: Camera) -> bool:
        (self.stop if self.recording else self.start)(camera)
        return self.recording

    def tick(self, dt: float, camera: Camera) -> bool:
        """Advance by ``dt`` seconds; returns True when a key was added."""
        if not self.recording:
            return False
        self.clock += float(dt)
        self._since_key += float(dt)
        if self._since_key >= self.interval:
            self._since_key = 0.0
            self.path.add(camera, self.clock)
            return True
        return False

    def add_key(self, camera: Camera) -> CameraKey:
        if self.recording:
            if self.path.keys and not self.clock > self.path.end:
                self.clock = self.path.end + 1e-3
            self._since_key = 0.0
        elif self.path.keys:
            self.clock = self.path.end + self.manual_spacing
        return self.path.add(camera, self.clock)

    def clear(self) -> None:
        self.path.keys.clear()
        self.recording = False
        self.clock = 0.0
        self._since_key = 0.0


def render_sequence(scene, path, out_dir: str | os.PathLike, fps: float = 30.0, width: int = 640,
                    height: int = 360, settings=None, *, render_options=None, textures=None,
                    pattern: str = "frame_{:05d}.png", progress: Callable[[int, int], None] | None = None,
                    ctx=None) -> list[Path]:
    """Play ``path`` back through the demo pipeline into ``out_dir`` as numbered PNGs (tone mapped).

    ``scene``: a :class:`~scenes.scene.Scene` or a scene name; ``path``: a :class:`CameraPath` or a
    camera path file; ``fps``: frames per second of path time (frames at start + k / fps, both ends
    included, see :func:`frame_count`); ``settings``: :class:`~realtime.pipeline.PipelineSettings`
    (eye adaptation runs with dt = 1 / fps, so the sequence matches a real-time playback).
    Runs headless (EGL) unless a ``ctx`` is given. Returns the written files in order.
    """
    from realtime.forward import RenderOptions
    from realtime.pipeline import Pipeline, PipelineSettings

    if isinstance(scene, str):
        from scenes.catalogue import get_scene

        scene = get_scene(scene)
    if not isinstance(path, CameraPath):
        path = CameraPath.load(path)
    path.validate()
    check_pattern(pattern)
    times = path.frame_times(fps)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    pipeline = Pipeline(scene, width=int(width), height=int(height), settings=settings or PipelineSettings(),
                        render_options=render_options or RenderOptions(supersample=1), textures=textures,
                        timers=False, ctx=ctx)
    written = []
    try:
        for k, t in enumerate(times):
            frame = pipeline.render(path.sample(float(t), width=width, height=height), dt=1.0 / float(fps))
            written.append(write_png_u8(out_dir / pattern.format(k), frame.ldr()))
            if progress is not None:
                progress(k + 1, len(times))
    finally:
        pipeline.release()
    return written
