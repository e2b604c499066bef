//! `read_volume_box` against slices of `read_volume`, voxel for voxel, on
//! every real file in the data folder (`TVR_DATA`; a test whose files are
//! missing says it was skipped), the carried ones and every fixture, for boxes of
//! every shape; `read_header` against the full read; the box read's errors;
//! and its peak memory, counted by this binary's allocator per thread.

use serde_json::Value;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::io::Write;
use std::path::{Path, PathBuf};
use tvr_volume::{
    read_header, read_volume, read_volume_box, Header, ReadOptions, SubVolume, Volume,
};

// ---------------------------------------------------------------------------
// An allocator that counts the live bytes of each thread (each test runs on
// its own thread), so a test can measure its own peak while others run.

struct Counting;

thread_local! {
    static LIVE: Cell<isize> = const { Cell::new(0) };
    static PEAK: Cell<isize> = const { Cell::new(0) };
}

fn track(delta: isize) {
    let _ = LIVE.try_with(|live| {
        let v = live.get() + delta;
        live.set(v);
        let _ = PEAK.try_with(|p| p.set(p.get().max(v)));
    });
}

// SAFETY: every method hands the request to `System` unchanged and returns
// its answer, so `System`'s soundness carries over; the counting only
// touches const-initialised thread-locals, which never allocate.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        // SAFETY: our caller meets `alloc`'s contract (a non-zero-size
        // layout), which is all `System.alloc` asks.
        let p = unsafe { System.alloc(l) };
        if !p.is_null() {
            track(l.size() as isize);
        }
        p
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        // SAFETY: as for `alloc`: the caller's layout is passed on as given.
        let p = unsafe { System.alloc_zeroed(l) };
        if !p.is_null() {
            track(l.size() as isize);
        }
        p
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: `p` came from this allocator with layout `l` (the caller's
        // contract), and this allocator got every block from `System`.
        unsafe { System.dealloc(p, l) };
        track(-(l.size() as isize));
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        // SAFETY: `p` and `l` are a live `System` block as for `dealloc`, and
        // the caller guarantees `new` is a valid non-zero size for `l`.
        let q = unsafe { System.realloc(p, l, new) };
        if !q.is_null() {
            track(new as isize - l.size() as isize);
        }
        q
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// Runs `f` and returns its result with the most bytes this thread held
/// at once during it, above what it held before.
fn peak_of<T>(f: impl FnOnce() -> T) -> (T, usize) {
    let base = LIVE.with(Cell::get);
    PEAK.with(|p| p.set(base));
    let out = f();
    let peak = PEAK.with(Cell::get);
    (out, (peak - base).max(0) as usize)
}

// ---------------------------------------------------------------------------

fn fixtures() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures"))
}

fn no_progress() -> ReadOptions {
    ReadOptions { progress: false }
}

/// A fresh, empty folder in the system's temp dir, unique to this test.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tvr-volume-box-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write(dir: &Path, name: &str, bytes: impl AsRef<[u8]>) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// Boxes of every shape for a volume of `d` voxels: corners, interior,
/// slabs, a single voxel, the objdiv brick with ghosts, and the whole.
fn boxes(d: [usize; 3]) -> Vec<(&'static str, [usize; 3], [usize; 3])> {
    let third = |n: usize| (n / 3).max(1);
    let upto = |a: usize, b: usize| b.max(a + 1);
    let [nx, ny, nz] = d;
    // docs/design.md's bricks: brick 1 of 3 along z holds a_1 − 1 ..= a_2, clamped.
    let (a1, a2) = (nz / 3, 2 * nz / 3);
    let ghost = (a1.saturating_sub(1), (a2 + 1).min(nz));
    let mut v = vec![
        ("near corner", [0; 3], d.map(third)),
        ("far corner", d.map(|n| n - third(n)), d),
        (
            "interior",
            d.map(|n| n / 4),
            d.map(|n| upto(n / 4, 3 * n / 4).min(n)),
        ),
        (
            "full-x slab",
            [0, ny / 5, nz / 3],
            [nx, upto(ny / 5, ny / 2), upto(nz / 3, 2 * nz / 3)],
        ),
        ("z slab", [0, 0, nz / 4], [nx, ny, upto(nz / 4, nz / 2)]),
        ("y slab", [0, ny / 3, 0], [nx, upto(ny / 3, 2 * ny / 3), nz]),
        (
            "x column",
            [nx / 2, 0, 0],
            [upto(nx / 2, nx / 2 + 2).min(nx), ny, nz],
        ),
        (
            "single voxel",
            [nx / 2, ny / 3, 2 * nz / 3],
            [nx / 2 + 1, ny / 3 + 1, 2 * nz / 3 + 1],
        ),
        ("whole", [0; 3], d),
    ];
    if ghost.1 > ghost.0 {
        v.push((
            "z brick 1 of 3 with ghosts",
            [0, 0, ghost.0],
            [nx, ny, ghost.1],
        ));
    }
    v
}

