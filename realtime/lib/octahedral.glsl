// The octahedral map of unit directions (+Y up) to [0, 1]^2 (Praun & Hoppe 2003) and the image-plane
// basis of a view along a direction: the impostors' frame layout. realtime/lod/impostor.py's
// octahedral_encode, octahedral_decode and frame_basis are the same in NumPy.

vec2 oct_sign_not_zero(vec2 v)
{
    return vec2(v.x >= 0.0 ? 1.0 : -1.0, v.y >= 0.0 ? 1.0 : -1.0);
}

vec2 oct_encode(vec3 d)
{
    d /= abs(d.x) + abs(d.y) + abs(d.z);
    vec2 p = d.xz;
    if (d.y < 0.0)
        p = (1.0 - abs(p.yx)) * oct_sign_not_zero(p);
    return 0.5 * p + 0.5;
}

vec3 oct_decode(vec2 uv)
{
    vec2 p = 2.0 * uv - 1.0;
    float y = 1.0 - abs(p.x) - abs(p.y);
    if (y < 0.0)
        p = (1.0 - abs(p.yx)) * oct_sign_not_zero(p);
    return normalize(vec3(p.x, y, p.y));
}

// right = up0 x d, up = d x right; up0 = +Y, or +Z within 0.1 degrees of the poles
void frame_basis(vec3 d, out vec3 right, out vec3 up)
{
    vec3 up0 = abs(d.y) > 0.9999985 ? vec3(0.0, 0.0, 1.0) : vec3(0.0, 1.0, 0.0);
    right = normalize(cross(up0, d));
    up = cross(d, right);
}
