"""Canopy comparison: the harness that holds the realtime renderer's images against Mitsuba 3 references.

It reads linear HDR renders (radiance in W m^-2 sr^-1, alpha = coverage) from both renderers and scores
them image by image with the metrics in :mod:`comparison.metrics` (relMSE, PSNR, SSIM, LDR/HDR-FLIP,
CIEDE2000, coverage mismatch and a Monte-Carlo-aware per-pixel test), turning the per-pixel error maps
into displayable images with :mod:`comparison.errormaps`. Suites are TOML files (:mod:`comparison.suite_file`);
golden images (:mod:`comparison.golden`) are checked by the pytest plugin (:mod:`comparison.pytest_plugin`)
and by ``canopy check`` (:mod:`comparison.check`).
"""
