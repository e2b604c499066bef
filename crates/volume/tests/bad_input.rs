//! Bad input of every class gives one error naming the offending file (and
//! the line, for text headers), never a panic or a hang.

use std::path::{Path, PathBuf};
use std::time::Duration;
use tvr_volume::{read_volume, read_volume_with, FileError, ReadOptions, Samples};

/// A fresh, empty folder in the system's temp dir, unique to this test.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tvr-volume-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn fixtures() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures"))
}

fn write(dir: &Path, name: &str, bytes: impl AsRef<[u8]>) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// The error reading `p`; the test fails if the read succeeds.
fn err(p: &Path) -> FileError {
    match read_volume(p) {
        Ok(v) => panic!("{} read as {:?} without an error", p.display(), v.dims),
        Err(e) => {
            assert!(!e.message.is_empty());
            e
        }
    }
}

/// Checks that the error names `file`, has `line` (if given), and says
/// `what`.
#[track_caller]
fn expect(e: &FileError, file: &Path, line: Option<usize>, what: &str) {
    assert_eq!(e.path, file, "{e}");
    if line.is_some() {
        assert_eq!(e.line, line, "{e}");
    }
    assert!(
        e.message.to_lowercase().contains(&what.to_lowercase()),
        "`{e}` does not say `{what}`"
    );
    let shown = e.to_string();
    assert!(shown.starts_with(&file.display().to_string()), "{shown}");
}

fn descriptor(dims: &str, vt: &str, files: &str) -> String {
    format!("# test\n{dims}\nsizex=1\nsizey=2\nsizez=3\nvoxeltype={vt}\n\n{files}\n")
}

const DIMS: &str = "width=5\nheight=4\ndepth=3";

#[test]
fn missing_files_of_every_format() {
    let d = scratch("missing");
    for name in [
        "a.volume",
        "a.nrrd",
        "a.nhdr",
        "a.mhd",
        "a.mha",
        "a.vti",
        "a.nii",
        "a.nii.gz",
        "a_5x4x3_uint8.raw",
    ] {
        let p = d.join(name);
        expect(&err(&p), &p, None, "no such file");
    }
}

#[test]
fn a_directory_where_a_file_belongs() {
    let d = scratch("dirs");
    for name in [
        "a.volume",
        "a.nrrd",
        "a.mhd",
        "a.vti",
        "a.nii",
        "a.nii.gz",
        "a_5x4x3_uint8.raw",
    ] {
        let p = d.join(name);
        std::fs::create_dir(&p).unwrap();
        expect(&err(&p), &p, None, "directory");
    }
    // A data file that is a directory.
    std::fs::create_dir(d.join("slab")).unwrap();
    let p = write(&d, "b.volume", descriptor(DIMS, "unsigned-char", "slab"));
    expect(&err(&p), &p, Some(10), "directory");
    let p = write(
        &d,
        "b.nhdr",
        "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 5 4 3\nencoding: raw\ndata file: slab\n",
    );
    expect(&err(&p), &d.join("slab"), None, "directory");
}

#[test]
fn unknown_formats_list_what_we_read() {
    let d = scratch("unknown");
    let p = write(&d, "a.png", "x");
    let e = err(&p);
    expect(&e, &p, None, "unknown volume format");
    for f in [
        ".volume",
        ".nrrd",
        ".nhdr",
        ".mhd",
        ".mha",
        ".vti",
        ".nii.gz",
        "_WxHxD_type.raw",
    ] {
        assert!(e.message.contains(f), "{e}");
    }
    let p = write(&d, "plain.raw", [0u8; 60]);
    expect(&err(&p), &p, None, "name_WxHxD_type.raw");
}

