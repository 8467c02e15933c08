// Bloom source (thesis section 6.3.4): the scene's colour where its luminance, relative to the
// adapted average, exceeds the cutoff; black elsewhere.
#include "luminance.glsl"

uniform sampler2D u_source;
uniform sampler2D u_adapted;
uniform float u_key;
uniform float u_cutoff;

in vec2 v_uv;
out vec4 frag_color;

void main()
{
    vec3 c = texture(u_source, v_uv).rgb * (u_key / max(texelFetch(u_adapted, ivec2(0), 0).r, 1e-6));
    float L = luminance(c);
    frag_color = vec4(L > u_cutoff ? c * (L - u_cutoff) / L : vec3(0.0), 1.0);
}
