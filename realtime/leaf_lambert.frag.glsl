// The Lambertian leaf shader (RenderOptions.leaf_shader = "lambert"): alpha test, then Lambert front +
// Lambertian translucency back (Kusternig 2009, section 3.3).
// Output: linear HDR radiance (W m^-2 sr^-1) and alpha = 1 where a leaf covers the pixel.
#include "leaf_lambert.glsl"
#include "shadow.glsl"

uniform sampler2D u_albedo;        // RGB diffuse reflectance, A = leaf mask
uniform sampler2D u_translucency;  // RGB diffuse transmittance
uniform vec3 u_camera_pos;
uniform vec3 u_sun_dir;            // towards the sun, unit
uniform vec3 u_sun_irradiance;
uniform float u_alpha_cutoff;
uniform int u_translucency_enabled;
uniform vec3 u_translucency_scale = vec3(1.0);  // ShadingParams: scale times tint

in vec3 v_world;
in vec3 v_normal;
in vec2 v_uv;
in vec3 v_ao_front;
in vec3 v_ao_back;

out vec4 frag_color;

void main()
{
    vec4 albedo = texture(u_albedo, v_uv);
    if (albedo.a < u_alpha_cutoff)
        discard;
#ifdef UNSHADED
    // benchmark baseline (thesis Table 6.1 "unshaded"): textured, lit by the sky term alone
    frag_color = vec4(albedo.rgb * u_sky_radiance, 1.0);
    return;
#endif
    vec3 n = normalize(v_normal);
    vec3 to_eye = normalize(u_camera_pos - v_world);
    bool front = dot(n, to_eye) >= 0.0;
    vec3 n_view = front ? n : -n;   // two-sided: shade the side the viewer sees
    vec3 T = u_translucency_enabled != 0 ? u_translucency_scale * texture(u_translucency, v_uv).rgb : vec3(0.0);
    vec3 E_sun = u_sun_irradiance * sun_visibility(v_world, n, u_sun_dir);
    // sky light through the canopy: the AO of each side scales that side's sky irradiance (Fig. 3.1)
    vec3 E_view, E_back;
    leaf_sky_irradiance(n_view, front, v_ao_front, v_ao_back, u_sun_irradiance, E_view, E_back);
    frag_color = vec4(leaf_lambert_radiance(albedo.rgb, T, n_view, u_sun_dir, E_sun, E_view, E_back), 1.0);
}
