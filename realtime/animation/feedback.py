"""Run ``animate.glsl`` on the GPU with transform feedback and read the animated vertices back.

The same vertex shader code every pass includes (``animate.glsl``) runs in a points-only pass whose
outputs are captured (moderngl ``VertexArray.transform``): the GPU side of the GPU-vs-NumPy tests, and
the "animate once per frame, reuse in every pass" stream-out that thesis section 6.3 proposes.

    runner = FeedbackAnimator(data, motion)
    positions, normals, tangents = runner.run(tree.branches, params)
    positions, normals, tangents = runner.run(tree.leaves, params, leaves=True)

References
----------
Kusternig, A. (2009). Real-Time Rendering of Dynamic Vegetation. Diploma thesis, TU Wien, sections 5.5
    and 6.3.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from realtime.animation.hierarchy import AnimationData
from realtime.animation.motion import MotionTextures
from realtime.animation.transform import AnimationParams
from realtime.context import get_context
from realtime.glsl import load_glsl
from scenes.errors import CanopyError

__all__ = ["FeedbackAnimator", "upload_textures", "set_uniforms", "ANIMATE_GLSL", "TEXTURE_UNITS"]

_HERE = Path(__file__).parent
#: the one animation source every pass includes
ANIMATE_GLSL = _HERE / "animate.glsl"
#: texture units the animation samplers are bound to
TEXTURE_UNITS = {"u_branch_data": 5, "u_motion": 6, "u_leaf_noise": 7}


def upload_textures(ctx, data: AnimationData, motion: MotionTextures) -> dict:
    """GPU textures for the animation samplers (name -> moderngl texture), float32, no filtering."""
    import moderngl

    tex = np.ascontiguousarray(data.texture, dtype=np.float32)
    branch = ctx.texture((tex.shape[1], tex.shape[0]), 4, tex.tobytes(), dtype="f4")
    mt = np.ascontiguousarray(motion.textures, dtype=np.float32)
    layers, size = mt.shape[0], mt.shape[1]
    motion_tex = ctx.texture_array((size, size, layers), 2, mt.tobytes(), dtype="f4")
    leaf = motion.leaf if motion.leaf is not None else np.zeros((1, 1, 1, 4), np.float32)
    leaf = np.ascontiguousarray(leaf, dtype=np.float32)
    leaf_tex = ctx.texture3d((leaf.shape[2], leaf.shape[1], leaf.shape[0]), 4, leaf.tobytes(), dtype="f4")
    out = {"u_branch_data": branch, "u_motion": motion_tex, "u_leaf_noise": leaf_tex}
    for t in out.values():
        t.filter = (moderngl.NEAREST, moderngl.NEAREST)
    return out


def set_uniforms(program, params: AnimationParams, motion: MotionTextures) -> None:
    """Write the animation uniforms (and sampler units) into ``program``; missing ones are skipped
    (the GLSL compiler drops unused uniforms)."""
    for name, value in params.uniforms(motion).items():
        if name in program:
            program[name].value = value
    for name, unit in TEXTURE_UNITS.items():
        if name in program:
            program[name].value = unit


class FeedbackAnimator:
    """Transform-feedback runner for one tree's animation data and motion textures."""

    def __init__(self, data: AnimationData, motion: MotionTextures, *, ctx=None) -> None:
        import moderngl

        self.ctx = ctx or get_context()
        self.data = data
        self.motion = motion
        source = load_glsl(_HERE / "feedback.vert.glsl")
        try:
            self.program = self.ctx.program(vertex_shader=source,
                                            varyings=["out_position", "out_normal", "out_tangent"])
        except moderngl.Error as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else "compile error"
            raise CanopyError(f"{ANIMATE_GLSL}: the animation shader does not compile ({first})") from exc
        self.textures = upload_textures(self.ctx, data, motion)
        # a surfaceless EGL context has no default framebuffer, and a draw call without a complete one
        # fails (GL_INVALID_FRAMEBUFFER_OPERATION) even with rasterisation discarded
        self._fbo = self.ctx.simple_framebuffer((1, 1))

    def _buffers(self, mesh, leaves: bool):
        n = mesh.vertex_count
        branch = self.data.leaf_vertex_branch if leaves else self.data.vertex_branch
        weights = self.data.leaf_vertex_weights if leaves else self.data.vertex_weights
        if branch.shape[0] != n:
            raise CanopyError(f"mesh '{mesh.name}': {n} vertices but the animation data has {branch.shape[0]}; "
                              f"recompute it for this mesh")
        tangents = mesh.tangents if mesh.tangents is not None else np.zeros((n, 4), np.float32)
        attrs = np.concatenate([mesh.positions, mesh.normals, tangents, mesh.uvs,
                                branch.astype(np.float32)[:, None], weights], axis=1).astype(np.float32)
        vbo = self.ctx.buffer(np.ascontiguousarray(attrs).tobytes())
        out = self.ctx.buffer(reserve=n * 10 * 4)
        vao = self.ctx.vertex_array(self.program, [(vbo, "3f 3f 4f 2f 1f 4f", "in_position", "in_normal",
                                                    "in_tangent", "in_uv", "in_branch", "in_weights")])
        return vbo, out, vao

    def use_target(self) -> None:
        """Bind the 1 x 1 framebuffer a transform-feedback draw needs (see the constructor)."""
        self._fbo.use()

    def _prepare(self, params: AnimationParams, leaves: bool) -> None:
        set_uniforms(self.program, params, self.motion)
        if "u_leaf_pass" in self.program:
            self.program["u_leaf_pass"].value = int(leaves)
        for name, unit in TEXTURE_UNITS.items():
            self.textures[name].use(location=unit)
        self._fbo.use()

    def run(self, mesh, params: AnimationParams, *, leaves: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Animated (positions (n, 3), normals (n, 3), tangents (n, 4)) float32 of ``mesh`` (the branch
        mesh, or the leaf mesh with ``leaves=True``) at ``params``."""
        import moderngl

        n = mesh.vertex_count
        vbo, out, vao = self._buffers(mesh, leaves)
        try:
            self._prepare(params, leaves)
            vao.transform(out, mode=moderngl.POINTS, vertices=n)
            res = np.frombuffer(out.read(), dtype=np.float32).reshape(n, 10)
        finally:
            vao.release()
            vbo.release()
            out.release()
        return res[:, 0:3].copy(), res[:, 3:6].copy(), res[:, 6:10].copy()

    def gpu_milliseconds(self, mesh, params: AnimationParams, *, leaves: bool = False, repeat: int = 20
                         ) -> tuple[float, float]:
        """Median (GPU timer-query ms, wall-clock ms up to ``ctx.finish()``) of one transform-feedback
        pass over ``mesh``. (llvmpipe's timer queries do not cover its rasteriser threads: trust the
        wall clock there.)"""
        import time

        import moderngl

        vbo, out, vao = self._buffers(mesh, leaves)
        gpu, wall = [], []
        try:
            self._prepare(params, leaves)
            vao.transform(out, mode=moderngl.POINTS, vertices=mesh.vertex_count)   # warm-up
            self.ctx.finish()
            query = self.ctx.query(time=True)
            for _ in range(repeat):
                start = time.perf_counter()
                with query:
                    vao.transform(out, mode=moderngl.POINTS, vertices=mesh.vertex_count)
                self.ctx.finish()
                wall.append(1e3 * (time.perf_counter() - start))
                gpu.append(query.elapsed / 1e6)
        finally:
            vao.release()
            vbo.release()
            out.release()
        return float(np.median(gpu)), float(np.median(wall))

    def release(self) -> None:
        for t in self.textures.values():
            t.release()
        self._fbo.release()
        self.program.release()
