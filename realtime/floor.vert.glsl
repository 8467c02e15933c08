// The floor's geometry pass (realtime/floor.py): the instanced position only, no animation, no
// attributes beyond the position: the least vertex work that draws the same triangles.
uniform mat4 u_view_proj;

in vec3 in_position;
in mat4 in_model;

void main()
{
    gl_Position = u_view_proj * (in_model * vec4(in_position, 1.0));
}
