// First luminance level: log(delta + L) of the HDR frame (Reinhard et al. 2002, Eq. 1), averaged over
// the 4x4 footprint of four bilinear taps (thesis Fig. 6.4: each level shrinks the target by 4).
#include "luminance.glsl"

uniform sampler2D u_source;
uniform vec2 u_texel;   // source texel size

in vec2 v_uv;
out float frag_log_luminance;

void main()
{
    float s = 0.0;
    for (int i = 0; i < 4; ++i) {
        vec2 o = vec2((i & 1) == 0 ? -1.0 : 1.0, (i & 2) == 0 ? -1.0 : 1.0) * u_texel;
        s += log(1e-4 + luminance(texture(u_source, v_uv + o).rgb));
    }
    frag_log_luminance = s / 4.0;
}