#[test]
fn descriptor_reads_slabs_in_order_and_both_u16_orders() {
    let d = scratch("desc-ok");
    write(&d, "s0", (0u8..20).collect::<Vec<_>>());
    write(&d, "s1", (20u8..60).collect::<Vec<_>>());
    let p = write(
        &d,
        "a.volume",
        "  width = 5 # x\n\theight=4\ndepth=3\nvoxeltype=unsigned-char\ns0\ns1\n",
    );
    let v = read_volume(&p).unwrap();
    assert_eq!(v.samples, Samples::U8((0..60).collect()));
    assert_eq!(v.extent, [5.0, 4.0, 3.0]);
    assert_eq!(v.spacing, [1.0; 3]);
    let words: Vec<u16> = (0..60).map(|i| i * 1000 + 1).collect();
    let le: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).collect();
    let be: Vec<u8> = words.iter().flat_map(|w| w.to_be_bytes()).collect();
    write(&d, "le", le);
    write(&d, "be", be);
    let p = write(&d, "le.volume", descriptor(DIMS, "unsigned-short", "le"));
    let v = read_volume(&p).unwrap();
    assert_eq!(v.samples, Samples::U16(words.clone()));
    assert_eq!(v.extent, [1.0, 2.0, 3.0]);
    assert_eq!(v.spacing, [0.2, 0.5, 1.0]);
    let p = write(
        &d,
        "be.volume",
        descriptor(DIMS, "unsigned-short", "endian=big\nbe"),
    );
    assert_eq!(read_volume(&p).unwrap().samples, Samples::U16(words));
    let floats: Vec<u8> = (0..60)
        .flat_map(|i| (i as f32 - 0.5).to_be_bytes())
        .collect();
    write(&d, "f", floats);
    let p = write(&d, "f.volume", descriptor(DIMS, "float-msb", "f"));
    let v = read_volume(&p).unwrap();
    assert_eq!(v.samples.get(0), -0.5);
    assert_eq!(v.samples.get(59), 58.5);
}

#[test]
fn descriptor_errors_name_file_and_line() {
    let d = scratch("desc-bad");
    write(&d, "data", [0u8; 60]);
    let cases: &[(&str, usize, &str)] = &[
        (
            "width=5\nheight=4\ndepth=3\ncolour=red\nvoxeltype=unsigned-char\ndata\n",
            4,
            "unknown key",
        ),
        (
            "width=5\nheight=4\ndepth=3\nvoxeltype=unsigned-int\ndata\n",
            4,
            "unknown voxeltype",
        ),
        (
            "width=5\nheight=four\ndepth=3\nvoxeltype=unsigned-char\ndata\n",
            2,
            "height",
        ),
        (
            "width=5\nheight=4\ndepth=0\nvoxeltype=unsigned-char\ndata\n",
            3,
            "positive",
        ),
        (
            "width=5\nheight=4\ndepth=3\nsizez=big\nvoxeltype=unsigned-char\ndata\n",
            4,
            "sizez",
        ),
        (
            "width=5\nheight=4\nvoxeltype=unsigned-char\ndata\n",
            4,
            "depth",
        ),
        ("width=5\nheight=4\ndepth=3\ndata\n", 4, "voxeltype"),
        (
            "width=5\nheight=4\ndepth=3\nvoxeltype=unsigned-char\n\n# none\n",
            6,
            "no data files",
        ),
        (
            "width=5\nwidth=5\nheight=4\ndepth=3\nvoxeltype=unsigned-char\ndata\n",
            2,
            "twice",
        ),
        (
            "width=5\nheight=4\ndepth=3\nvoxeltype=unsigned-short\nendian=middle\ndata\n",
            5,
            "endian",
        ),
        (
            "width=5\nheight=4\ndepth=3\nvoxeltype=float-msb\nendian=little\ndata\n",
            5,
            "float-msb",
        ),
        (
            "width=5\nheight=4\ndepth=3\nvoxeltype=unsigned-char\nnot-there\n",
            5,
            "no such file",
        ),
    ];
    for (i, (text, line, what)) in cases.iter().enumerate() {
        let p = write(&d, &format!("c{i}.volume"), text);
        expect(&err(&p), &p, Some(*line), what);
    }
    // Binary garbage as a descriptor.
    let p = write(&d, "g.volume", [0u8, 159, 146, 150, 1, 2, 3, 255]);
    expect(&err(&p), &p, Some(1), "not a text");
}

