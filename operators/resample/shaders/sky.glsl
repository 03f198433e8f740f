// Where the grid point's ray misses the mesh: an infinite background sphere. Drawn as a
// full-face quad at the far plane after the mesh (depth test LEQUAL), so it shades only
// the texels no triangle covered. Cameras are blended by direction with the same Eq. 5
// weight (penalty = distance from the camera to the half-line from g along d); a camera
// counts only where its own depth map sees no mesh along d, else all cameras (reported).
#if defined VERTEX_SHADER
in vec2 in_ndc;
out vec2 v_ndc;
void main()
{
    v_ndc = in_ndc;
    gl_Position = vec4(in_ndc, 1.0, 1.0);
}
#elif defined FRAGMENT_SHADER
uniform vec3 u_sc;   // the face's GL axes in world coordinates
uniform vec3 u_tc;
uniform vec3 u_ma;
in vec2 v_ndc;
layout(location = 0) out vec4 out_colour;
layout(location = 1) out vec4 out_aux;

void main()
{
    vec3 d = normalize(u_ma + v_ndc.x * u_sc + v_ndc.y * u_tc);
    vec3 sum = vec3(0.0);
    float wsum = 0.0;
    float seen = 0.0;
    for (int i = 0; i < u_count; ++i) {
        if (vdtm_camera_depth(i, d) < 0.5 * VDTM_NO_HIT) {
            continue;  // camera i sees the mesh along d, not the sky
        }
        vec4 c = vdtm_capture(i, d);
        float w = vdtm_weight(i, d) * clamp(2.0 * c.a, 0.0, 1.0);
        sum += w * c.rgb;
        wsum += w;
        seen += w > 0.0 ? 1.0 : 0.0;
    }
    float unseen = 0.0;
    if (wsum <= 0.0) {
        unseen = 1.0;
        for (int i = 0; i < u_count; ++i) {
            vec4 c = vdtm_capture(i, d);
            float w = vdtm_weight(i, d) * clamp(2.0 * c.a, 0.0, 1.0);
            sum += w * c.rgb;
            wsum += w;
        }
    }
    out_colour = vec4(wsum > 0.0 ? sum / wsum : vec3(0.0), seen);
    out_aux = vec4(-1.0, 0.0, unseen, wsum);
}
#endif
