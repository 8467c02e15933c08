"""The interactive viewer (``canopy view``): the demo pipeline in a window with an ImGui panel.

:mod:`.fly` (the fly camera) and :mod:`.gui` (the panels, the generic dataclass editor, the
frame-time history) need no window; :mod:`.app` opens one through moderngl-window (pyglet backend by default) and is
imported only when :func:`run_viewer` is called, so ``import realtime.viewer`` works without a display.
"""

from __future__ import annotations

from realtime.viewer.fly import FlyCamera, sun_angles, sun_direction

__all__ = ["FlyCamera", "sun_angles", "sun_direction", "ViewerOptions", "run_viewer"]


def __getattr__(name):
    if name in ("ViewerOptions", "run_viewer", "Viewer"):
        from realtime.viewer import app

        return getattr(app, name)
    raise AttributeError(f"module 'realtime.viewer' has no attribute {name!r}")
