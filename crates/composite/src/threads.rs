//! An in-process communicator of `n` ranks on `n` threads, over channels:
//! the distributed code runs with several ranks in one test process, next
//! to the real MPI runs.

use crate::Comm;
use std::cell::Cell;
use std::sync::mpsc::{channel, Receiver, Sender};

/// One rank of a [`ThreadComm::group`].
pub struct ThreadComm {
    rank: usize,
    to: Vec<Sender<Vec<u8>>>,
    from: Vec<Receiver<Vec<u8>>>,
    sent: Cell<u64>,
}

impl ThreadComm {
    /// `n` connected ranks; move each to its own thread.
    pub fn group(n: usize) -> Vec<ThreadComm> {
        let mut tx: Vec<Vec<Option<Sender<Vec<u8>>>>> =
            (0..n).map(|_| (0..n).map(|_| None).collect()).collect();
        let mut rx: Vec<Vec<Option<Receiver<Vec<u8>>>>> =
            (0..n).map(|_| (0..n).map(|_| None).collect()).collect();
        for a in 0..n {
            for b in 0..n {
                let (s, r) = channel();
                tx[a][b] = Some(s);
                rx[b][a] = Some(r);
            }
        }
        tx.into_iter()
            .zip(rx)
            .enumerate()
            .map(|(rank, (t, r))| ThreadComm {
                rank,
                to: t.into_iter().map(Option::unwrap).collect(),
                from: r.into_iter().map(Option::unwrap).collect(),
                sent: Cell::new(0),
            })
            .collect()
    }

    fn put(&self, to: usize, m: Vec<u8>) {
        if to != self.rank {
            self.sent.set(self.sent.get() + m.len() as u64);
        }
        self.to[to].send(m).expect("peer rank alive");
    }
}

impl Comm for ThreadComm {
    fn rank(&self) -> usize {
        self.rank
    }
    fn size(&self) -> usize {
        self.to.len()
    }
    fn send(&self, data: &[u8], to: usize) {
        self.put(to, data.to_vec());
    }
    fn recv(&self, from: usize) -> Vec<u8> {
        self.from[from].recv().expect("peer rank alive")
    }
    fn send_recv(&self, data: &[u8], to: usize, from: usize) -> Vec<u8> {
        // Channels buffer, so sending first cannot deadlock.
        self.send(data, to);
        self.recv(from)
    }
    fn exchange(&self, outgoing: Vec<Vec<u8>>) -> Vec<Vec<u8>> {
        for (r, v) in outgoing.into_iter().enumerate() {
            self.put(r, v);
        }
        (0..self.size()).map(|r| self.recv(r)).collect()
    }
    fn barrier(&self) {
        self.exchange(vec![Vec::new(); self.size()]);
    }
    fn abort(&self, code: i32) -> ! {
        panic!(
            "rank {} of {} aborted the group with code {code}",
            self.rank,
            self.size()
        )
    }
    fn take_bytes_sent(&self) -> u64 {
        self.sent.replace(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{composite, exscan_multiply, Compositor, Framelet, Image, Rect};

    /// Framelets of `n` ranks over a 13 × 11 frame, rank r's in a band of
    /// its own, with an arbitrary eye order.
    fn framelets(n: usize) -> Vec<Framelet> {
        (0..n)
            .map(|r| {
                let rect = Rect {
                    x: r % 3,
                    y: (2 * r) % 5,
                    w: 6 + r % 4,
                    h: 5 + r % 3,
                };
                let pixels = (0..rect.area())
                    .map(|i| {
                        let a = 0.1 + 0.8 * (((i * 7 + r * 13) % 17) as f32 / 17.0);
                        [a * 0.5, a * 0.25, a * ((r + 1) as f32 / n as f32), a]
                    })
                    .collect();
                Framelet { rect, pixels }
            })
            .collect()
    }

    fn serial(f: &[Framelet], order: &[usize]) -> Image {
        let mut img = Image::transparent(13, 11);
        for &r in order {
            img.over_framelet_below(&f[r]);
        }
        img
    }

    #[test]
    fn every_compositor_equals_serial_over_for_1_to_6_ranks() {
        for n in 1..=6 {
            let f = framelets(n);
            let order: Vec<usize> = (0..n).map(|i| (i * 5 + 2) % n).collect();
            let mut seen = order.clone();
            seen.sort();
            seen.dedup();
            if seen.len() != n {
                continue; // not a permutation for this n
            }
            let want = serial(&f, &order);
            for algo in [Compositor::Direct, Compositor::RadixK, Compositor::Reduce] {
                let got = std::thread::scope(|s| {
                    let hs: Vec<_> = ThreadComm::group(n)
                        .into_iter()
                        .map(|c| {
                            let (fr, ord) = (f[c.rank()].clone(), order.clone());
                            s.spawn(move || composite(&c, algo, fr, &ord, 13, 11))
                        })
                        .collect();
                    hs.into_iter()
                        .map(|h| h.join().unwrap())
                        .collect::<Vec<_>>()
                });
                let img = got[0].as_ref().expect("rank 0 gets the frame");
                assert!(got[1..].iter().all(Option::is_none));
                for (a, b) in img.pixels.iter().zip(&want.pixels) {
                    for c in 0..4 {
                        assert!((a[c] - b[c]).abs() < 1e-6, "{algo:?} with {n} ranks");
                    }
                }
            }
        }
    }

    #[test]
    fn exscan_multiplies_the_maps_before_each_rank() {
        let n = 4;
        let order = [2usize, 0, 3, 1];
        let got = std::thread::scope(|s| {
            let hs: Vec<_> = ThreadComm::group(n)
                .into_iter()
                .map(|c| {
                    s.spawn(move || {
                        let mut m = vec![0.5 + 0.1 * c.rank() as f32; 3];
                        exscan_multiply(&c, &mut m, &order);
                        m[0]
                    })
                })
                .collect();
            hs.into_iter()
                .map(|h| h.join().unwrap())
                .collect::<Vec<_>>()
        });
        let v = |r: usize| 0.5 + 0.1 * r as f32;
        assert_eq!(got[2], 1.0);
        assert!((got[0] - v(2)).abs() < 1e-6);
        assert!((got[3] - v(2) * v(0)).abs() < 1e-6);
        assert!((got[1] - v(2) * v(0) * v(3)).abs() < 1e-6);
    }
}
