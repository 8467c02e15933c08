"""The demo pipeline of thesis section 6.3 (:mod:`realtime.pipeline.pipeline`), its pass shaders beside it."""

from realtime.pipeline.pipeline import PASSES, SUN_ANGULAR_RADIUS_DEG, Frame, Pipeline, PipelineSettings

__all__ = ["PipelineSettings", "Pipeline", "Frame", "PASSES", "SUN_ANGULAR_RADIUS_DEG"]
