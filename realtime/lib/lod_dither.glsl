// Dithered cross-fade between two levels of detail (realtime/lod/select.py): each instance carries
// v_lod_dither in [-1, 1]. 0 draws every fragment; +t (the finer level fading out) keeps the fragments
// whose screen-space noise is >= t; -t (the coarser level fading in) keeps those with noise < t. The
// two masks of one instance are complementary at every pixel, so their coverages sum to exactly 1.
// Noise: Jimenez 2014, "Next Generation Post Processing in Call of Duty: Advanced Warfare"
// (interleaved gradient noise).

float lod_noise(vec2 frag_xy)
{
    return fract(52.9829189 * fract(dot(frag_xy, vec2(0.06711056, 0.00583715))));
}

bool lod_dithered_out(float dither, vec2 frag_xy)
{
    if (dither == 0.0)
        return false;
    float n = lod_noise(floor(frag_xy));
    return dither > 0.0 ? n < dither : n >= -dither;
}

// Contrast correction of a simplified level (Cook, Halstead, Planck & Ryu 2007, section 3.3;
// realtime/lod/simplify.py): a leaf colour c is pulled towards the leaves' mean m by the level's
// factor, c' = m + contrast (c - m); u_lod_flatten = 1 - contrast (0: the full tree, unchanged).
uniform float u_lod_flatten;

vec3 lod_contrast(vec3 c, vec3 mean)
{
    return mix(c, mean, u_lod_flatten);
}
