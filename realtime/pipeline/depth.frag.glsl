// Depth-first pass (thesis section 6.3.2): establishes the depth buffer for early-Z in the colour
// pass and writes linear scene depth, metres along the view direction, into a 16F target.
// Leaves are alpha tested as in the shadow pass.
uniform sampler2D u_albedo;
uniform int u_alpha_test;
uniform float u_alpha_cutoff;
// u_camera_pos, u_sun_dir, u_sun_irradiance: the per-frame block
#include "frame.glsl"
uniform vec3 u_camera_forward;

#include "lod_dither.glsl"

in vec3 v_world;
in vec3 v_normal;
in vec2 v_uv;
flat in float v_lod_dither;   // level-of-detail cross-fade (lib/lod_dither.glsl)

out float frag_depth;

void main()
{
    if (lod_dithered_out(v_lod_dither, gl_FragCoord.xy))
        discard;
    if (u_alpha_test != 0 && texture(u_albedo, v_uv).a < u_alpha_cutoff)
        discard;
    frag_depth = dot(v_world - u_camera_pos, u_camera_forward);
}
