// The Lambertian leaf shader (RenderOptions.leaf_shader = "lambert"): alpha test, then Lambert front +
// Lambertian translucency back (Kusternig 2009, section 3.3).
// Output: linear HDR radiance (W m^-2 sr^-1) and alpha = 1 where a leaf covers the pixel.
#include "leaf_fragment.glsl"
#include "leaf_lambert.glsl"
#include "shadow.glsl"

void main()
{
    vec4 albedo = leaf_albedo_alpha_tested();
    albedo.rgb = lod_contrast(albedo.rgb, u_leaf_mean_albedo);
    LEAF_UNSHADED_RETURN(albedo)
    vec3 n, to_eye;
    bool front = leaf_view(n, to_eye);
    vec3 n_view = front ? n : -n;   // two-sided: shade the side the viewer sees
    vec3 T = u_translucency_enabled != 0 ? u_translucency_scale * lod_contrast(texture(u_translucency, v_uv).rgb,
                                                                               u_leaf_mean_translucency) : vec3(0.0);
    vec3 E_sun = u_sun_irradiance * sun_visibility(v_world, n, u_sun_dir);
    // sky light through the canopy: the AO of each side scales that side's sky irradiance (Fig. 3.1)
    vec3 E_view, E_back;
    leaf_sky_irradiance(n_view, front, v_ao_front, v_ao_back, u_sun_irradiance, E_view, E_back);
    frag_color = vec4(leaf_lambert_radiance(albedo.rgb, T, n_view, u_sun_dir, E_sun, E_view, E_back), 1.0);
}