/// Checks one box read against the full volume, voxel for voxel (compared
/// as the bits of the double, exact for every stored type).
#[track_caller]
fn check_box(path: &Path, full: &Volume, name: &str, lo: [usize; 3], hi: [usize; 3]) {
    let sub: SubVolume = read_volume_box(path, lo, hi, &no_progress())
        .unwrap_or_else(|e| panic!("{name} box {lo:?}..{hi:?}: {e}"));
    let what = format!("{}: {name} box {lo:?}..{hi:?}", path.display());
    let dims = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
    let v = &sub.volume;
    assert_eq!(v.dims, dims, "{what}");
    assert_eq!(sub.full_dims, full.dims, "{what}");
    assert_eq!(sub.origin, lo, "{what}");
    assert_eq!(v.spacing, full.spacing, "{what}");
    assert_eq!(v.extent, full.extent, "{what}");
    assert_eq!(v.normalised_size(), full.normalised_size(), "{what}");
    assert_eq!(v.path, full.path, "{what}");
    assert_eq!(v.voxel_type(), full.voxel_type(), "{what}");
    assert_eq!(v.samples.len(), dims.iter().product::<usize>(), "{what}");
    let [nx, ny, _] = full.dims;
    let mut at = 0;
    for k in lo[2]..hi[2] {
        for j in lo[1]..hi[1] {
            for i in lo[0]..hi[0] {
                let want = full.samples.get(i + nx * (j + ny * k));
                let got = v.samples.get(at);
                assert!(
                    want.to_bits() == got.to_bits(),
                    "{what}: voxel ({i}, {j}, {k}) is {got}, the full read says {want}"
                );
                at += 1;
            }
        }
    }
}

/// The full read, the header, and every box of [`boxes`]; returns how many
/// boxes were checked.
fn check_file(path: &Path) -> usize {
    let full = read_volume(path).unwrap_or_else(|e| panic!("{e}"));
    let h = read_header(path).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        h,
        Header {
            dims: full.dims,
            voxel_type: full.voxel_type(),
            extent: full.extent,
            spacing: full.spacing,
            orientation: h.orientation,
        },
        "{}",
        path.display()
    );
    let list = boxes(full.dims);
    for (name, lo, hi) in &list {
        check_box(path, &full, name, *lo, *hi);
    }
    list.len()
}

fn check_real(rels: &[&str]) {
    let Some(paths) = tvr_testdata::files(rels) else {
        return;
    };
    for (rel, p) in rels.iter().zip(&paths) {
        let n = check_file(p);
        assert!(n >= 9, "{rel}");
    }
}

#[test]
fn seed_descriptors_split_over_files() {
    check_real(&[
        "seed_format/engine/engine.volume",
        "seed_format/cthead/cthead.volume",
        "seed_format/nucleon/nucleon.volume",
    ]);
}

#[test]
fn visible_human_gzip_nrrd() {
    check_real(&["visible_human_female_ct_head/vhf_head_512x512x234_int16.nrrd"]);
}

#[test]
fn nrrd_detached_gzip_and_raw_and_attached_raw() {
    check_real(&[
        "cthead_unc/CThead.nhdr",
        "headsq_quarter/headsq_quarter.nhdr",
        "headsq_quarter/headsq_quarter_64x64x93_uint16_le.raw",
        "tooth/tooth.nrrd",
        "nucleon/nucleon.nrrd",
    ]);
}

#[test]
fn vti_zlib_appended_and_inline() {
    check_real(&[
        "engine/engine.vti",
        "bonsai/bonsai.vti",
        "aneurism/aneurism.vti",
        "lidc2_chest_ct/LIDC2.vti",
    ]);
}