#[test]
fn descriptor_data_shorter_or_longer_than_dims() {
    let d = scratch("desc-len");
    let short = write(&d, "short", [0u8; 59]);
    let p = write(&d, "a.volume", descriptor(DIMS, "unsigned-char", "short"));
    let e = err(&p);
    expect(&e, &short, None, "ends early");
    assert!(e.message.contains("60") && e.message.contains("59"), "{e}");
    let long = write(&d, "long", [0u8; 121]);
    let p = write(&d, "b.volume", descriptor(DIMS, "unsigned-short", "long"));
    let e = err(&p);
    expect(&e, &long, None, "longer");
    assert!(
        e.message.contains("120") && e.message.contains("121"),
        "{e}"
    );
    // Several slabs that together fall short name the last and say so.
    write(&d, "s0", [0u8; 30]);
    let s1 = write(&d, "s1", [0u8; 20]);
    let p = write(&d, "c.volume", descriptor(DIMS, "unsigned-char", "s0\ns1"));
    let e = err(&p);
    expect(&e, &s1, None, "2 data files");
}

#[test]
fn dims_too_large_never_allocate() {
    let d = scratch("huge");
    write(&d, "data", [0u8; 60]);
    let p = write(
        &d,
        "a.volume",
        descriptor(
            "width=4294967296\nheight=4294967296\ndepth=4294967296",
            "unsigned-char",
            "data",
        ),
    );
    expect(&err(&p), &p, None, "too large");
    // Large but countable: refused from the file's length, before reserving.
    let p = write(
        &d,
        "b.volume",
        descriptor(
            "width=100000\nheight=100000\ndepth=100000",
            "float-msb",
            "data",
        ),
    );
    expect(&err(&p), &d.join("data"), None, "ends early");
    let p = write(
        &d,
        "c.nrrd",
        b"NRRD0004\ntype: float\ndimension: 3\nsizes: 100000 100000 100000\nendian: little\nencoding: gzip\n\n\x1f\x8b",
    );
    expect(&err(&p), &p, None, "ends early");
    let p = write(
        &d,
        "d.nrrd",
        "NRRD0004\ntype: float\ndimension: 3\nsizes: 100000 100000 100000\nendian: little\nencoding: raw\n\nxx",
    );
    expect(&err(&p), &p, None, "ends early");
    let vti = std::fs::read_to_string(fixtures().join("vti/int16_binary_zlib.vti")).unwrap();
    let p = write(
        &d,
        "e.vti",
        vti.replace(
            "WholeExtent=\"0 4 0 3 0 2\"",
            "WholeExtent=\"0 99999 0 99999 0 99999\"",
        )
        .replace(
            "Extent=\"0 4 0 3 0 2\"",
            "Extent=\"0 99999 0 99999 0 99999\"",
        ),
    );
    err(&p);
    let mut nii = std::fs::read(fixtures().join("nifti/int16.nii")).unwrap();
    for k in 1..=3 {
        nii[40 + 2 * k..42 + 2 * k].copy_from_slice(&32767i16.to_le_bytes());
    }
    let p = write(&d, "f.nii", &nii);
    expect(&err(&p), &p, None, "ends early");
    let p = write(&d, "g_100000x100000x100000_float64.raw", [0u8; 8]);
    expect(&err(&p), &p, None, "ends early");
}

