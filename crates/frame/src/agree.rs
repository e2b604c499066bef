//! What every rank must agree on before a frame, computed over the
//! [`Comm`] transport: the whole volume's min and max (so every rank
//! normalises alike) and sums such as the density histogram.

use tvr_composite::{from_bytes, to_bytes, Comm};

/// The smallest `lo` and largest `hi` over all ranks. Collective.
pub fn all_min_max(comm: &dyn Comm, lo: f64, hi: f64) -> (f64, f64) {
    comm.all_gather(to_bytes(&[lo, hi]))
        .iter()
        .map(|b| from_bytes::<f64>(b).expect("two floats from every rank"))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v[0]), b.max(v[1]))
        })
}

/// Elementwise sum over all ranks, in place. Collective.
pub fn all_sum(comm: &dyn Comm, v: &mut [u64]) {
    let all = comm.all_gather(to_bytes(v));
    v.fill(0);
    for b in all {
        let w: Vec<u64> = from_bytes(&b).expect("counts from every rank");
        v.iter_mut().zip(w).for_each(|(a, b)| *a += b);
    }
}

/// Every rank's `v` on every rank, indexed by rank. Collective.
pub fn all_gather_f64(comm: &dyn Comm, v: &[f64]) -> Vec<Vec<f64>> {
    comm.all_gather(to_bytes(v))
        .iter()
        .map(|b| from_bytes(b).expect("floats from every rank"))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use tvr_composite::ThreadComm;

    #[test]
    fn ranks_agree_on_min_max_and_sums() {
        let got = std::thread::scope(|s| {
            let hs: Vec<_> = ThreadComm::group(3)
                .into_iter()
                .map(|c| {
                    s.spawn(move || {
                        let r = c.rank() as f64;
                        let mm = all_min_max(&c, 10.0 - r, 20.0 + 3.0 * r);
                        let mut h = vec![c.rank() as u64 + 1, 7];
                        all_sum(&c, &mut h);
                        let g = all_gather_f64(&c, &[r; 2]);
                        (mm, h, g)
                    })
                })
                .collect();
            hs.into_iter()
                .map(|h| h.join().unwrap())
                .collect::<Vec<_>>()
        });
        for (mm, h, g) in got {
            assert_eq!(mm, (8.0, 26.0));
            assert_eq!(h, vec![6, 21]);
            assert_eq!(g, vec![vec![0.0; 2], vec![1.0; 2], vec![2.0; 2]]);
        }
    }
}