#[test]
fn nifti_gz() {
    check_real(&["seg3d_mr_head/MR.nii.gz", "fuel/fuel.nii.gz"]);
}

#[test]
fn every_fixture() {
    let p = fixtures().join("expected.json");
    let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let exp: Value = serde_json::from_str(&text).unwrap();
    let mut files = 0;
    for fx in exp["fixtures"].as_array().unwrap() {
        let file = fx["file"].as_str().unwrap();
        check_file(&fixtures().join(file));
        files += 1;
    }
    // nrrd 19, nifti 13, vti 19, metaimage 12, raw 8 (as tests/fixtures.rs
    // counts them); at least that many.
    assert!(files >= 60, "{files} fixtures");
}

#[test]
fn synthetic_boxes_equal_the_whole() {
    let p = Path::new("synthetic:23x17x11");
    assert_eq!(check_file(p), 10);
}

// ---------------------------------------------------------------------------
// Layouts the real files and fixtures do not have.

/// Voxel values for tests: 16-bit words that differ in both bytes.
fn words(n: usize) -> Vec<u16> {
    (0..n).map(|i| (i * 2654 + 7 * (i >> 3)) as u16).collect()
}

#[test]
fn descriptor_slabs_split_mid_row_and_mid_voxel() {
    let d = scratch("desc-split");
    let w = words(7 * 5 * 4);
    let bytes: Vec<u8> = w.iter().flat_map(|v| v.to_be_bytes()).collect();
    // Cuts inside a voxel (7), inside a row (51) and on no boundary at all.
    write(&d, "a", &bytes[..7]);
    write(&d, "b", &bytes[7..51]);
    write(&d, "c", &bytes[51..200]);
    write(&d, "e", &bytes[200..]);
    let p = write(
        &d,
        "s.volume",
        "width=7\nheight=5\ndepth=4\nvoxeltype=unsigned-short\nendian=big\nsizez=8\na\nb\nc\ne\n",
    );
    assert!(check_file(&p) >= 9);
    // Every single-voxel box, so every cut is crossed.
    let full = read_volume(&p).unwrap();
    for k in 0..4 {
        for j in 0..5 {
            for i in 0..7 {
                check_box(&p, &full, "voxel", [i, j, k], [i + 1, j + 1, k + 1]);
            }
        }
    }
}

#[test]
fn nrrd_skips_raw_and_gzip() {
    let d = scratch("nrrd-skips");
    let w = words(6 * 5 * 4);
    let le: Vec<u8> = w.iter().flat_map(|v| v.to_le_bytes()).collect();
    let hdr = |extra: &str, enc: &str, file: &str| {
        format!(
            "NRRD0004\ntype: uint16\ndimension: 3\nsizes: 6 5 4\nendian: little\nencoding: {enc}\n{extra}data file: {file}\n"
        )
    };
    // byte skip
    let mut v = b"JUNK!".to_vec();
    v.extend_from_slice(&le);
    write(&d, "bs.raw", &v);
    let p1 = write(&d, "bs.nhdr", hdr("byte skip: 5\n", "raw", "bs.raw"));
    // byte skip -1: the data are the file's last bytes
    write(&d, "tail.raw", &v);
    let p2 = write(&d, "tail.nhdr", hdr("byte skip: -1\n", "raw", "tail.raw"));
    // line skip then byte skip
    let mut v = b"line one\nline two\nXY".to_vec();
    v.extend_from_slice(&le);
    write(&d, "ls.raw", &v);
    let p3 = write(
        &d,
        "ls.nhdr",
        hdr("line skip: 2\nbyte skip: 2\n", "raw", "ls.raw"),
    );
    // gzip, with lines and bytes to skip inside the stream
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    gz.write_all(&v).unwrap();
    write(&d, "ls.raw.gz", gz.finish().unwrap());
    let p4 = write(
        &d,
        "lsgz.nhdr",
        hdr("line skip: 2\nbyte skip: 2\n", "gzip", "ls.raw.gz"),
    );
    for p in [p1, p2, p3, p4] {
        let v = read_volume(&p).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            v.samples,
            tvr_volume::Samples::U16(w.clone()),
            "{}",
            p.display()
        );
        check_file(&p);
    }
}

