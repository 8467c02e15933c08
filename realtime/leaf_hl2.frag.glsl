// The thesis's leaf shader (Kusternig 2009, sections 3.3 and 3.5): alpha test; the viewed side's texture
// set; tangent-space normal mapping; Lambert reflection of sun and sky on both sides; Cook-Torrance
// specular on the front side only; HL2-map translucency for sunlight arriving at the other side (or,
// with u_translucency_model = 1, the Lambertian translucency T/pi E |cos| of the thesis's Fig. 3.10).
// The Cook-Torrance layer also reflects the sky: AO_front^k s_sky E(n.v) P(reflect(-v, n)) on the front
// (lib/sky_specular.glsl, the prefiltered environment of realtime/bake/sky_specular.py).
// Output: linear HDR radiance (W m^-2 sr^-1), alpha = 1. realtime/leaf_shading.py is the same, in NumPy.
#include "constants.glsl"
#include "cook_torrance.glsl"
#include "hl2.glsl"
#include "shadow.glsl"
#include "leaf_lambert.glsl"
#include "tangent_frame.glsl"
#include "leaf_fragment.glsl"
#include "sky_specular.glsl"

uniform sampler2D u_normal;             // front tangent-space normals (signed components)
uniform sampler2D u_back_albedo;
uniform sampler2D u_back_normal;        // z out of the back side, same u/v axes
uniform sampler2D u_back_translucency;
uniform sampler2DArray u_hl2_front_lit; // sun on the front: radiance leaving the back, per unit plane irradiance
uniform sampler2DArray u_hl2_back_lit;  // sun on the back: radiance leaving the front
uniform sampler2D u_hl2_tint_front;     // 510 nm mode: translucency / translucency_G of the exit side; rgb: 1
uniform sampler2D u_hl2_tint_back;
uniform int u_translucency_model;       // 0 = HL2 map, 1 = Lambertian
uniform float u_roughness;              // Beckmann m
uniform float u_ior;

uniform vec3 u_leaf_mean_back_albedo;   // the back's mean reflectance and transmittance (LOD contrast correction)
uniform vec3 u_leaf_mean_back_translucency;

in vec4 v_tangent;

void main()
{
    vec4 albedo = leaf_albedo_alpha_tested();
    LEAF_UNSHADED_RETURN(albedo)
    vec3 N, V;
    bool front = leaf_view(N, V);                // the same view-side test as the Lambert shader
    vec3 Ns = front ? N : -N;                    // geometric normal of the viewed side
    vec3 T, B;
    tangent_frame(N, v_tangent, T, B);

    vec3 R = lod_contrast(front ? albedo.rgb : texture(u_back_albedo, v_uv).rgb,
                          front ? u_leaf_mean_albedo : u_leaf_mean_back_albedo);
    vec3 Tr = u_translucency_enabled != 0 ? u_translucency_scale * lod_contrast(
        front ? texture(u_translucency, v_uv).rgb : texture(u_back_translucency, v_uv).rgb,
        front ? u_leaf_mean_translucency : u_leaf_mean_back_translucency) : vec3(0.0);
    vec3 nt = front ? texture(u_normal, v_uv).xyz : texture(u_back_normal, v_uv).xyz;
    vec3 n = normalize(nt.x * T + nt.y * B + nt.z * Ns);   // back map: z out of the back side

    vec3 l = u_sun_dir;
    vec3 E = u_sun_irradiance * sun_visibility(v_world, N, l);
    float c = dot(Ns, l);
    vec3 direct = vec3(0.0);
    if (c > 0.0) {                               // sun on the viewed side: reflection
        direct = lambert_reflected(R, dot(n, l), E);
        if (front)
            direct += E * cook_torrance_radiance(n, V, l, u_roughness, u_ior);
    } else if (u_translucency_enabled != 0) {    // sun on the other side: transmission
        if (u_translucency_model == 1) {
            direct = lambert_transmitted(Tr, c, E);
        } else {
            vec3 NL = -Ns;                       // tangent space of the lit side: (T, B, its normal)
            vec3 lts = vec3(dot(l, T), dot(l, B), dot(l, NL));
            vec3 coeff = front ? hl2_reconstruct(u_hl2_back_lit, v_uv, lts) * texture(u_hl2_tint_front, v_uv).rgb
                               : hl2_reconstruct(u_hl2_front_lit, v_uv, lts) * texture(u_hl2_tint_back, v_uv).rgb;
            direct = u_translucency_scale * E * max(lts.z, 0.0) * coeff;
        }
    }
    vec3 E_view, E_back;
    leaf_sky_irradiance(Ns, front, v_ao_front, v_ao_back, u_sun_irradiance, E_view, E_back);
    vec3 spec_sky = vec3(0.0);
    if (front)                                   // the sky in the front's Cook-Torrance layer, occluded by the AO
        spec_sky = pow(max(v_ao_front, vec3(1e-6)), vec3(u_ao_strength)) * u_sky_scale * sky_specular(n, V);
    frag_color = vec4(direct + leaf_sky_radiance(R, Tr, E_view, E_back) + spec_sky, 1.0);
}
