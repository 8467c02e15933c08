// Tone mapping (thesis section 6.3.4): HDR + bloom + light shafts, scaled by key / adapted luminance,
// then the modified Reinhard operator L_d = L (1 + L / L_white^2) / (1 + L) (Reinhard et al. 2002,
// Eq. 4), saturation (C / L)^s * L_d, and a colour shift that tints the shadows (Fig. 6.6);
// sRGB-encoded output.
#include "luminance.glsl"

uniform sampler2D u_hdr;
uniform sampler2D u_bloom;
uniform sampler2D u_shafts;
uniform sampler2D u_adapted;
uniform float u_key;
uniform float u_white;
uniform float u_saturation;
uniform vec3 u_color_shift;     // added tint, weighted towards dark tones
uniform float u_bloom_strength;
uniform vec3 u_shaft_color;     // sun colour times strength (relative units)

in vec2 v_uv;
out vec4 frag_color;

vec3 srgb_encode(vec3 c)
{
    c = clamp(c, 0.0, 1.0);
    return mix(12.92 * c, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(vec3(0.0031308), c));
}

void main()
{
    float scale = u_key / max(texelFetch(u_adapted, ivec2(0), 0).r, 1e-6);
    vec3 c = texture(u_hdr, v_uv).rgb * scale + u_bloom_strength * texture(u_bloom, v_uv).rgb
           + u_shaft_color * texture(u_shafts, v_uv).r;
    float L = max(luminance(c), 1e-8);
    float Ld = L * (1.0 + L / (u_white * u_white)) / (1.0 + L);
    vec3 mapped = pow(max(c / L, vec3(0.0)), vec3(u_saturation)) * Ld;
    mapped += u_color_shift * (1.0 - clamp(Ld, 0.0, 1.0));
    frag_color = vec4(srgb_encode(mapped), 1.0);
}
