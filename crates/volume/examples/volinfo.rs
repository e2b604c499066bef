//! Reads a volume of any format we take and prints its dims, type, spacing,
//! stored statistics and the read time: `cargo run --release -p tvr-volume
//! --example volinfo -- FILE...`.

use std::path::Path;
use std::time::Instant;

fn main() {
    let mut failed = false;
    for arg in std::env::args().skip(1) {
        let t = Instant::now();
        match tvr_volume::read_volume(Path::new(&arg)) {
            Ok(v) => {
                let read = t.elapsed();
                let st = v.stats();
                println!(
                    "{arg}: {}x{}x{} {} spacing {:?} extent {:?} read in {:.3} s",
                    v.dims[0],
                    v.dims[1],
                    v.dims[2],
                    v.voxel_type().name(),
                    v.spacing,
                    v.extent,
                    read.as_secs_f64()
                );
                match st {
                    Ok(s) => println!("  stored min {} max {} mean {:.6}", s.min, s.max, s.mean),
                    Err(e) => println!("  {e}"),
                }
            }
            Err(e) => {
                eprintln!("{e}");
                failed = true;
            }
        }
    }
    if failed {
        std::process::exit(1);
    }
}
