"""Offline bakes for the real-time renderer (thesis chapter 6.2: the preprocessing tool chain).

* :mod:`realtime.bake.ao`: per-vertex, RGB, multi-bounce ambient occlusion that lets light through
  leaves (thesis sections 3.4.1 and 6.2.3), ray cast with Mitsuba 3 / Dr.Jit.

The bakes need a vectorised Mitsuba variant already set (``scenes.mitsuba_variant.activate_variant()``, which the
CLI calls); this package never imports :mod:`reference` itself (layout rule: realtime depends only on
:mod:`scenes` and third-party libraries).
"""

from realtime.bake.ao import AOBake, BARK_ALBEDO, bake_ao, bake_ao_detail

__all__ = ["AOBake", "BARK_ALBEDO", "bake_ao", "bake_ao_detail"]
