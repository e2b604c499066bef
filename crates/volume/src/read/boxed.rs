//! Reading a box of voxels `[lo, hi)` of a volume: the box as byte ranges
//! of the volume's data, the sink that keeps only the bytes inside it, and
//! the three ways the bytes get there — seeking in uncompressed files,
//! streaming a gzip or zlib stream and keeping what falls inside, and (in
//! `vti`) inflating only the zlib blocks that hold a part of the box.
//!
//! Memory is the box plus fixed buffers, never the whole volume.

use super::files::open_file;
use super::sink::{short, ByteSink, Sink};
use super::streams::{check_drained, read_full, stream_error, Codec, CHUNK};
use super::ReadOptions;
use crate::{FileError, Result, Samples, VoxelType};
use flate2::{Decompress, FlushDecompress, Status};
use std::io::{BufRead, BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// The voxels `[lo, hi)` of a volume of `full` dims with `size`-byte voxels.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Region {
    full: [usize; 3],
    lo: [usize; 3],
    hi: [usize; 3],
    size: usize,
}

impl Region {
    /// The box `[lo, hi)` of a `full`-dims volume of `vt` voxels, or an error
    /// naming `path` when it is empty or reaches outside the dims.
    pub(crate) fn new(
        path: &Path,
        full: [usize; 3],
        lo: [usize; 3],
        hi: [usize; 3],
        vt: VoxelType,
    ) -> Result<Region> {
        crate::voxel_count(full, path)?;
        if (0..3).any(|a| lo[a] >= hi[a] || hi[a] > full[a]) {
            return Err(FileError::new(
                path,
                format!(
                    "the box [{}, {}) x [{}, {}) x [{}, {}) is {} the dims {}x{}x{}",
                    lo[0],
                    hi[0],
                    lo[1],
                    hi[1],
                    lo[2],
                    hi[2],
                    if (0..3).any(|a| lo[a] >= hi[a]) {
                        "empty, not a box of"
                    } else {
                        "not inside"
                    },
                    full[0],
                    full[1],
                    full[2]
                ),
            ));
        }
        Ok(Region {
            full,
            lo,
            hi,
            size: vt.size(),
        })
    }

    /// Voxels of the box along x, y, z.
    pub(crate) fn dims(&self) -> [usize; 3] {
        [
            self.hi[0] - self.lo[0],
            self.hi[1] - self.lo[1],
            self.hi[2] - self.lo[2],
        ]
    }

    /// The byte ranges of the volume's data that hold the box, ascending,
    /// adjacent rows merged.
    fn ranges(&self) -> Ranges {
        Ranges {
            r: *self,
            j: self.lo[1],
            k: self.lo[2],
        }
    }
}

/// The box's rows `(j, k)` in storage order as byte ranges `[start, end)`.
struct Ranges {
    r: Region,
    j: usize,
    k: usize,
}

impl Ranges {
    fn row(&self) -> (u64, u64) {
        let [nx, ny, _] = self.r.full;
        // The full volume's byte count fits in usize (voxel_count checked).
        let base = (self.k * ny + self.j) * nx;
        (
            ((base + self.r.lo[0]) * self.r.size) as u64,
            ((base + self.r.hi[0]) * self.r.size) as u64,
        )
    }

    fn advance(&mut self) {
        self.j += 1;
        if self.j == self.r.hi[1] {
            self.j = self.r.lo[1];
            self.k += 1;
        }
    }
}

impl Iterator for Ranges {
    type Item = (u64, u64);

    fn next(&mut self) -> Option<(u64, u64)> {
        if self.k >= self.r.hi[2] {
            return None;
        }
        let (start, mut end) = self.row();
        self.advance();
        while self.k < self.r.hi[2] {
            let (s, e) = self.row();
            if s != end {
                break;
            }
            end = e;
            self.advance();
        }
        Some((start, end))
    }
}

/// Takes the bytes of a whole volume's data in storage order (all of them,
/// or only those [`BoxSink::next_wanted`] asks for, moving on with
/// [`BoxSink::skip_to`]) and keeps those inside the box, converted to
/// native values. It counts the whole volume's bytes, so its messages give
/// the same figures as the full readers'.
pub(crate) struct BoxSink {
    inner: Sink,
    ranges: Ranges,
    /// The range being filled or next to fill; `pos < cur.1`.
    cur: Option<(u64, u64)>,
    /// Bytes of the whole data passed so far.
    pos: u64,
    /// Bytes of the whole data.
    need: u64,
    what: String,
}

