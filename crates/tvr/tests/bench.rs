//! `tvr bench --json` counts the samples a frame evaluates: the count
//! does not depend on the thread count, and it stays below what the
//! passes would take without skipping (every pixel and every light texel
//! on every slice), and it names the kernels that ran; with `--ceiling`
//! it quotes the renderer against the sampling ceiling, taken from the
//! voxel type the scene's passes read.

use std::path::PathBuf;
use std::process::Command;

/// `tvr bench --json` on a small synthetic scene.
fn bench_json(threads: &str) -> serde_json::Value {
    bench_json_with(threads, &[])
}

/// [`bench_json`] with more flags.
fn bench_json_with(threads: &str, more: &[&str]) -> serde_json::Value {
    bench_scene_json("synthetic:40x36x32", threads, more)
}

/// `tvr bench --json` on `scene`, small frames.
fn bench_scene_json(scene: &str, threads: &str, more: &[&str]) -> serde_json::Value {
    let o = Command::new(env!("CARGO_BIN_EXE_tvr"))
        .args(["bench", scene, "--frames", "3", "--json"])
        .args(["--width", "64", "--height", "48", "--slices", "50"])
        .args(["--shadow-res", "32", "--threads", threads])
        .args(more)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).expect("JSON on stdout")
}

/// `samples_per_frame` from [`bench_json`].
fn samples_per_frame(threads: &str) -> f64 {
    bench_json(threads)["samples_per_frame"]
        .as_f64()
        .expect("samples_per_frame in the JSON")
}

#[test]
fn bench_names_the_kernels_this_cpu_runs() {
    // The instruction set and the lanes' type of the kernels.
    #[allow(unused_mut)]
    let mut want = "portable-f32";
    #[cfg(target_arch = "x86_64")]
    {
        use std::is_x86_feature_detected as has;
        if has!("avx2") && has!("fma") {
            want = if has!("avx512f") {
                "avx512-f32"
            } else {
                "avx2-f32"
            };
        }
    }
    let json = bench_json("1");
    assert_eq!(json["kernels"], want, "{json}");
    assert!(
        json["cpu"].as_str().is_some_and(|c| !c.is_empty()),
        "{json}"
    );
}

#[test]
fn bench_counts_the_same_samples_on_any_thread_count() {
    let (one, two) = (samples_per_frame("1"), samples_per_frame("2"));
    eprintln!("samples a frame: {one} on 1 thread, {two} on 2");
    assert_eq!(one, two);
    // Without skipping: every pixel and every texel on every slice.
    let all = ((64 * 48 + 32 * 32) * 50) as f64;
    assert!(one > 0.01 * all && one < all, "{one} of at most {all}");
}

#[test]
fn bench_quotes_the_renderer_against_the_ceiling() {
    let json = bench_json_with("2", &["--ceiling"]);
    let num = |k: &str| {
        json[k]
            .as_f64()
            .unwrap_or_else(|| panic!("no {k} in {json}"))
    };
    let (cache, mem) = (
        num("ceiling_in_cache_samples_per_second"),
        num("ceiling_in_memory_samples_per_second"),
    );
    let (sps, per_frame) = (num("samples_per_second"), num("samples_per_frame"));
    // Any machine takes more than a million trilinear samples a second.
    assert!(cache > 1e6 && mem > 1e6, "{json}");
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs();
    assert!(
        close(num("fraction_of_ceiling_in_cache"), sps / cache),
        "{json}"
    );
    assert!(
        close(num("fraction_of_ceiling_in_memory"), sps / mem),
        "{json}"
    );
    // Per thread: the ceiling over the bench's threads.
    let threads = num("threads");
    assert!(
        close(
            num("ceiling_in_cache_samples_per_second_per_thread") * threads,
            cache
        ) && close(
            num("ceiling_in_memory_samples_per_second_per_thread") * threads,
            mem
        ),
        "{json}"
    );
    let bound = num("ceiling_fps");
    assert!(close(bound, cache.max(mem) / per_frame), "{json}");
    // A frame does more than take its samples, so it is slower than that.
    assert!(num("fps") < bound, "{json}");
}

/// A seed descriptor over 24×20×16 big-endian floats (a smooth blob, as
/// the seed's float nucleon stores its voxels), written for this test.
fn float_msb_scene() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tvr-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (nx, ny, nz) = (24usize, 20usize, 16usize);
    let mut bytes = Vec::with_capacity(4 * nx * ny * nz);
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let u = |n: usize, i: usize| (i as f32 + 0.5) / n as f32 - 0.5;
                let r2 = u(nx, i).powi(2) + u(ny, j).powi(2) + u(nz, k).powi(2);
                bytes.extend((100.0 * (1.0 - 4.0 * r2).max(0.0) - 20.0).to_be_bytes());
            }
        }
    }
    std::fs::write(dir.join("blob.raw"), bytes).unwrap();
    let volume = dir.join("blob.volume");
    std::fs::write(
        &volume,
        format!("width={nx}\nheight={ny}\ndepth={nz}\nsizex=1\nsizey=1\nsizez=1\nvoxeltype=float-msb\nblob.raw\n"),
    )
    .unwrap();
    volume
}

/// The ceiling samples the voxel type the scene's bricked copy holds: 8-bit
/// data as `u8` numerators, 8-bit data over a range wider than 255 as
/// `u16`, big-endian floats (the seed's float nucleon's type) as `f32`.
/// (Quoted against another type's ceiling, a scene would look slower or
/// faster than it is beside its own sampler.)
#[test]
fn the_ceiling_reads_the_voxels_the_passes_read() {
    let cases = [
        ("synthetic:40x36x32".to_string(), &[][..], "u8"),
        (
            "synthetic:40x36x32".to_string(),
            &["--range", "0,1000"][..],
            "u16",
        ),
        (float_msb_scene().display().to_string(), &[][..], "f32"),
    ];
    for (scene, range, want) in cases {
        let json = bench_scene_json(&scene, "2", &[&["--ceiling"][..], range].concat());
        assert_eq!(json["ceiling_voxels"], want, "{scene} {range:?}: {json}");
        assert!(json["setup_ms"].as_f64().is_some_and(|t| t > 0.0), "{json}");
    }
}