#[test]
fn nrrd_errors() {
    let d = scratch("nrrd-bad");
    let head = |fields: &str| format!("NRRD0004\n{fields}\n");
    let ok = "type: int16\ndimension: 3\nsizes: 5 4 3\nendian: little\nencoding: raw";
    let cases: &[(String, usize, &str)] = &[
        (head(&ok.replace("int16", "int64")), 2, "type"),
        (head(&ok.replace("5 4 3", "5 x 3")), 4, "sizes"),
        (head(&ok.replace("5 4 3", "5 4")), 4, "2 values"),
        (
            head(
                &ok.replace("dimension: 3", "dimension: 2")
                    .replace("5 4 3", "5 4"),
            ),
            3,
            "3-D",
        ),
        (head(&ok.replace("sizes: 5 4 3\n", "")), 5, "sizes"),
        (head(&ok.replace("endian: little\n", "")), 5, "endian"),
        (head(&ok.replace("raw", "bzip2")), 6, "encoding"),
        (head(&format!("{ok}\nspacings: 1 0 1")), 7, "spacings"),
        (
            head(&format!("{ok}\nspace directions: (1,0,0) (0,1,0) (0,0,q)")),
            7,
            "space directions",
        ),
        (
            head(&format!("{ok}\nthis is not a field")),
            7,
            "not a NRRD field",
        ),
        (head(&format!("{ok}\ntype: uint8")), 7, "twice"),
        (head(&format!("{ok}\ndata file: LIST")), 7, "LIST"),
    ];
    for (i, (text, line, what)) in cases.iter().enumerate() {
        let p = write(&d, &format!("c{i}.nhdr"), text);
        expect(&err(&p), &p, Some(*line), what);
    }
    // Garbage: no magic, then binary bytes inside a header.
    let p = write(&d, "g.nrrd", [0x89u8, b'P', b'N', b'G', 0, 0, 1, 2]);
    expect(&err(&p), &p, Some(1), "not a NRRD file");
    let p = write(&d, "h.nrrd", b"NRRD0004\ntype: int16\n\x00\x01\x02\xff\n\n");
    expect(&err(&p), &p, Some(3), "not a text");
    // Attached data one byte short, one byte long.
    let hdr = format!("NRRD0004\n{ok}\n\n");
    let p = write(&d, "short.nrrd", [hdr.as_bytes(), &[0u8; 119]].concat());
    let e = err(&p);
    expect(&e, &p, None, "ends early");
    assert!(
        e.message.contains("120") && e.message.contains("119"),
        "{e}"
    );
    let p = write(&d, "long.nrrd", [hdr.as_bytes(), &[0u8; 121]].concat());
    expect(&err(&p), &p, None, "longer");
    // A detached data file that is missing or short is named itself.
    let p = write(&d, "det.nhdr", head(&format!("{ok}\ndata file: gone.raw")));
    expect(&err(&p), &d.join("gone.raw"), None, "no such file");
    let raw = write(&d, "part.raw", [0u8; 100]);
    let p = write(&d, "det2.nhdr", head(&format!("{ok}\ndata file: part.raw")));
    expect(&err(&p), &raw, None, "ends early");
    // A byte skip past the data.
    let raw = write(&d, "skip.raw", [0u8; 120]);
    let p = write(
        &d,
        "det3.nhdr",
        head(&format!("{ok}\nbyte skip: 8\ndata file: skip.raw")),
    );
    expect(&err(&p), &raw, None, "ends early");
    // byte skip and line skip that fit.
    let mut data = b"junk line\nmore\n".to_vec();
    data.extend([7u8; 4]);
    data.extend((0..60i16).flat_map(|v| v.to_le_bytes()));
    write(&d, "skip2.raw", data);
    let p = write(
        &d,
        "det4.nhdr",
        head(&format!(
            "{ok}\nline skip: 2\nbyte skip: 4\ndata file: skip2.raw"
        )),
    );
    assert_eq!(
        read_volume(&p).unwrap().samples,
        Samples::I16((0..60).collect())
    );
    // A leading axis of size 1 is one component per voxel.
    write(
        &d,
        "dim4.nhdr",
        head(&format!(
            "{}\nspacings: nan 0.5 1 2\ndata file: tail.raw\nbyte skip: -1",
            ok.replace("dimension: 3", "dimension: 4")
                .replace("5 4 3", "1 5 4 3")
        )),
    );
    let mut data = vec![9u8; 13];
    data.extend((0..60i16).flat_map(|v| v.to_le_bytes()));
    write(&d, "tail.raw", data);
    let p = write(
        &d,
        "det5.nhdr",
        head(&format!("{ok}\nbyte skip: -1\ndatafile: tail.raw")),
    );
    assert_eq!(
        read_volume(&p).unwrap().samples,
        Samples::I16((0..60).collect())
    );
}

