"""Ways to run the once-per-frame transform-feedback pass, timed against each other (issue: the
feedback pass cost 3.1 ms of GPU time in the pipeline on an H100, 0.5 ms alone).

Each variant animates one tree's branch and/or leaf vertices with ``animate.glsl`` (the renderer's
shader, :mod:`realtime.animation.feedback`) and then, as the shadow, depth and colour passes would,
*reads* the captured buffer in a trivial points draw, so that a variant which writes a buffer the GPU
is still reading from the frame before pays for it:

* ``interleaved``: branches then leaves, one 10-float buffer each (position, normal, tangent): the
  renderer's way;
* ``branches``, ``leaves``: one of the two alone;
* ``ping-pong``: as ``interleaved`` with two buffers per mesh, alternating per frame;
* ``separate``: three buffers per mesh (``varyings_capture_mode="separate"``);
* ``leaves-no-tangent``: leaves captured as 6 floats (position, normal; the Lambert leaf shader reads
  no tangent);
* ``uniforms-only``: the per-frame uniform and texture binding with no draw: the CPU share.

Per variant: GPU timer-query median of the feedback (``gpu_ms``; around the feedback draws only), the
calling thread's CPU time of a frame (``cpu_ms``) and the wall time per frame with frames in flight
and one finish per batch (``throughput_ms``; includes the consumer draws). The numbers only mean
something on the GPU that ran them; on llvmpipe the timer queries miss its rasteriser threads.

References
----------
Kusternig, A. (2009). Real-Time Rendering of Dynamic Vegetation. Diploma thesis, TU Wien, sections 6.3
    and 6.4.1 (stream-out once per frame, reused by every pass).
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from realtime.animation.feedback import ANIMATE_GLSL
from realtime.glsl import load_glsl

__all__ = ["VARIANTS", "time_feedback_variants"]

VARIANTS = ("interleaved", "branches", "leaves", "ping-pong", "separate", "leaves-no-tangent", "uniforms-only")
_FEEDBACK_VERT = ANIMATE_GLSL.parent / "feedback.vert.glsl"
_CONSUME = ANIMATE_GLSL.parent / "feedback_consume"


class _Mesh:
    def __init__(self, ctx, anim, mesh, is_leaf: bool):
        self.n = mesh.vertex_count
        self.is_leaf = is_leaf
        self.vbo = ctx.buffer(np.hstack([mesh.positions, mesh.normals, mesh.uvs]).astype(np.float32).tobytes())
        self.attrs = ctx.buffer(anim.attributes(mesh, is_leaf).tobytes())

    def inputs(self):
        return [(self.vbo, "3f 3f 2f", "in_position", "in_normal", "in_uv"),
                (self.attrs, "4f 1f 4f", "in_tangent", "in_branch", "in_weights")]

    def release(self):
        self.vbo.release()
        self.attrs.release()


def time_feedback_variants(asset, params, *, frames: int = 60, warmup: int = 10, flush_every: int = 8,
                           variants=VARIANTS, ctx=None) -> dict[str, dict[str, float]]:
    """``{variant: {"gpu_ms", "cpu_ms", "throughput_ms", "vertices"}}`` for ``asset`` (a
    :class:`scenes.assets.TreeAsset`) animated with ``params`` (module docstring)."""
    import moderngl

    from realtime.animation.runtime import TreeAnimation
    from realtime.context import get_context

    ctx = ctx or get_context()
    anim = TreeAnimation(ctx, asset, params)
    res: list = []
    meshes = [_Mesh(ctx, anim, m, leaf) for m, leaf in ((asset.branches, False), (asset.leaves, True))
              if m.vertex_count]
    src = load_glsl(_FEEDBACK_VERT)
    programs = {
        "interleaved": ctx.program(vertex_shader=src, varyings=["out_position", "out_normal", "out_tangent"]),
        "separate": ctx.program(vertex_shader=src, varyings=["out_position", "out_normal", "out_tangent"],
                                varyings_capture_mode="separate"),
        "no-tangent": ctx.program(vertex_shader=src, varyings=["out_position", "out_normal"]),
    }
    res += list(programs.values())
    consume = ctx.program(vertex_shader=load_glsl(f"{_CONSUME}.vert.glsl"), fragment_shader=load_glsl(f"{_CONSUME}.frag.glsl"))
    res.append(consume)
    target = ctx.simple_framebuffer((64, 64))
    res.append(target)
    query = ctx.query(time=True)
    out: dict[str, dict[str, float]] = {}
    try:
        for variant in variants:
            plan = []   # (mesh, program, [output buffers per frame parity], consumer vaos per parity)
            for m in meshes:
                if variant == "branches" and m.is_leaf or variant in ("leaves", "leaves-no-tangent") and not m.is_leaf:
                    continue
                if variant == "separate":
                    prog = programs["separate"]
                    bufs = [[ctx.buffer(reserve=m.n * k * 4) for k in (3, 3, 4)]]
                    stride = "3f"
                elif variant == "leaves-no-tangent":
                    prog = programs["no-tangent"]
                    bufs = [[ctx.buffer(reserve=m.n * 6 * 4)]]
                    stride = "3f 12x"
                else:
                    prog = programs["interleaved"]
                    copies = 2 if variant == "ping-pong" else 1
                    bufs = [[ctx.buffer(reserve=m.n * 10 * 4)] for _ in range(copies)]
                    stride = "3f 28x"
                vao = ctx.vertex_array(prog, m.inputs(), skip_errors=True)
                consumers = [ctx.vertex_array(consume, [(b[0], stride, "in_position")]) for b in bufs]
                res += [vao, *consumers, *(b for group in bufs for b in group)]
                plan.append((m, prog, vao, bufs, consumers))
            state = {"frame": 0, "t": 0.0}

            def frame(timed: bool = False) -> None:
                parity = state["frame"] % 2
                state["frame"] += 1
                state["t"] += 1.0 / 60.0
                for m, prog, vao, bufs, consumers in plan:
                    anim.bind(prog, leaves=m.is_leaf, time=state["t"])
                    if variant == "uniforms-only":
                        continue
                    k = parity % len(bufs)
                    target.use()
                    if timed:
                        with query:
                            vao.transform(bufs[k] if variant == "separate" else bufs[k][0], mode=moderngl.POINTS,
                                          vertices=m.n)
                    else:
                        vao.transform(bufs[k] if variant == "separate" else bufs[k][0], mode=moderngl.POINTS,
                                      vertices=m.n)
                    consumers[k].render(moderngl.POINTS, vertices=m.n)

            if variant == "uniforms-only":
                plan = [(m, programs["interleaved"], None, [[None]], [None]) for m in meshes]
            for _ in range(warmup):
                frame()
            ctx.finish()
            cpu, batches = [], []
            nb = max(1, frames // max(1, flush_every))
            for _ in range(nb):
                t0 = time.perf_counter()
                for _ in range(flush_every):
                    c0 = time.thread_time()
                    frame()
                    cpu.append(time.thread_time() - c0)
                ctx.finish()
                batches.append((time.perf_counter() - t0) / flush_every)
            gpu = []
            if variant != "uniforms-only" and len(plan) == 1:
                for _ in range(max(3, frames // 4)):
                    frame(timed=True)
                    ctx.finish()
                    gpu.append(query.elapsed / 1e6)
            elif variant != "uniforms-only":   # several meshes: time them one query each, summed
                for _ in range(max(3, frames // 4)):
                    total = 0.0
                    for m, prog, vao, bufs, consumers in plan:
                        anim.bind(prog, leaves=m.is_leaf, time=state["t"])
                        target.use()
                        with query:
                            vao.transform(bufs[0] if variant == "separate" else bufs[0][0], mode=moderngl.POINTS,
                                          vertices=m.n)
                        ctx.finish()
                        total += query.elapsed / 1e6
                    gpu.append(total)
            out[variant] = {"gpu_ms": statistics.median(gpu) if gpu else 0.0, "cpu_ms": 1e3 * statistics.median(cpu),
                            "throughput_ms": 1e3 * statistics.median(batches),
                            "vertices": int(sum(p[0].n for p in plan))}
    finally:
        for r in reversed(res):
            r.release()
        for m in meshes:
            m.release()
        anim.release()
    return out

