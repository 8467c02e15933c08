// Parallax mapping with offset limiting (Kusternig 2009, section 3.3.1, "Parallax Mapping", after
// Kaneko et al. 2001; the offset-limited variant of T. Welsh, "Parallax Mapping with Offset Limiting:
// A Per-Pixel Approximation of Uneven Surfaces", Infiscape 2004). The thesis does not say which variant
// it used; offset limiting is the common one, and the one realtime/bark_shading.py mirrors.
//
// The height map h in [0, 1] (1 = ridge tops, scenes/bark.py) spans `scale` texture-coordinate units
// of depth; the mesh surface sits at mid-relief (Welsh's bias = -scale / 2). With v_ts the unit vector
// towards the eye in tangent space (x along T = +u, y along B = +v, z along the normal), the lookup
// moves to
//     uv' = uv + (h(uv) - 1/2) * scale * v_ts.xy
// (Welsh's Eq.: T_n = T_0 + h_sb V_xy, where Kaneko's plain parallax divides by V_z; dropping the
// division limits the offset to at most scale/2 at grazing angles, so the lookup never swims far).
// A raised texel (h > 1/2) shifts towards the viewer, a furrow away from it.

vec2 parallax_offset_limited(vec2 uv, float h, vec3 v_ts, float scale)
{
    return uv + (h - 0.5) * scale * v_ts.xy;
}
