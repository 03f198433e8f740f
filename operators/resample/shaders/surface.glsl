// The mesh seen from a grid point, one cube face per draw (paper Eq. 5, Sec. 4.3).
// The geometry shader passes each triangle's centroid (the "polygon centre" of the desired
// ray) and normal as flat varyings. VDTM_DEPTH_ONLY builds the depth pre-pass program
// (same vertex and geometry stages, so the positions are bit-identical).
#if defined VERTEX_SHADER
invariant gl_Position;
uniform mat4 u_clip_from_world;
in vec3 in_position;
out vec3 g_world;
void main()
{
    g_world = in_position;
    gl_Position = u_clip_from_world * vec4(in_position, 1.0);
}
#elif defined GEOMETRY_SHADER
layout(triangles) in;
layout(triangle_strip, max_vertices = 3) out;
invariant gl_Position;
in vec3 g_world[];
out vec3 v_world;
flat out vec3 v_centroid;
flat out vec3 v_normal;
void main()
{
    vec3 centre = (g_world[0] + g_world[1] + g_world[2]) / 3.0;
    vec3 normal = cross(g_world[1] - g_world[0], g_world[2] - g_world[0]);
    for (int n = 0; n < 3; ++n) {
        gl_Position = gl_in[n].gl_Position;
        v_world = g_world[n];
        v_centroid = centre;
        v_normal = normal;
        EmitVertex();
    }
    EndPrimitive();
}
#elif defined FRAGMENT_SHADER
#if defined VDTM_DEPTH_ONLY
void main() {}
#else
layout(early_fragment_tests) in;
uniform float u_tol_m;         // visibility tolerance: absolute (metres) ...
uniform float u_tol_rel;       // ... plus this fraction of the distance ...
uniform float u_tol_slope;     // ... plus this many depth-map texels of slope at the surface
uniform int u_blend;           // blend at most this many visible cameras per texel (<= VDTM_MAX_BLEND)
uniform int u_smooth;          // 1: fade the list's last camera out (weight - first excluded weight)
uniform int u_voters;          // cameras kept in the list: u_blend + 1 (the fade's), + the extra voters
uniform float u_robust;        // > 0: two cameras disagree beyond this relative colour difference; 0: off
in vec3 v_world;
flat in vec3 v_centroid;
flat in vec3 v_normal;
layout(location = 0) out vec4 out_colour;  // rgb linear, number of cameras that saw the point
layout(location = 1) out vec4 out_aux;     // distance from the grid point, back-facing, unseen, rejected share

#define VDTM_LIST (VDTM_MAX_BLEND + 1 + VDTM_VOTERS)

// Two linear colours agree when no channel differs by more than u_robust of the larger (plus a
// floor, so that dark noise never disagrees).
bool vdtm_agree(vec3 a, vec3 b)
{
    vec3 d = abs(a - b) / (max(a, b) + 0.02);
    return max(d.r, max(d.g, d.b)) <= u_robust;
}