/// Cuts `src` at each of `cuts` (bytes from the end) and checks the error.
fn truncated(src: &Path, dir: &Path, cuts: &[usize], file_in_error: Option<&str>, what: &str) {
    let bytes = std::fs::read(src).unwrap();
    let name = src.file_name().unwrap().to_str().unwrap();
    for &cut in cuts {
        let p = write(dir, name, &bytes[..bytes.len() - cut]);
        let e = err(&p);
        let named = file_in_error.map_or(p.clone(), |f| dir.join(f));
        expect(&e, &named, None, what);
    }
}

#[test]
fn truncated_gzip_and_zlib_streams() {
    let d = scratch("trunc");
    // pynrrd's gzip NRRD and a detached .raw.gz: cut in the deflate data
    // and in the 8-byte trailer.
    truncated(
        &fixtures().join("nrrd/int16_gzip_be.nrrd"),
        &d,
        &[1, 4, 8, 20, 60],
        None,
        "truncated gzip stream",
    );
    std::fs::copy(
        fixtures().join("nrrd/float32_detached_gz.nhdr"),
        d.join("float32_detached_gz.nhdr"),
    )
    .unwrap();
    let gz = std::fs::read(fixtures().join("nrrd/float32_detached_gz.raw.gz")).unwrap();
    write(&d, "float32_detached_gz.raw.gz", &gz[..gz.len() / 2]);
    let e = err(&d.join("float32_detached_gz.nhdr"));
    expect(
        &e,
        &d.join("float32_detached_gz.raw.gz"),
        None,
        "truncated gzip stream",
    );
    truncated(
        &fixtures().join("nifti/uint16.nii.gz"),
        &d,
        &[3, 10, 40],
        None,
        "truncated gzip stream",
    );
    truncated(
        &fixtures().join("metaimage/int16_zlib.mha"),
        &d,
        &[2, 30],
        None,
        "truncated zlib stream",
    );
    // A .vti whose appended zlib blocks are cut short.
    let vti = std::fs::read(fixtures().join("vti/int16_appended_raw_zlib64_blocks.vti")).unwrap();
    let end = vti.len() - "\n  </AppendedData>\n</VTKFile>\n".len();
    assert_eq!(&vti[end..end + 3], b"\n  ");
    for cut in [1, 10] {
        let p = write(&d, "cut.vti", &vti[..end - cut]);
        let e = err(&p);
        assert!(e.message.contains("truncated"), "{e}");
        assert_eq!(e.path, p);
    }
    // And one cut inside a block of its base64 twin.
    let b64 = std::fs::read_to_string(fixtures().join("vti/int16_binary_zlib.vti")).unwrap();
    let start = b64.find("format=\"binary\"").unwrap();
    let text0 = start + b64[start..].find('>').unwrap() + 1;
    let text1 = text0 + b64[text0..].find('<').unwrap();
    let data = b64[text0..text1].trim();
    let cut = &data[..data.len() - 8];
    let p = write(&d, "cut64.vti", b64.replacen(data, cut, 1));
    let e = err(&p);
    assert!(
        e.message.contains("truncated") || e.message.contains("ends early"),
        "{e}"
    );
}

