#version 400
// A screen-space textured rectangle (HUD text, mini-map), alpha-blended.

#if defined VERTEX_SHADER

uniform vec4 u_rect;   // x0, y0, x1, y1 in NDC
out vec2 v_uv;

void main() {
    vec2 corner = vec2(float(gl_VertexID & 1), float((gl_VertexID >> 1) & 1));
    v_uv = vec2(corner.x, 1.0 - corner.y);   // image row 0 = top
    gl_Position = vec4(mix(u_rect.xy, u_rect.zw, corner), 0.0, 1.0);
}

#elif defined FRAGMENT_SHADER

uniform sampler2D u_image;
in vec2 v_uv;
out vec4 f_colour;

void main() {
    f_colour = texture(u_image, v_uv);
}

#endif