void main()
{
    vec3 ray = normalize(v_centroid - u_grid_point);
    vec3 to_point = v_world - u_grid_point;
    float nlen = length(v_normal);
    vec3 n = nlen > 0.0 ? v_normal / nlen : vec3(0.0, 0.0, 1.0);
    float texel = 2.0 / float(u_depth_size);
    // The u_voters visible cameras with the largest Eq. 5 weight (insertion into a short list);
    // the first u_blend are blended; with u_smooth their weights drop by the next one's weight, so
    // that a camera entering or leaving the list fades in rather than jumps (Buehler et al. 2001).
    float best_w[VDTM_LIST];
    int best_i[VDTM_LIST];
    int m = 0;
    for (int i = 0; i < u_count; ++i) {
        vec3 v = v_world - u_centre[i];
        float dist = length(v);
        float cos_in = abs(dot(n, v)) / max(dist, 1.0e-6);
        float slope = min(sqrt(max(1.0 - cos_in * cos_in, 0.0)) / max(cos_in, 0.05), 20.0);
        float tol = u_tol_m + dist * (u_tol_rel + u_tol_slope * texel * slope);
        if (dist > vdtm_camera_depth(i, v) + tol) {
            continue;  // occluded in camera i (per-pixel visibility, Porquet et al. 2005)
        }
        float w = vdtm_weight(i, ray);
        int j = m;
        if (m == u_voters) {
            if (w <= best_w[u_voters - 1]) {
                continue;
            }
            j = u_voters - 1;  // replaces the smallest
        } else {
            m += 1;
        }
        for (; j > 0 && best_w[j - 1] < w; --j) {
            best_w[j] = best_w[j - 1];
            best_i[j] = best_i[j - 1];
        }
        best_w[j] = w;
        best_i[j] = i;
    }
    // Robust blending (transient objects): every listed camera votes; the colour most cameras
    // agree with (ties: the larger weight) is the reference, and a camera disagreeing with it is
    // left out. Fewer than 3 valid cameras cannot outvote one, so all are kept.
    vec4 col[VDTM_LIST];
    bool keep[VDTM_LIST];
    bool votes[VDTM_LIST];  // a camera whose capture is masked here has no say (and no weight)
    int valid = 0;
    for (int j = 0; j < m; ++j) {
        col[j] = vdtm_capture(best_i[j], v_world - u_centre[best_i[j]]);
        keep[j] = true;
        votes[j] = col[j].a > 0.5;
        valid += votes[j] ? 1 : 0;
    }
    if (u_robust > 0.0 && valid >= 3) {
        int ref = -1;
        float ref_score = -1.0;
        float wall = 0.0;
        for (int j = 0; j < m; ++j) {
            wall += votes[j] ? best_w[j] : 0.0;
        }
        for (int j = 0; j < m; ++j) {
            if (!votes[j]) {
                continue;
            }
            float count = 0.0;
            float wagree = 0.0;
            for (int k = 0; k < m; ++k) {
                if (votes[k] && vdtm_agree(col[j].rgb, col[k].rgb)) {
                    count += 1.0;
                    wagree += best_w[k];
                }
            }
            float score = count + 0.999 * wagree / max(wall, 1.0e-30);
            if (score > ref_score) {
                ref_score = score;
                ref = j;
            }
        }
        for (int j = 0; j < m; ++j) {
            keep[j] = !votes[j] || vdtm_agree(col[j].rgb, col[ref].rgb);
        }
    }
    // Blend the first u_blend kept cameras; the fade's cut is the next kept camera's weight.
    int used = 0;
    float cut = 0.0;
    for (int j = 0; j < m; ++j) {
        if (keep[j]) {
            if (used == u_blend) {
                cut = u_smooth != 0 ? best_w[j] : 0.0;
                break;
            }
            used += 1;
        }
    }
    vec3 sum = vec3(0.0);
    float wsum = 0.0;
    float seen = 0.0;
    float wall_top = 0.0;
    float wrejected = 0.0;
    used = 0;
    for (int j = 0; j < m && used < u_blend; ++j) {
        float validity = clamp(2.0 * col[j].a - 1.0, 0.0, 1.0);
        if (j < u_blend) {
            wall_top += best_w[j] * validity;
            wrejected += keep[j] ? 0.0 : best_w[j] * validity;
        }
        if (!keep[j]) {
            continue;
        }
        used += 1;
        float w = (best_w[j] - cut) * validity;
        sum += w * col[j].rgb;
        wsum += w;
        seen += w > 0.0 ? 1.0 : 0.0;
    }
    float unseen = 0.0;
    if (wsum <= 0.0) {
        // No camera sees this point: reproject without the visibility test (reported).
        unseen = 1.0;
        for (int i = 0; i < u_count; ++i) {
            vec4 c = vdtm_capture(i, v_world - u_centre[i]);
            float w = vdtm_weight(i, ray) * clamp(2.0 * c.a - 1.0, 0.0, 1.0);
            sum += w * c.rgb;
            wsum += w;
        }
    }
    out_colour = vec4(wsum > 0.0 ? sum / wsum : vec3(0.0), seen);
    out_aux = vec4(length(to_point), dot(n, to_point) > 0.0 ? 1.0 : 0.0, unseen,
                   wall_top > 0.0 ? wrejected / wall_top : 0.0);
}
#endif
#endif
