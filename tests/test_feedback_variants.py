"""The transform-feedback variants (realtime.animation.feedback_variants) run end to end on a small tree;
what they time is for the GPU machine, so only the structure and the vertex counts are checked."""

from realtime.animation import AnimationParams
from realtime.animation.feedback_variants import VARIANTS, time_feedback_variants
from scenes.assets import load_tree


def test_every_variant_runs_and_counts_its_vertices():
    asset = load_tree("tree-dense-ci")
    nb, nl = asset.branches.vertex_count, asset.leaves.vertex_count
    out = time_feedback_variants(asset, AnimationParams(wind=(0.05, 0.0, 0.02)), frames=2, warmup=1, flush_every=2)
    assert tuple(out) == VARIANTS
    expect = {"interleaved": nb + nl, "branches": nb, "leaves": nl, "ping-pong": nb + nl, "separate": nb + nl,
              "leaves-no-tangent": nl, "uniforms-only": nb + nl}
    for name, row in out.items():
        assert row["vertices"] == expect[name]
        assert row["throughput_ms"] > 0 and row["cpu_ms"] >= 0
        assert (row["gpu_ms"] == 0.0) == (name == "uniforms-only")