impl BoxSink {
    /// A sink for the box of `region`, stored big-endian when `big`; memory
    /// for the box is reserved here, errors name `path`.
    pub(crate) fn new(
        region: Region,
        vt: VoxelType,
        big: bool,
        path: &Path,
        opts: &ReadOptions,
    ) -> Result<BoxSink> {
        let inner = Sink::new(region.dims(), vt, big, path, opts)?;
        let [nx, ny, nz] = region.full;
        let mut ranges = region.ranges();
        let cur = ranges.next();
        Ok(BoxSink {
            inner,
            ranges,
            cur,
            pos: 0,
            need: (nx * ny * nz * region.size) as u64,
            what: format!("{nx}x{ny}x{nz} {}", vt.name()),
        })
    }

    /// Bytes the whole volume's data take.
    pub(crate) fn need(&self) -> usize {
        self.need as usize
    }

    /// Bytes the box takes.
    pub(crate) fn box_bytes(&self) -> usize {
        self.inner.need()
    }

    /// Bytes of the whole data passed so far.
    pub(crate) fn got(&self) -> usize {
        self.pos as usize
    }

    /// Bytes of the whole data still to come.
    pub(crate) fn remaining(&self) -> usize {
        (self.need - self.pos) as usize
    }

    /// "256x256x113 int16" (the whole volume), for messages.
    pub(crate) fn what(&self) -> String {
        self.what.clone()
    }

    /// The next bytes `[start, end)` of the data that the box needs, at or
    /// after the current position; `None` once the box is complete.
    pub(crate) fn next_wanted(&self) -> Option<(u64, u64)> {
        self.cur.map(|(s, e)| (s.max(self.pos), e))
    }

    /// Whether the box needs any of the bytes `[pos, end)`.
    pub(crate) fn wants_before(&self, end: u64) -> bool {
        self.cur.is_some_and(|(s, _)| s < end)
    }

    /// Moves on to byte `to` of the data without the bytes before it; the
    /// box needs none of them.
    pub(crate) fn skip_to(&mut self, to: u64) {
        let to = to.min(self.need);
        if to > self.pos {
            debug_assert!(!self.wants_before(to), "skipped bytes inside the box");
            self.pos = to;
        }
    }

    /// The box's samples, once the whole data has passed; otherwise the
    /// error for data that end early, naming `path`.
    pub(crate) fn finish(self, path: &Path) -> Result<Samples> {
        if self.pos != self.need {
            return Err(short(path, self.need(), self.got(), &self.what));
        }
        self.inner.finish(path)
    }
}

impl ByteSink for BoxSink {
    /// Bytes at the current position; anything past the data's end is
    /// dropped (callers check lengths).
    fn push(&mut self, data: &[u8]) {
        let mut data = &data[..data.len().min(self.remaining())];
        while !data.is_empty() {
            let Some((s, e)) = self.cur else {
                self.pos += data.len() as u64;
                return;
            };
            if self.pos < s {
                let k = (s - self.pos).min(data.len() as u64) as usize;
                self.pos += k as u64;
                data = &data[k..];
                continue;
            }
            let k = (e - self.pos).min(data.len() as u64) as usize;
            self.inner.push(&data[..k]);
            self.pos += k as u64;
            data = &data[k..];
            if self.pos == e {
                self.cur = self.ranges.next();
            }
        }
    }
}

/// One file's share of uncompressed data: the file, the offset of its first
/// data byte, and how many data bytes it holds. Parts concatenate to the
/// volume's data (a seed descriptor's slabs; one part for every other
/// format).
pub(crate) struct Part {
    pub(crate) file: PathBuf,
    pub(crate) offset: u64,
    pub(crate) len: u64,
}