/// A MetaImage `.mha` of `dims` uint8 voxels with `data` (already encoded)
/// after its header.
fn mha(dir: &Path, name: &str, dims: [usize; 3], extra: &str, data: &[u8]) -> PathBuf {
    let mut v = format!(
        "ObjectType = Image\nNDims = 3\nDimSize = {} {} {}\nElementType = MET_UCHAR\n{extra}ElementDataFile = LOCAL\n",
        dims[0], dims[1], dims[2]
    )
    .into_bytes();
    v.extend_from_slice(data);
    write(dir, name, v)
}

/// Voxels that compress, but not to nothing: 3 MB, well past one 1 MiB
/// chunk of inflated output.
fn big_u8(dims: [usize; 3]) -> Vec<u8> {
    let n = dims.iter().product::<usize>();
    (0..n)
        .map(|i| ((i % 251) as u8) ^ ((i >> 12) as u8).wrapping_mul(31))
        .collect()
}

#[test]
fn metaimage_zlib_and_gzip_larger_than_a_chunk() {
    // The full reader once failed on zlib data over 1 MiB (a `Finish` flush
    // with a chunked output); both reads are checked here.
    let d = scratch("mha-big");
    let dims = [200, 150, 100];
    let raw = big_u8(dims);
    let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
    z.write_all(&raw).unwrap();
    let z = z.finish().unwrap();
    let p1 = mha(
        &d,
        "zlib.mha",
        dims,
        &format!("CompressedData = True\nCompressedDataSize = {}\n", z.len()),
        &z,
    );
    let mut g = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    g.write_all(&raw).unwrap();
    let p2 = mha(
        &d,
        "gzip.mha",
        dims,
        "CompressedData = True\n",
        &g.finish().unwrap(),
    );
    let p3 = mha(&d, "plain.mha", dims, "", &raw);
    for p in [p1, p2, p3] {
        let v = read_volume(&p).unwrap_or_else(|e| panic!("{e}"));
        assert!(
            v.samples == tvr_volume::Samples::U8(raw.clone()),
            "{}",
            p.display()
        );
        check_file(&p);
    }
}

// ---------------------------------------------------------------------------
// Errors.

#[track_caller]
fn box_err(p: &Path, lo: [usize; 3], hi: [usize; 3]) -> tvr_volume::FileError {
    match read_volume_box(p, lo, hi, &no_progress()) {
        Ok(v) => panic!(
            "{} read a box {:?} without an error",
            p.display(),
            v.volume.dims
        ),
        Err(e) => e,
    }
}

#[track_caller]
fn says(e: &tvr_volume::FileError, file: &Path, what: &str) {
    assert_eq!(e.path, file, "{e}");
    assert!(
        e.message.to_lowercase().contains(&what.to_lowercase()),
        "`{e}` does not say `{what}`"
    );
}

#[test]
fn boxes_outside_the_dims_or_empty_are_errors_naming_the_file() {
    let seed = scratch("seed-descriptor");
    write(&seed, "v.raw", [9u8; 5 * 4 * 3]);
    let seed = write(
        &seed,
        "v.volume",
        "width=5\nheight=4\ndepth=3\nvoxeltype=unsigned-char\nv.raw\n",
    );
    for p in [
        fixtures().join("nrrd/uint8_raw_le.nrrd"),
        fixtures().join("vti/int16_appended_raw_zlib_be.vti"),
        tvr_testdata::carried("fuel/fuel.nii.gz"),
        seed,
    ] {
        let h = read_header(&p).unwrap();
        let d = h.dims;
        says(
            &box_err(&p, [0; 3], [d[0] + 1, d[1], d[2]]),
            &p,
            "not inside",
        );
        says(
            &box_err(&p, [0, 0, d[2]], [d[0], d[1], d[2] + 1]),
            &p,
            "not inside",
        );
        says(&box_err(&p, [3, 0, 0], [3, d[1], d[2]]), &p, "empty");
        says(&box_err(&p, [4, 0, 0], [3, d[1], d[2]]), &p, "empty");
    }
    let p = Path::new("synthetic:8x8x8");
    says(&box_err(p, [0; 3], [9, 8, 8]), p, "not inside");
    let d = scratch("unknown");
    let p = write(&d, "a.png", "x");
    says(&box_err(&p, [0; 3], [1; 3]), &p, "unknown volume format");
    let p = d.join("missing.nrrd");
    says(&box_err(&p, [0; 3], [1; 3]), &p, "no such file");
}