#[test]
fn metaimage_errors() {
    let d = scratch("mhd-bad");
    write(&d, "v.raw", [0u8; 120]);
    let ok = "ObjectType = Image\nNDims = 3\nDimSize = 5 4 3\nElementType = MET_SHORT\nElementDataFile = v.raw\n";
    let cases: &[(String, usize, &str)] = &[
        (ok.replace("MET_SHORT", "MET_LONG_LONG"), 4, "ElementType"),
        (ok.replace("5 4 3", "5 four 3"), 3, "DimSize"),
        (ok.replace("5 4 3", "5 4"), 3, "3 values"),
        (ok.replace("NDims = 3", "NDims = 2"), 2, "3-D"),
        (ok.replace("NDims = 3\n", ""), 4, "NDims"),
        (
            ok.replace(
                "ObjectType = Image\n",
                "ObjectType = Image\nno equals sign\n",
            ),
            2,
            "Key = Value",
        ),
        (
            ok.replace("ElementDataFile = v.raw\n", ""),
            4,
            "ElementDataFile",
        ),
        (format!("ElementSpacing = 1 0 1\n{ok}"), 1, "ElementSpacing"),
        (
            format!("BinaryDataByteOrderMSB = maybe\n{ok}"),
            1,
            "neither",
        ),
    ];
    for (i, (text, line, what)) in cases.iter().enumerate() {
        let p = write(&d, &format!("c{i}.mhd"), text);
        expect(&err(&p), &p, Some(*line), what);
    }
    let p = write(&d, "g.mha", [0u8, 1, 2, 3, 200, 201, b'\n', 7]);
    expect(&err(&p), &p, Some(1), "not a text");
    let raw = write(&d, "s.raw", [0u8; 119]);
    let p = write(&d, "s.mhd", ok.replace("v.raw", "s.raw"));
    expect(&err(&p), &raw, None, "ends early");
    let p = write(
        &d,
        "l.mha",
        [ok.replace("v.raw", "LOCAL").as_bytes(), &[0u8; 122]].concat(),
    );
    expect(&err(&p), &p, None, "longer");
}

#[test]
fn vti_errors() {
    let d = scratch("vti-bad");
    let src = std::fs::read_to_string(fixtures().join("vti/int16_binary.vti")).unwrap();
    let line_of = |s: &str, pat: &str| 1 + s[..s.find(pat).unwrap()].matches('\n').count();
    let cases: &[(String, &str, &str)] = &[
        (
            src.replace("type=\"Int16\"", "type=\"Int64\""),
            "<DataArray",
            "Int64",
        ),
        (
            src.replace("WholeExtent=\"0 4 0 3 0 2\"", "WholeExtent=\"0 4 0 x 0 2\""),
            "<ImageData",
            "WholeExtent",
        ),
        (
            src.replace("WholeExtent=\"0 4 0 3 0 2\"", "WholeExtent=\"0 4 0 3 2 0\""),
            "<ImageData",
            "empty",
        ),
        (
            src.replace("type=\"ImageData\"", "type=\"PolyData\""),
            "<VTKFile",
            "ImageData",
        ),
        (
            src.replace("header_type=\"UInt32\"", "header_type=\"UInt16\""),
            "<VTKFile",
            "header_type",
        ),
        (
            src.replace("format=\"binary\"", "format=\"hex\""),
            "<DataArray",
            "format",
        ),
        (
            src.replace("Extent=\"0 4 0 3 0 2\">", "Extent=\"0 4 0 3 0 1\">"),
            "<Piece",
            "differs",
        ),
        (
            src.replace("Name=\"density\"", "Name=density"),
            "<DataArray",
            "not quoted",
        ),
        (
            src.replace("<DataArray", "<DataArray NumberOfComponents=\"3\""),
            "<DataArray",
            "scalars",
        ),
        (
            src.replace("byte_order=\"LittleEndian\"", "byte_order=\"Middle\""),
            "<VTKFile",
            "byte_order",
        ),
        (
            src.replace("<VTKFile", "<VTKFile compressor=\"vtkLZ4DataCompressor\""),
            "<VTKFile",
            "compressor",
        ),
    ];
    for (i, (text, tag, what)) in cases.iter().enumerate() {
        let p = write(&d, &format!("c{i}.vti"), text);
        expect(&err(&p), &p, Some(line_of(text, tag)), what);
    }
    // No data where the header says: wrong byte count, bad base64.
    let start = src.find("format=\"binary\"").unwrap();
    let text0 = start + src[start..].find('>').unwrap() + 1;
    let text1 = text0 + src[text0..].find('<').unwrap();
    let data = src[text0..text1].trim();
    let p = write(
        &d,
        "b64.vti",
        src.replacen(data, &format!("{}!{}", &data[..8], &data[9..]), 1),
    );
    expect(&err(&p), &p, None, "base64");
    let p = write(
        &d,
        "count.vti",
        src.replacen(data, &format!("eQAAAL{}", &data[6..]), 1),
    );
    expect(&err(&p), &p, None, "holds 121 bytes");
    // Garbage, and markup with no VTKFile.
    let p = write(&d, "g.vti", [0xffu8, 0xd8, 0xff, 0xe0, 0, 16]);
    expect(&err(&p), &p, Some(1), "not a VTK XML file");
    let p = write(&d, "h.vti", "<html><body>hi</body></html>");
    expect(&err(&p), &p, None, "VTKFile");
    let p = write(
        &d,
        "i.vti",
        "<VTKFile type=\"ImageData\"\n  <ImageData WholeExtent=\"0",
    );
    expect(&err(&p), &p, None, "");
    // Appended data cut inside the uncompressed payload.
    let raw = std::fs::read(fixtures().join("vti/int16_appended_raw.vti")).unwrap();
    let app = raw.windows(13).position(|w| w == b"<AppendedData").unwrap();
    let us = app + raw[app..].iter().position(|&b| b == b'_').unwrap();
    let p = write(&d, "cut.vti", &raw[..us + 50]);
    expect(&err(&p), &p, None, "ends early");
}

