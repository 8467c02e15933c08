"""The animation inside the renderer: per tree, the animation data (cached) and motion textures on the
GPU, and the animated vertices of a frame.

Two ways to use ``animate.glsl`` (thesis section 6.4.1 proposes the first but did not build it):

* ``"feedback"`` (default): once per frame a transform-feedback pass animates every vertex into a
  buffer, which the shadow, depth and colour passes all read as their positions and normals;
* ``"per-pass"``: every pass's vertex shader runs ``animate_vertex`` itself (``forward.vert.glsl``
  with ``ANIMATE`` defined): three times the vertex work, kept to measure the gain.

Instances of one tree share its animation (one feedback pass per tree, not per placement).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from realtime.animation.feedback import TEXTURE_UNITS, FeedbackAnimator, upload_textures
from realtime.animation.hierarchy import AnimationData, animation_data_key, compute_animation_data
from realtime.animation.motion import MotionTextures, motion_textures
from realtime.animation.transform import AnimationParams
from scenes.cache import cache_entry_path, can_store, warn_not_stored

__all__ = ["TreeAnimation", "cached_animation_data", "ANIMATION_MODES"]

ANIMATION_MODES = ("feedback", "per-pass")


def cached_animation_data(branches, leaves, *, seed: int = 0) -> AnimationData:
    """:func:`compute_animation_data` through the asset cache (thesis 6.2.6: generated once, stored)."""
    key = animation_data_key(branches, leaves, seed=seed)
    path = cache_entry_path("animation", f"{key[:24]}.npz")
    if path.is_file():
        try:
            return AnimationData.load(path)
        except Exception:  # corrupt or partial: rebuild below
            pass
    data = compute_animation_data(branches, leaves, seed=seed)
    if can_store(path):
        data.save(path)
    else:
        warn_not_stored(path)
    return data


class TreeAnimation:
    """One tree's animation on the GPU."""

    def __init__(self, ctx, asset, params: AnimationParams | None, *, seed: int = 0):
        self.ctx = ctx
        self.data = cached_animation_data(asset.branches, asset.leaves if asset.leaves.triangle_count else None,
                                          seed=seed)
        self.motion: MotionTextures = motion_textures(self.data.level_length, seed=seed + 1)
        self.base = AnimationParams.for_tree(self.data, self.motion)
        self.params = self.base
        self.set_params(params)
        self.textures = upload_textures(ctx, self.data, self.motion)
        self._feedback: FeedbackAnimator | None = None
        self._writers: dict = {}   # program glo -> realtime.uniforms.UniformWriter
        #: the static uniforms (AnimationParams.static_uniforms) of the parameter set they were computed
        #: for, and per program the dictionary last written into it (bind)
        self._static: tuple[AnimationParams | None, dict] = (None, {})
        self._static_written: dict = {}

    def set_params(self, params: AnimationParams | None) -> None:
        """Use ``params`` (wind, amplitudes, ...); per-level frequencies and the leaf size left at the
        class defaults take this tree's own (Coder's resonance per level, the mean leaf size)."""
        if params is None:
            self.params = self.base
            return
        defaults = AnimationParams()
        self.params = replace(
            params,
            frequency=self.base.frequency if tuple(params.frequency) == tuple(defaults.frequency) else params.frequency,
            leaf_size=self.base.leaf_size if tuple(params.leaf_size) == tuple(defaults.leaf_size) else params.leaf_size)

    def attributes(self, mesh, is_leaf: bool) -> np.ndarray:
        """Per-vertex (tangent 4, branch 1, weights 4) float32 the animation reads."""
        n = mesh.vertex_count
        branch = self.data.leaf_vertex_branch if is_leaf else self.data.vertex_branch
        weights = self.data.leaf_vertex_weights if is_leaf else self.data.vertex_weights
        tangents = mesh.tangents if mesh.tangents is not None else np.zeros((n, 4), np.float32)
        return np.hstack([tangents, branch.astype(np.float32)[:, None], weights]).astype(np.float32)

    def bind(self, program, *, leaves: bool, time: float) -> None:
        """Uniforms and samplers of ``animate.glsl`` on ``program`` for a frame at ``time`` (s); only
        the uniforms that changed since the last bind are written.

        The uniforms other than the time are derived once per parameter set (:attr:`params` is replaced,
        never edited in place: :meth:`set_params`) and written into a program only when that set is new
        to it, so a frame's binds (one per animated mesh and pass) cost two uniform checks each."""
        from realtime.uniforms import UniformWriter

        writer = self._writers.get(program.glo)
        if writer is None:
            writer = self._writers[program.glo] = UniformWriter(program)
        of, static = self._static
        if of is not self.params:
            static = self.params.static_uniforms(self.motion)
            self._static = (self.params, static)
        if self._static_written.get(program.glo) is not static:
            writer.update(static)
            writer.update(TEXTURE_UNITS)
            self._static_written[program.glo] = static
        writer.set("u_time", float(time))
        writer.set("u_leaf_pass", int(leaves))
        for name, unit in TEXTURE_UNITS.items():
            self.textures[name].use(location=unit)

    def feedback(self) -> FeedbackAnimator:
        if self._feedback is None:
            self._feedback = FeedbackAnimator(self.data, self.motion, ctx=self.ctx)
        return self._feedback

    def release(self) -> None:
        if self._feedback is not None:
            self._feedback.release()
        for t in self.textures.values():
            t.release()