#[test]
fn short_or_long_data_are_errors_even_past_the_box() {
    let d = scratch("short");
    // Raw: the length is checked before anything is read.
    let p = write(&d, "a_5x4x3_uint16.raw", [0u8; 119]);
    says(&box_err(&p, [0; 3], [1; 3]), &p, "data ends early");
    let p = write(&d, "b_5x4x3_uint16.raw", [0u8; 121]);
    says(&box_err(&p, [0; 3], [1; 3]), &p, "longer than the dims");
    // A descriptor's slabs together.
    write(&d, "s0", [0u8; 30]);
    write(&d, "s1", [0u8; 29]);
    let p = write(
        &d,
        "a.volume",
        "width=5\nheight=4\ndepth=3\nvoxeltype=unsigned-char\ns0\ns1\n",
    );
    says(
        &box_err(&p, [0; 3], [1; 3]),
        &d.join("s1"),
        "data ends early",
    );
    // A detached NRRD's raw data.
    write(&d, "short.raw", [0u8; 59]);
    let p = write(
        &d,
        "short.nhdr",
        "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 5 4 3\nencoding: raw\ndata file: short.raw\n",
    );
    says(
        &box_err(&p, [0; 3], [1; 3]),
        &d.join("short.raw"),
        "data ends early",
    );
    // Gzip: the stream is read to its end, so a short stream is found even
    // when the box lies at its start.
    let mut g = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    g.write_all(&[7u8; 59]).unwrap();
    write(&d, "short.raw.gz", g.finish().unwrap());
    let p = write(
        &d,
        "shortgz.nhdr",
        "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 5 4 3\nencoding: gzip\ndata file: short.raw.gz\n",
    );
    says(
        &box_err(&p, [0; 3], [1; 3]),
        &d.join("short.raw.gz"),
        "data ends early",
    );
    let mut g = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    g.write_all(&[7u8; 61]).unwrap();
    write(&d, "long.raw.gz", g.finish().unwrap());
    let p = write(
        &d,
        "longgz.nhdr",
        "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 5 4 3\nencoding: gzip\ndata file: long.raw.gz\n",
    );
    says(
        &box_err(&p, [0; 3], [1; 3]),
        &d.join("long.raw.gz"),
        "longer than the dims",
    );
    // A truncated .nii.gz (the real fuel file, cut short).
    let gz = std::fs::read(tvr_testdata::carried("fuel/fuel.nii.gz")).unwrap();
    let p = write(&d, "cut.nii.gz", &gz[..gz.len() - 40]);
    says(&box_err(&p, [0; 3], [1; 3]), &p, "gzip");
    // A zlib MetaImage stream that inflates short.
    let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
    z.write_all(&[1u8; 59]).unwrap();
    let p = mha(
        &d,
        "short.mha",
        [5, 4, 3],
        "CompressedData = True\n",
        &z.finish().unwrap(),
    );
    says(&box_err(&p, [0; 3], [1; 3]), &p, "data ends early");
    // A truncated compressed VTI: its block sizes no longer fit the file.
    let vti = std::fs::read(fixtures().join("vti/int16_appended_raw_zlib_be.vti")).unwrap();
    let p = write(&d, "cut.vti", &vti[..vti.len() - 60]);
    says(&box_err(&p, [0; 3], [1; 3]), &p, "truncated");
}

#[test]
fn a_corrupt_vti_block_inside_the_box_is_an_error() {
    let Some(engine) = tvr_testdata::file("engine/engine.vti") else {
        return;
    };
    let d = scratch("vti-corrupt");
    let mut vti = std::fs::read(&engine).unwrap();
    // Scramble 1000 bytes near the end: engine.vti's 256 blocks of 32 KiB
    // (half a slice each) put them in the blocks of z ≈ 107..110 (the
    // slices after them are empty and compress to ~50 bytes a block).
    let n = vti.len();
    for b in &mut vti[n - 3000..n - 2000] {
        *b = b.wrapping_mul(13).wrapping_add(101);
    }
    let p = write(&d, "bad.vti", &vti);
    says(&read_volume(&p).unwrap_err(), &p, "zlib block");
    says(&box_err(&p, [0, 0, 100], [256, 256, 128]), &p, "zlib block");
    says(&box_err(&p, [10, 20, 108], [11, 21, 109]), &p, "zlib block");
    // Blocks outside the box are neither read nor inflated (documented):
    // a box far from the damage reads, and equals the intact file's.
    let good = read_volume_box(&engine, [0; 3], [256, 256, 64], &no_progress());
    let far = read_volume_box(&p, [0; 3], [256, 256, 64], &no_progress()).unwrap();
    assert!(far.volume.samples == good.unwrap().volume.samples);
}