#[test]
fn nifti_errors() {
    let d = scratch("nii-bad");
    let src = std::fs::read(fixtures().join("nifti/int16.nii")).unwrap();
    let p = write(&d, "g.nii", [7u8; 400]);
    expect(&err(&p), &p, None, "sizeof_hdr");
    let p = write(&d, "tiny.nii", [0u8; 20]);
    expect(&err(&p), &p, None, "348");
    let mut b = src.clone();
    b[70..72].copy_from_slice(&32i16.to_le_bytes());
    let p = write(&d, "complex.nii", &b);
    expect(&err(&p), &p, None, "complex64");
    let mut b = src.clone();
    b[344..348].copy_from_slice(b"ni1\0");
    let p = write(&d, "pair.nii", &b);
    expect(&err(&p), &p, None, ".hdr/.img");
    let mut b = src.clone();
    b[48..50].copy_from_slice(&2i16.to_le_bytes());
    b[40..42].copy_from_slice(&4i16.to_le_bytes());
    let p = write(&d, "4d.nii", &b);
    expect(&err(&p), &p, None, "dim[4]");
    let mut b = src.clone();
    b[108..112].copy_from_slice(&100.0f32.to_le_bytes());
    let p = write(&d, "vox.nii", &b);
    expect(&err(&p), &p, None, "vox_offset");
    let p = write(&d, "short.nii", &src[..src.len() - 1]);
    expect(&err(&p), &p, None, "ends early");
    let p = write(&d, "long.nii", [&src[..], &[0]].concat());
    expect(&err(&p), &p, None, "longer");
    let p = write(&d, "notgz.nii.gz", &src);
    expect(&err(&p), &p, None, "gzip");
    // Validated as the other formats are: a 2-D image, and a zero, NaN or
    // infinite pixdim (each was read, with a spacing of 1).
    let mut b = src.clone();
    b[40..42].copy_from_slice(&2i16.to_le_bytes());
    let p = write(&d, "2d.nii", &b);
    expect(&err(&p), &p, None, "only 3-D");
    for (k, v) in [(1, 0.0f32), (2, f32::NAN), (3, f32::INFINITY)] {
        let mut b = src.clone();
        b[76 + 4 * k..80 + 4 * k].copy_from_slice(&v.to_le_bytes());
        let p = write(&d, &format!("pixdim{k}.nii"), &b);
        expect(&err(&p), &p, None, &format!("pixdim[{k}]"));
    }
}

/// A spacing that makes the physical size infinite is an error, not an
/// empty picture; a huge but finite direction vector is read as such.
#[test]
fn spacings_that_overflow_are_errors_and_huge_directions_are_measured() {
    let d = scratch("nrrd-huge");
    let raw = [0u8; 5 * 4 * 3];
    let head = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 5 4 3\nencoding: raw\n";
    let p = write(
        &d,
        "inf.nrrd",
        [format!("{head}spacings: 1e308 1 1\n\n").as_bytes(), &raw].concat(),
    );
    expect(&err(&p), &p, None, "positive finite");
    assert!(tvr_volume::read_header(&p).is_err());
    let p = write(
        &d,
        "big.nrrd",
        [
            format!(
                "{head}space dimension: 3\nspace directions: (1e200,1e200,0) (0,1,0) (0,0,1)\n\n"
            )
            .as_bytes(),
            &raw,
        ]
        .concat(),
    );
    // Its norm, 1.41e200, times 5 voxels is finite: the volume reads, as
    // a very flat box.
    let v = read_volume(&p).unwrap();
    assert!(
        (v.spacing[0] / 1.414213562e200 - 1.0).abs() < 1e-6,
        "{:?}",
        v.spacing
    );
}

