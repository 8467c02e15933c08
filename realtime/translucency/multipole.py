"""The thin-slab multipole of Donner & Jensen (2005), as the translucency bake uses it.

The formulas live in :mod:`scenes.multipole`: the leaf materials (:mod:`scenes.leaf_material`) fit
their diffusion coefficients with them, and ``scenes`` may not import ``realtime``. This module is the
real-time side's name for the same functions (one home per formula).
"""

from scenes.multipole import *  # noqa: F401,F403
from scenes.multipole import __all__  # noqa: F401
