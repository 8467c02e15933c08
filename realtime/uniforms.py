"""Uniforms written only when they change: the per-frame part of the lean frame loop.

A :class:`UniformWriter` wraps one program and remembers the last value (or bytes) it gave each
uniform; :meth:`UniformWriter.set` and :meth:`UniformWriter.write` skip the GL call when nothing
changed, and names the program does not have (the GLSL compiler drops unused uniforms) are looked up
once. Frame after frame most uniforms (texture units, material knobs, the sun) stay put, so a frame
writes only the camera and what the user edited.
"""

from __future__ import annotations

__all__ = ["UniformWriter"]

_MISSING = object()


class UniformWriter:
    """Change-only uniform writes for ``program`` (module docstring)."""

    __slots__ = ("program", "_members", "_last")

    def __init__(self, program) -> None:
        self.program = program
        self._members: dict[str, object] = {}
        self._last: dict[str, object] = {}

    def _member(self, name: str):
        m = self._members.get(name, _MISSING)
        if m is _MISSING:
            m = self._members[name] = self.program[name] if name in self.program else None
        return m

    def has(self, name: str) -> bool:
        """Whether the program has the uniform (looked up once)."""
        return self._member(name) is not None

    def set(self, name: str, value) -> None:
        """``program[name].value = value`` unless it already holds ``value`` (or has no such uniform)."""
        if self._last.get(name, _MISSING) == value:
            return
        m = self._member(name)
        if m is not None:
            m.value = value
        self._last[name] = value

    def update(self, values: dict) -> None:
        """:meth:`set` of every item; a dictionary whose every item the program already holds is one
        comparison of item views (a frame's common case: nothing changed)."""
        if values.items() <= self._last.items():
            return
        for name, value in values.items():
            self.set(name, value)

    def write(self, name: str, data: bytes) -> None:
        """``program[name].write(data)`` (matrices) unless the same bytes were written last."""
        if self._last.get(name, _MISSING) == data:
            return
        m = self._member(name)
        if m is not None:
            m.write(data)
        self._last[name] = data

    def forget(self, name: str | None = None) -> None:
        """Drop the remembered value of ``name`` (all when None): the next write goes through (after
        someone else wrote the uniform directly)."""
        if name is None:
            self._last.clear()
        else:
            self._last.pop(name, None)
