#!/usr/bin/env bash
# Runs every fuzz target of fuzz/ (coverage-guided, libFuzzer with
# AddressSanitizer through cargo fuzz, on the stable toolchain by
# RUSTC_BOOTSTRAP=1) for SECONDS each (default 600), seeded from the
# fixtures and the carried data, under a 2 GiB memory limit and a 10 s
# limit an input. Prints one line a target: executions, coverage (cov/ft
# as libFuzzer counts them), and the crashes, timeouts and out-of-memory
# inputs it kept in fuzz/artifacts/TARGET/ (each of which should become a
# regression test). Installs cargo-fuzz when it is missing.
#
#   scripts/fuzz.sh [SECONDS] [TARGET...]
set -uo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
secs=${1:-600}
shift || true
[ -x "$HOME/.cargo/bin/cargo" ] && export PATH="$HOME/.cargo/bin:$PATH"
command -v cargo-fuzz >/dev/null || cargo install cargo-fuzz >&2 || { echo "fuzz: could not install cargo-fuzz" >&2; exit 1; }
export RUSTC_BOOTSTRAP=1
cd "$root/fuzz"
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(nrrd metaimage vti nifti descriptor seed_config toml_scene curve ws_message)

# seed TARGET FILES...: the corpus starts from these files.
seed() {
    local t=$1
    shift
    mkdir -p "corpus/$t"
    for f in "$@"; do [ -f "$f" ] && cp "$f" "corpus/$t/$(basename "$f")" 2>/dev/null; done
}
fx=$root/fixtures
seed nrrd "$fx"/nrrd/*.nrrd "$fx"/nrrd/*.nhdr "$root"/data/headsq_quarter/headsq_quarter.nhdr
seed metaimage "$fx"/metaimage/*.mha "$fx"/metaimage/*.mhd
seed vti "$fx"/vti/*.vti
seed nifti "$fx"/nifti/*.nii
seed descriptor "$root"/../shared/data/seed_format/*/*.volume
seed seed_config "$root"/../shared/data/seed_format/*/*.cfg
seed curve "$root"/../shared/data/seed_format/*/*.curve
mkdir -p corpus/toml_scene corpus/ws_message corpus/seed_config corpus/curve corpus/descriptor
printf 'volume = "v.nrrd"\n[camera]\nwidth = 64\nazimuth = 30\n[light]\nambient = 0.2\n[render]\nslices = 100\nbackend = "cpu"\n' >corpus/toml_scene/basic.toml
printf 'v.volume\nR.curve\nG.curve\nB.curve\nA.curve\n128\n256\nnot flipped\nobjdiv\n' >corpus/seed_config/basic.cfg
printf '# Alpha\n0 0\n0.5 0.25\n1 1\n' >corpus/curve/basic.curve
printf 'width=5\nheight=4\ndepth=3\nsizex=1\nsizey=1\nsizez=1\nvoxeltype=unsigned-char\nv.raw\n' >corpus/descriptor/basic.volume
printf '{"type":"view","seq":1,"preview":true,"view":{"azimuth":30,"elevation":10,"distance":2.5,"slices":100,"shadow_res":256,"light":[-0.4,0.6,1],"ambient":0,"diffuse":1,"scattering":0,"background":[0,0,0]},"curves":[[[0,1]],[[0,1]],[[0,1]],[[0,0],[1,0.5]]]}' >corpus/ws_message/view.json
printf '{"type":"save"}' >corpus/ws_message/save.json

cargo fuzz build --release >&2 || { echo "fuzz: the targets do not build" >&2; exit 1; }
status=0
printf '%-12s %12s %8s %8s %7s %8s %5s\n' target executions cov ft crashes timeouts oom
for t in "${targets[@]}"; do
    log=$(mktemp)
    mkdir -p "artifacts/$t"
    cargo fuzz run --release "$t" "corpus/$t" -- -max_total_time="$secs" -rss_limit_mb=2048 \
        -timeout=10 -print_final_stats=1 >"$log" 2>&1
    runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1)
    last=$(grep -E '^#[0-9]+' "$log" | tail -1)
    cov=$(sed -n 's/.*cov: \([0-9]*\).*/\1/p' <<<"$last")
    ft=$(sed -n 's/.*ft: \([0-9]*\).*/\1/p' <<<"$last")
    crashes=$(find "artifacts/$t" -name 'crash-*' | wc -l)
    timeouts=$(find "artifacts/$t" -name 'timeout-*' | wc -l)
    oom=$(find "artifacts/$t" -name 'oom-*' | wc -l)
    printf '%-12s %12s %8s %8s %7s %8s %5s\n' "$t" "${runs:-?}" "${cov:-?}" "${ft:-?}" "$crashes" "$timeouts" "$oom"
    [ $((crashes + timeouts + oom)) -eq 0 ] || { status=1; tail -30 "$log" >&2; }
    rm -f "$log"
done
exit $status