#[test]
fn raw_errors() {
    let d = scratch("raw-bad");
    let p = write(&d, "a_5x4x3_int16.raw", [0u8; 119]);
    expect(&err(&p), &p, None, "ends early");
    let p = write(&d, "a_5x4x3_uint8.raw", [0u8; 61]);
    expect(&err(&p), &p, None, "longer");
    let p = write(&d, "a_5x4x0_uint8.raw", [0u8; 1]);
    expect(&err(&p), &p, None, "zero");
    let p = write(&d, "a_5x4x3_uint64.raw", [0u8; 480]);
    expect(&err(&p), &p, None, "name_WxHxD_type.raw");
}

/// Every fixture cut at many lengths and with bytes flipped: each read ends
/// (a watchdog fails the test if it does not), returns a volume or an
/// error naming a file, and never panics.
#[test]
fn truncations_and_flipped_bytes_never_panic_or_hang() {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let r = std::panic::catch_unwind(sweep);
        let _ = tx.send(r.map_err(|p| {
            p.downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default()
        }));
    });
    match rx.recv_timeout(Duration::from_secs(300)) {
        Ok(Ok(n)) => eprintln!("{n} damaged files read"),
        Ok(Err(msg)) => panic!("a read panicked: {msg}"),
        Err(_) => panic!("the sweep did not finish in 300 s: a read hangs"),
    }
}

fn sweep() -> usize {
    let d = scratch("sweep");
    let opts = ReadOptions { progress: false };
    let mut count = 0;
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut rand = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed
    };
    for sub in ["nrrd", "nifti", "vti", "metaimage", "raw"] {
        let src = fixtures().join(sub);
        let dst = d.join(sub);
        std::fs::create_dir_all(&dst).unwrap();
        let mut names: Vec<String> = std::fs::read_dir(&src)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        names.sort();
        for n in &names {
            std::fs::copy(src.join(n), dst.join(n)).unwrap();
        }
        for n in &names {
            let original = std::fs::read(src.join(n)).unwrap();
            let stem = n.split('.').next().unwrap();
            // The files a damaged `n` can affect: itself as a header, or the
            // headers that name it as their data.
            let readers: Vec<PathBuf> = names
                .iter()
                .filter(|m| {
                    tvr_volume::Format::from_path(Path::new(m)).is_some()
                        && (m.as_str() == n || m.split('.').next() == Some(stem))
                })
                .map(|m| dst.join(m))
                .collect();
            let len = original.len();
            let mut variants: Vec<Vec<u8>> = Vec::new();
            let step = (len / 60).max(1);
            for cut in (0..len.min(420)).chain((420..len).step_by(step)) {
                variants.push(original[..cut].to_vec());
            }
            for _ in 0..60 {
                let mut b = original.clone();
                let at = (rand() % len as u64) as usize;
                b[at] = match rand() % 4 {
                    0 => b[at] ^ 0xff,
                    1 => b'9',
                    2 => b' ',
                    _ => rand() as u8,
                };
                variants.push(b);
            }
            for v in variants {
                std::fs::write(dst.join(n), &v).unwrap();
                for r in &readers {
                    count += 1;
                    if let Err(e) = read_volume_with(r, &opts) {
                        assert!(e.path.starts_with(&d), "{e}");
                        assert!(!e.message.is_empty());
                    }
                }
            }
            std::fs::write(dst.join(n), &original).unwrap();
        }
    }
    let _ = std::fs::remove_dir_all(&d);
    count
}
