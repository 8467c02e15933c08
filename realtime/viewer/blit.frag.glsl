// The viewer's blit: the pipeline's tone-mapped image over the whole window.
uniform sampler2D u_image;
in vec2 v_uv;
out vec4 frag_color;
void main() { frag_color = vec4(texture(u_image, v_uv).rgb, 1.0); }
