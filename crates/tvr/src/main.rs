//! `tvr`, the translucentvr command line: a thin binary. It parses the
//! command ([`cli`]), starts the ranks of this run ([`world`]: the MPI
//! world under `mpirun`/`srun`, else one local rank), and hands the command
//! to its module (`render`, `bench`, `info`, `serve`, `demo`), each of
//! which renders through the one distributed frame of `tvr-frame`.

mod bench;
mod cli;
mod demo;
mod info;
mod render;
mod serve;
mod start;
mod world;

use clap::Parser;
use cli::{Cli, Command};
use std::process::ExitCode;
use tvr_composite::Comm;
use tvr_error::Result;
use world::World;

fn main() -> ExitCode {
    keep_freed_memory();
    let cli = Cli::parse();
    let world = World::new();
    let comm = world.comm();
    match run(cli.command, comm) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if comm.size() > 1 => {
            // One rank's failure ends the whole job, naming the rank.
            eprintln!("tvr: rank {} of {}: error: {e}", comm.rank(), comm.size());
            comm.abort(1)
        }
        Err(e) => {
            eprintln!("tvr: error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(cmd: Command, comm: &dyn Comm) -> Result<()> {
    match cmd {
        Command::Render {
            scene,
            output,
            orbit,
            flags,
        } => render::run(&scene, &output, orbit, &flags, comm),
        Command::Info { volume, json } if comm.rank() == 0 => info::run(&volume, json),
        Command::Info { .. } => Ok(()),
        Command::Bench {
            scene,
            frames,
            json,
            ceiling,
            flags,
        } => bench::run(&scene, frames, json, ceiling, &flags, comm),
        Command::Demo { output, flags } => demo::run(&output, &flags, comm),
        Command::Serve {
            scene,
            port,
            bind,
            flags,
        } => serve::run(&scene, &flags, port, bind, comm),
    }
}

/// Every frame allocates and frees the same few large buffers (the eye
/// buffer, the ring of light buffers, the image, spans). Above glibc's mmap
/// threshold each is mapped when allocated and unmapped when freed, so
/// every frame faults its pages in and clears them again: 16 000 page
/// faults a CT-head frame, and 0.84–0.92 of the time once they went. And
/// setting any of these thresholds turns off glibc's own raising of the
/// mmap threshold, so both are set: buffers up to 16 MiB (a 512² eye
/// buffer is 8 MiB) come from the heap, and freed memory stays there for
/// the next frame. Larger buffers (a volume's densities and bricks) are
/// still mapped: with a 1 GiB threshold a 1-rank Visible Human frame
/// peaked at 582 MB instead of 465 MB, and at 32 MiB the 4-rank `objdiv`
/// frame's peak per rank rose from 0.35 to 0.41 of one rank's, past the
/// test's 0.4.
fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only tunes the allocator's thresholds, before any
    // thread starts.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 16 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
    }
}
