// The half-angle slicing passes of one region by blocks of slices
// (docs/design.md, "Optical model"). `light_block` walks each light texel
// through the block's slices k0..k0+count: it keeps T_k in ring layer
// k − k0, then T_{k+1} = T_k·(1 − α'_light) for the first `updates`
// slices, and leaves T_{k0+count} in `light` for the next block.
// `eye_block` then draws the block's slices into each pixel with those
// T_k, in order. Without scattering a texel's transmittance depends only
// on its own samples, so a block needs two dispatches; with scattering
// blocks are one slice, and `blur_x`/`blur_y` run between them.
// Positions are world space (p) and voxel index space
// (v = u·n − ½ = p·scale + offset), all in f32.

struct Frame {
    // Eye position (world); w: eye·h.
    eye: vec4<f32>,
    // Pixel (x, y) looks along f + (x·rx + r0)·r + (y·uy + u0)·u.
    f: vec4<f32>,
    r: vec4<f32>,
    u: vec4<f32>,
    // With tw = tan(fov_y/2)·W/H: a = x·ray_ab.x + ray_ab.y
    // (2tw/W, tw/W − tw), b = y·ray_ab.z + ray_ab.w (−2t/H, t − t/H).
    ray_ab: vec4<f32>,
    // Half vector (world).
    h: vec4<f32>,
    // Direction toward the light (world); w: l·h.
    l: vec4<f32>,
    // Light-buffer axes (world); e_x.w: a, e_y.w: R (as f32).
    e_x: vec4<f32>,
    e_y: vec4<f32>,
    // Voxel index of world p: p·scale + offset.
    scale: vec4<f32>,
    offset: vec4<f32>,
    // The owned voxel-index box [vlo, vhi), closed at vhi where `closed`.
    vlo: vec4<f32>,
    vhi: vec4<f32>,
    closed: vec4<u32>,
    // Global voxel counts (xyz) and the held box's first global voxel.
    global: vec4<i32>,
    origin: vec4<i32>,
    // The framelet's rectangle: x, y, w, h (pixels).
    rect: vec4<u32>,
    // x: Δ/δ (opacity-correction numerator), y: k_a, z: k_d,
    // w: 1 front to back, 0 back to front.
    shade: vec4<f32>,
    // x: light exponent Δ/(l·h)/δ, y: blur radius (texels), z: a light
    // texel stops below this transmittance (0: never), w: a pixel stops
    // once 1 − A is below this (0: never; front to back only).
    misc: vec4<f32>,
    // Control points of the R, G, B, A curves in `points`: first index and
    // count of each.
    curve_start: vec4<u32>,
    curve_count: vec4<u32>,
    // Bricks of 8³ held voxels per axis; w: 1 where `empty` is in use.
    bricks: vec4<u32>,
    // x: the density of numerator 1 (1/levels) for integer formats.
    levels: vec4<f32>,
};

struct Block {
    // c_{k0} and the slice spacing Δ: c_k = c0 − (k − k0)·Δ.
    c0: f32,
    spacing: f32,
    // The first slice, the block's slice count, and how many of them
    // update the light.
    k0: u32,
    count: u32,
    updates: u32,
    // The first texel (i, j) and the first framelet pixel (x, y) the
    // dispatches cover (the block's bounds).
    light_i0: u32,
    light_j0: u32,
    eye_x0: u32,
    eye_y0: u32,
    pad0: u32,
    pad1: u32,
    pad2: u32,
};

@group(0) @binding(0) var<uniform> fr: Frame;
// The densities: `voxel` (below) reads one, from a float texture or from
// integer numerators (VOLUME_DECL and VOLUME_LOAD are filled in per format).
VOLUME_DECL
// x, y, slope to the next point, 0.
@group(0) @binding(2) var<storage, read> points: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> eye_buf: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> light: array<f32>;
@group(0) @binding(5) var<storage, read_write> light_tmp: array<f32>;
@group(0) @binding(6) var<storage, read_write> counts: array<atomic<u32>>;
@group(0) @binding(7) var<storage, read> weights: array<f32>;
// T_k of the block's slices, R² each.
@group(0) @binding(8) var<storage, read_write> ring: array<f32>;
// Per brick of 8³ held voxels (with the next voxel up on each axis): 1 if
// every density in it has zero opacity, so its samples are skipped
// exactly (as on the CPU).
@group(0) @binding(9) var<storage, read> empty: array<u32>;
@group(1) @binding(0) var<uniform> bl: Block;

var<workgroup> wg_count: atomic<u32>;

// Does the region own the sample at voxel index v?
fn owns(v: vec3<f32>) -> bool {
    for (var a = 0u; a < 3u; a++) {
        if !(v[a] >= fr.vlo[a] && (v[a] < fr.vhi[a] || (fr.closed[a] != 0u && v[a] <= fr.vhi[a]))) {
            return false;
        }
    }
    return true;
}