/// Reads the bytes the box needs from uncompressed `parts`, seeking past
/// the rest (short gaps are read through a buffer). The parts' lengths must
/// have been checked against the dims; a file that is shorter now is an
/// error naming it.
pub(crate) fn read_parts(parts: &[Part], sink: &mut BoxSink) -> Result<()> {
    /// Small enough that a box of a few columns does not read whole slabs
    /// through it, big enough to batch neighbouring rows into one read.
    const BUF: usize = 64 << 10;
    let mut idx = 0;
    let mut part_start = 0u64; // data offset of parts[idx]
    let mut open: Option<(BufReader<std::fs::File>, u64)> = None; // reader, file position
    let mut buf = vec![0u8; CHUNK.min(sink.box_bytes().max(1))];
    while let Some((mut a, b)) = sink.next_wanted() {
        while a < b {
            while idx < parts.len() && a >= part_start + parts[idx].len {
                part_start += parts[idx].len;
                idx += 1;
                open = None;
            }
            let Some(part) = parts.get(idx) else {
                return Err(short(
                    &parts[parts.len() - 1].file,
                    sink.need(),
                    a as usize,
                    &sink.what(),
                ));
            };
            let path = &part.file;
            let end = b.min(part_start + part.len);
            let target = part.offset + (a - part_start);
            let io = |e: std::io::Error| FileError::io(path, &e);
            if open.is_none() {
                let (mut f, _) = open_file(path)?;
                f.seek(SeekFrom::Start(target)).map_err(io)?;
                open = Some((BufReader::with_capacity(BUF, f), target));
            }
            let Some((reader, at)) = open.as_mut() else {
                unreachable!("opened above")
            };
            if *at != target {
                // Ranges ascend, so the jump is forward.
                reader.seek_relative((target - *at) as i64).map_err(io)?;
                *at = target;
            }
            sink.skip_to(a);
            while a < end {
                let want = buf.len().min((end - a) as usize);
                let got = read_full(reader, &mut buf[..want]).map_err(io)?;
                sink.push(&buf[..got]);
                a += got as u64;
                *at += got as u64;
                if got < want {
                    return Err(short(path, sink.need(), a as usize, &sink.what()));
                }
            }
        }
    }
    sink.skip_to(sink.need() as u64);
    Ok(())
}

/// Streams all of `src` (the data, decompressed) through the sink, which
/// keeps the box; then insists that `src` holds nothing more, as the full
/// readers do. Errors name `path`.
pub(crate) fn stream_from(
    src: &mut dyn Read,
    sink: &mut BoxSink,
    path: &Path,
    codec: Codec,
) -> Result<()> {
    let mut buf = vec![0u8; CHUNK.min(sink.remaining().max(1))];
    while sink.remaining() > 0 {
        let want = buf.len().min(sink.remaining());
        let got = read_full(src, &mut buf[..want]).map_err(|e| stream_error(path, codec, &e))?;
        sink.push(&buf[..got]);
        if got < want {
            return Err(short(path, sink.need(), sink.got(), &sink.what()));
        }
    }
    check_drained(src, sink.need(), &sink.what(), path, codec)
}

/// Inflates one zlib stream read from `src` through the sink, chunk by
/// chunk (never the whole input or output in memory); bytes after the
/// stream's end are ignored, as by the full reader. Errors name `path`;
/// `kind` names the stream ("zlib").
pub(crate) fn inflate_stream(
    src: &mut dyn BufRead,
    sink: &mut BoxSink,
    path: &Path,
    kind: &str,
) -> Result<()> {
    let mut d = Decompress::new(true);
    let mut buf = vec![0u8; CHUNK.min(sink.remaining().max(1))];
    loop {
        let input = src.fill_buf().map_err(|e| FileError::io(path, &e))?;
        let eof = input.is_empty();
        let (i, o) = (d.total_in(), d.total_out());
        // At least one byte of room, so a stream that goes on is seen.
        let want = buf.len().min(sink.remaining().max(1));
        let status = d
            .decompress(input, &mut buf[..want], FlushDecompress::None)
            .map_err(|e| FileError::new(path, format!("corrupt {kind} stream: {e}")))?;
        let used = (d.total_in() - i) as usize;
        src.consume(used);
        let n = (d.total_out() - o) as usize;
        if n > sink.remaining() {
            return Err(super::sink::long(path, sink.need(), "more", &sink.what()));
        }
        sink.push(&buf[..n]);
        if status == Status::StreamEnd {
            if sink.remaining() > 0 {
                return Err(short(path, sink.need(), sink.got(), &sink.what()));
            }
            return Ok(());
        }
        if n == 0 && used == 0 {
            return Err(FileError::new(
                path,
                if eof {
                    format!("truncated {kind} stream")
                } else {
                    format!("corrupt {kind} stream: it makes no progress")
                },
            ));
        }
    }
}