// ---------------------------------------------------------------------------
// Memory: a box read holds about the box, not the whole volume.

/// Reads the box and checks that this thread's peak stayed within the box
/// plus `slack` bytes, and well under the whole volume.
#[track_caller]
fn check_memory(p: &Path, lo: [usize; 3], hi: [usize; 3], slack: usize) {
    let rel = p.display();
    let h = read_header(p).unwrap();
    let size = h.voxel_type.size();
    let full = h.dims.iter().product::<usize>() * size;
    let boxed = (0..3).map(|a| hi[a] - lo[a]).product::<usize>() * size;
    let (sub, peak) = peak_of(|| read_volume_box(p, lo, hi, &no_progress()).unwrap());
    assert_eq!(sub.volume.samples.len() * size, boxed);
    eprintln!(
        "{rel}: box {boxed} bytes of {full}; peak {peak} bytes ({:.2} of the box)",
        peak as f64 / boxed as f64
    );
    assert!(peak >= boxed, "{rel}: the counter missed the box itself");
    assert!(
        peak <= boxed + slack,
        "{rel}: peak {peak} bytes for a box of {boxed} (+{slack} allowed)"
    );
    // The fixed buffers (about 2 MiB) weigh on a small volume; beyond them,
    // the box read must save at least half of what the box leaves out.
    assert!(
        peak - boxed.min(peak) < (full - boxed) / 2 || peak <= boxed + (2 << 20) + (128 << 10),
        "{rel}: peak {peak} bytes, whole volume {full}"
    );
    assert!(peak < full, "{rel}: peak {peak} bytes, whole volume {full}");
}

#[test]
fn a_quarter_z_box_of_the_gzip_visible_human_holds_only_its_box() {
    let Some(p) =
        tvr_testdata::file("visible_human_female_ct_head/vhf_head_512x512x234_int16.nrrd")
    else {
        return;
    };
    // 512×512×234 int16 = 122.7 MB whole; the box is a quarter of z. The
    // full read holds the whole 122.7 MB (see the last line).
    check_memory(&p, [0, 0, 0], [512, 512, 234 / 4], 4 << 20);
    // And an interior brick with ghosts, far into the stream.
    check_memory(&p, [255, 0, 116], [512, 257, 176], 4 << 20);
    let (v, peak) = peak_of(|| read_volume(&p).unwrap());
    assert!(
        peak >= 512 * 512 * 234 * 2,
        "the full read held {peak} bytes"
    );
    drop(v);
}

#[test]
fn box_reads_of_other_formats_hold_only_their_box() {
    let Some(p) = tvr_testdata::files(&[
        "seed_format/cthead/cthead.volume",
        "cthead_unc/CThead.nhdr",
        "bonsai/bonsai.vti",
        "seg3d_mr_head/MR.nii.gz",
        "tooth/tooth.nrrd",
    ]) else {
        return;
    };
    check_memory(&p[0], [0, 0, 50], [256, 256, 80], 2 << 20);
    check_memory(&p[1], [0, 192, 0], [256, 256, 113], 4 << 20);
    check_memory(&p[2], [0, 0, 192], [256, 256, 256], 2 << 20);
    check_memory(&p[3], [80, 0, 0], [160, 232, 160], 4 << 20);
    check_memory(&p[4], [0, 0, 0], [103, 94, 40], 2 << 20);
}

/// The two real files the repository carries, whatever the data folder
/// holds.
#[test]
fn the_carried_files() {
    for rel in [
        "headsq_quarter/headsq_quarter.nhdr",
        "headsq_quarter/headsq_quarter_64x64x93_uint16_le.raw",
        "fuel/fuel.nii.gz",
    ] {
        let n = check_file(&tvr_testdata::carried(rel));
        assert!(n >= 9, "{rel}");
    }
}
