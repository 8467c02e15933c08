// Sun visibility from the shadow map (thesis sections 3.3.2 and 6.3.1).
//
// The shadow pass renders the scene from the sun with an orthographic projection fitted to the
// scene, so the stored depth is linear in the distance along the sun direction. Filters:
//   1 = one hardware PCF lookup (2x2 bilinear-weighted depth comparisons),
//   2 = 12-tap Poisson-disk PCF (each tap a hardware PCF lookup), the default,
//   3 = variance shadow map (Donnelly & Lauritzen 2006): Chebyshev's upper bound on the moments
//       (depth, depth^2), blurred by a 5x5 separable Gaussian in the shadow pass.
// Bias, in [0, 1] depth units: constant + slope * tan(theta), theta the angle between normal and sun.
//
// Cascades (realtime/shadow.py; thesis section 3.3.2, Zhang et al. 2006, Dimitrov 2007): with
// u_cascade_count > 1 the map is an atlas of tiles, one per slice of the view frustum; the slice is
// chosen by the view depth of the point, each tile has its own projection and bias (its own texels),
// taps stay inside the tile, and the last part of each slice cross-fades into the next cascade. With
// u_cascade_count <= 1 the lookup is the single map's (u_light_view_proj and the bias above).
uniform sampler2DShadow u_shadow_map;
uniform sampler2D u_shadow_moments;
uniform mat4 u_light_view_proj;
uniform int u_shadow_filter;           // 0 = off
uniform float u_shadow_bias_constant;
uniform float u_shadow_bias_slope;
uniform float u_shadow_radius;         // Poisson disk radius, shadow-map texels
uniform int u_cascade_count;           // 0 or 1: the single map
uniform mat4 u_cascade_view_proj[4];   // world -> the atlas's clip space (xy: its tile; z: the cascade's depth)
uniform vec4 u_cascade_tile[4];        // the tile in atlas uv, half a texel inside: x0, y0, x1, y1
uniform vec4 u_cascade_params[4];      // bias constant, bias slope (depth units), slice's far view depth,
                                       // view depth where the cross-fade into the next cascade starts (m)
uniform vec4 u_cascade_depth_plane;    // view depth (m) = dot(xyz, world) + w

// 12 taps of a Poisson disk in the unit disk (the 12-tap kernel of Isidoro, ATI 2006)
const vec2 POISSON12[12] = vec2[](
    vec2(-0.326212, -0.405810), vec2(-0.840144, -0.073580), vec2(-0.695914,  0.457137),
    vec2(-0.203345,  0.620716), vec2( 0.962340, -0.194983), vec2( 0.473434, -0.480026),
    vec2( 0.519456,  0.767022), vec2( 0.185461, -0.893124), vec2( 0.507431,  0.064425),
    vec2( 0.896420,  0.412458), vec2(-0.321940, -0.932615), vec2(-0.791559, -0.597710));

// Visibility from one map: light_view_proj maps world to its clip space, bias = (constant, slope) in
// depth units; a point outside `inside` (uv) or the depth range is lit; taps are clamped to `taps`.
float shadow_map_visibility(mat4 light_view_proj, vec2 bias, vec4 inside, vec4 taps, vec3 world, float tan_theta)
{
    vec4 clip = light_view_proj * vec4(world, 1.0);
    vec3 uvz = clip.xyz / clip.w * 0.5 + 0.5;
    if (any(lessThan(uvz, vec3(inside.xy, 0.0))) || any(greaterThan(uvz, vec3(inside.zw, 1.0))))
        return 1.0;                                   // outside the fitted volume: nothing occludes
    float z = uvz.z - (bias.x + bias.y * tan_theta);
    if (u_shadow_filter == 1)
        return texture(u_shadow_map, vec3(clamp(uvz.xy, taps.xy, taps.zw), z));
    if (u_shadow_filter == 2) {
        vec2 texel = 1.0 / vec2(textureSize(u_shadow_map, 0));
        float lit = 0.0;
        for (int i = 0; i < 12; ++i)
            lit += texture(u_shadow_map, vec3(clamp(uvz.xy + POISSON12[i] * u_shadow_radius * texel, taps.xy,
                                                    taps.zw), z));
        return lit / 12.0;
    }
    vec2 m = texture(u_shadow_moments, clamp(uvz.xy, taps.xy, taps.zw)).rg;    // VSM
    if (z <= m.x)
        return 1.0;
    float variance = max(m.y - m.x * m.x, 1e-7);
    float d = z - m.x;
    return variance / (variance + d * d);
}

float sun_visibility(vec3 world, vec3 n, vec3 l)
{
    if (u_shadow_filter == 0)
        return 1.0;
    float c = clamp(abs(dot(n, l)), 0.05, 1.0);       // two-sided leaves: either side faces the sun
    float tan_theta = min(sqrt(1.0 - c * c) / c, 3.0);   // clamped: grazing receivers keep their shadows
    if (u_cascade_count <= 1)
        return shadow_map_visibility(u_light_view_proj, vec2(u_shadow_bias_constant, u_shadow_bias_slope),
                                     vec4(0.0, 0.0, 1.0, 1.0), vec4(-1e30, -1e30, 1e30, 1e30), world, tan_theta);
    float depth = dot(u_cascade_depth_plane.xyz, world) + u_cascade_depth_plane.w;
    int k = 0;
    for (int i = 0; i < u_cascade_count - 1; ++i)
        if (depth > u_cascade_params[i].z)
            k = i + 1;
    vec4 p = u_cascade_params[k];
    float v = shadow_map_visibility(u_cascade_view_proj[k], p.xy, u_cascade_tile[k], u_cascade_tile[k], world,
                                    tan_theta);
    if (k + 1 < u_cascade_count && depth > p.w) {   // the cross-fade into the next cascade
        vec4 q = u_cascade_params[k + 1];
        float next = shadow_map_visibility(u_cascade_view_proj[k + 1], q.xy, u_cascade_tile[k + 1],
                                           u_cascade_tile[k + 1], world, tan_theta);
        v = mix(v, next, clamp((depth - p.w) / max(p.z - p.w, 1e-6), 0.0, 1.0));
    }
    return v;
}
