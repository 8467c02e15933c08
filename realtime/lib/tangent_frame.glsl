// The per-fragment tangent frame of a normal-mapped surface: the interpolated tangent made orthogonal
// to the normal N (Gram-Schmidt), and the bitangent B = w cross(N, T) with w = the tangent's sign
// (scenes/mesh.py, compute_tangents: Lengyel 2001). N: unit, as interpolated (not flipped to the eye).
void tangent_frame(vec3 N, vec4 tangent, out vec3 T, out vec3 B)
{
    T = normalize(tangent.xyz - N * dot(N, tangent.xyz));
    B = (tangent.w < 0.0 ? -1.0 : 1.0) * cross(N, T);
}