// Whether the sample at voxel index v lies in a brick of zero opacity.
fn skipped(v: vec3<f32>) -> bool {
    if fr.bricks.w == 0u {
        return false;
    }
    let last = fr.global.xyz - vec3<i32>(1);
    let b = vec3<u32>(clamp(vec3<i32>(floor(v)), vec3<i32>(0), last) - fr.origin.xyz) / 8u;
    return empty[b.x + fr.bricks.x * (b.y + fr.bricks.y * b.z)] != 0u;
}

// The density of held voxel i.
fn voxel(i: vec3<i32>) -> f32 {
    return VOLUME_LOAD;
}

// Trilinear, clamp-to-edge density at voxel index v (owned, so within
// [−½, n − ½]), from eight loads of the held voxels.
fn density(v: vec3<f32>) -> f32 {
    let fl = floor(v);
    let f = v - fl;
    let i = vec3<i32>(fl);
    let last = fr.global.xyz - vec3<i32>(1);
    let i0 = clamp(i, vec3<i32>(0), last) - fr.origin.xyz;
    let i1 = clamp(i + vec3<i32>(1), vec3<i32>(0), last) - fr.origin.xyz;
    let c000 = voxel(vec3<i32>(i0.x, i0.y, i0.z));
    let c100 = voxel(vec3<i32>(i1.x, i0.y, i0.z));
    let c010 = voxel(vec3<i32>(i0.x, i1.y, i0.z));
    let c110 = voxel(vec3<i32>(i1.x, i1.y, i0.z));
    let c001 = voxel(vec3<i32>(i0.x, i0.y, i1.z));
    let c101 = voxel(vec3<i32>(i1.x, i0.y, i1.z));
    let c011 = voxel(vec3<i32>(i0.x, i1.y, i1.z));
    let c111 = voxel(vec3<i32>(i1.x, i1.y, i1.z));
    let c00 = mix(c000, c100, f.x);
    let c10 = mix(c010, c110, f.x);
    let c01 = mix(c001, c101, f.x);
    let c11 = mix(c011, c111, f.x);
    return mix(mix(c00, c10, f.y), mix(c01, c11, f.y), f.z);
}

// Curve `c` (0..3: R, G, B, A) at density d: piecewise linear through its
// points, constant beyond the first and the last.
fn curve(c: u32, d: f32) -> f32 {
    let s = fr.curve_start[c];
    let n = fr.curve_count[c];
    if d <= points[s].x {
        return points[s].y;
    }
    var j = s;
    // The last point at or below d (points are few: a linear walk).
    for (var i = s + 1u; i < s + n; i++) {
        if points[i].x <= d {
            j = i;
        } else {
            break;
        }
    }
    if j == s + n - 1u {
        return points[j].y;
    }
    let p = points[j];
    return p.y + (d - p.x) * p.z;
}

// α' = 1 − (1 − A)^e.
fn corrected(a: f32, e: f32) -> f32 {
    if a >= 1.0 {
        return 1.0;
    }
    if a <= 0.0 {
        return 0.0;
    }
    return 1.0 - exp2(e * log2(1.0 - a));
}

// Bilinear lookup at world p of the light buffer at ring offset `base`,
// indices clamped to [0, R − 1].
fn lookup(p: vec3<f32>, base: u32) -> f32 {
    let a = fr.e_x.w;
    let res = u32(fr.e_y.w);
    let k = fr.e_y.w / (2.0 * a);
    let s = (dot(p, fr.e_x.xyz) + a) * k - 0.5;
    let t = (dot(p, fr.e_y.xyz) + a) * k - 0.5;
    let s0 = floor(s);
    let t0 = floor(t);
    let fs = s - s0;
    let ft = t - t0;
    let hi = i32(res) - 1;
    let i0 = u32(clamp(i32(s0), 0, hi));
    let i1 = u32(clamp(i32(s0) + 1, 0, hi));
    let j0 = u32(clamp(i32(t0), 0, hi));
    let j1 = u32(clamp(i32(t0) + 1, 0, hi));
    return (1.0 - fs) * (1.0 - ft) * ring[base + i0 + res * j0]
        + fs * (1.0 - ft) * ring[base + i1 + res * j0]
        + (1.0 - fs) * ft * ring[base + i0 + res * j1]
        + fs * ft * ring[base + i1 + res * j1];
}

fn add_count(lid: u32, n: u32) {
    if n > 0u {
        atomicAdd(&wg_count, n);
    }
    workgroupBarrier();
    if lid == 0u {
        let total = atomicLoad(&wg_count);
        if total > 0u {
            atomicAdd(&counts[bl.k0], total);
        }
    }
}

@compute @workgroup_size(8, 8)
fn eye_block(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    if lid == 0u {
        atomicStore(&wg_count, 0u);
    }
    workgroupBarrier();
    var sampled = 0u;
    let lx = gid.x + bl.eye_x0;
    let ly = gid.y + bl.eye_y0;
    if lx < fr.rect.z && ly < fr.rect.w {
        let x = f32(fr.rect.x + lx);
        let y = f32(fr.rect.y + ly);
        let dir = normalize(fr.f.xyz + (x * fr.ray_ab.x + fr.ray_ab.y) * fr.r.xyz
            + (y * fr.ray_ab.z + fr.ray_ab.w) * fr.u.xyz);
        let dh = dot(dir, fr.h.xyz);
        let e = fr.shade.x / abs(dh);
        let res = u32(fr.e_y.w);
        let at = lx + fr.rect.z * ly;
        var acc = eye_buf[at];
        for (var b = 0u; b < bl.count; b++) {
            if 1.0 - acc.w < fr.misc.w {
                break; // early ray termination
            }
            let t = (bl.c0 - f32(b) * bl.spacing - fr.eye.w) / dh;
            if t <= 0.0 {
                continue; // behind the eye
            }
            let p = fr.eye.xyz + t * dir;
            let v = p * fr.scale.xyz + fr.offset.xyz;
            if !owns(v) || skipped(v) {
                continue;
            }
            sampled += 1u;
            let d = density(v);
            let alpha = corrected(curve(3u, d), e);
            if alpha <= 0.0 {
                continue;
            }
            let tk = lookup(p, b * res * res);
            let w = alpha * (fr.shade.y + fr.shade.z * tk);
            let src = vec4<f32>(w * curve(0u, d), w * curve(1u, d), w * curve(2u, d), alpha);
            if fr.shade.w > 0.5 {
                acc = acc + (1.0 - acc.w) * src; // acc over src
            } else {
                acc = src + (1.0 - alpha) * acc; // src over acc
            }
        }
        eye_buf[at] = acc;
    }
    add_count(lid, sampled);
}

@compute @workgroup_size(16, 16)
fn light_block(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    if lid == 0u {
        atomicStore(&wg_count, 0u);
    }
    workgroupBarrier();
    var sampled = 0u;
    let res = u32(fr.e_y.w);
    let i = gid.x + bl.light_i0;
    let j = gid.y + bl.light_j0;
    if i < res && j < res {
        let a = fr.e_x.w;
        let step = 2.0 * a / fr.e_y.w;
        let q = (-a + (f32(i) + 0.5) * step) * fr.e_x.xyz + (-a + (f32(j) + 0.5) * step) * fr.e_y.xyz;
        let qh = dot(q, fr.h.xyz);
        let at = i + res * j;
        var tr = light[at];
        for (var b = 0u; b < bl.count; b++) {
            ring[b * res * res + at] = tr;
            if b < bl.updates && tr >= fr.misc.z {
                let c = bl.c0 - f32(b) * bl.spacing;
                let p = q + fr.l.xyz * ((c - qh) / fr.l.w);
                let v = p * fr.scale.xyz + fr.offset.xyz;
                if owns(v) && !skipped(v) {
                    sampled += 1u;
                    tr = tr * (1.0 - corrected(curve(3u, density(v)), fr.misc.x));
                }
            }
        }
        light[at] = tr;
    }
    add_count(lid, sampled);
}

// Forward scattering, rows then columns: light → light_tmp → light, with
// the normalised weights w[−rad..=rad] at weights[o + rad], clamp to edge.
@compute @workgroup_size(16, 16)
fn blur_x(@builtin(global_invocation_id) gid: vec3<u32>) {
    let res = u32(fr.e_y.w);
    if gid.x >= res || gid.y >= res {
        return;
    }
    let rad = i32(fr.misc.y);
    var acc = 0.0;
    for (var o = -rad; o <= rad; o++) {
        let i = u32(clamp(i32(gid.x) + o, 0, i32(res) - 1));
        acc += weights[o + rad] * light[i + res * gid.y];
    }
    light_tmp[gid.x + res * gid.y] = acc;
}

@compute @workgroup_size(16, 16)
fn blur_y(@builtin(global_invocation_id) gid: vec3<u32>) {
    let res = u32(fr.e_y.w);
    if gid.x >= res || gid.y >= res {
        return;
    }
    let rad = i32(fr.misc.y);
    var acc = 0.0;
    for (var o = -rad; o <= rad; o++) {
        let j = u32(clamp(i32(gid.y) + o, 0, i32(res) - 1));
        acc += weights[o + rad] * light_tmp[gid.x + res * j];
    }
    light[gid.x + res * gid.y] = acc;
}

// The sampling ceiling (`tvr bench --ceiling`): each invocation takes
// `bl.count` trilinear samples with the passes' own `density` along a
// line through the volume (a step of 0.73 voxels, a direction of its
// own), and writes their sum so none is optimised away.
@compute @workgroup_size(64)
fn ceiling(@builtin(global_invocation_id) gid: vec3<u32>) {
    let n = vec3<f32>(fr.global.xyz);
    var h = gid.x * 747796405u + 2891336453u;
    let r = vec3<f32>(f32(h & 1023u), f32((h >> 10u) & 1023u), f32((h >> 20u) & 1023u)) / 1024.0;
    var v = r * (n - vec3<f32>(1.0));
    let dir = normalize(vec3<f32>(0.6, 0.7, 0.39) + 0.3 * r) * 0.73;
    var acc = 0.0;
    for (var s = 0u; s < bl.count; s++) {
        acc += density(v);
        v = v + dir;
        // Wrap inside [0, n − 1].
        v = select(v, v - (n - vec3<f32>(1.0)), v > n - vec3<f32>(1.0));
    }
    eye_buf[gid.x] = vec4<f32>(acc);
}
