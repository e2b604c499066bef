#!/usr/bin/env bash
# The figures of docs/performance.md ("The goals and where they stand") on
# this machine, as a Markdown table: for each of the three scenes, one
# `tvr bench SCENE --frames N --json --ceiling` (all cores, one rank,
# 512 × 512), then its median frame time with the min–max spread, frames
# per second, evaluated samples per second and per frame, the fraction of
# the sampling ceiling (in cache / from memory), the ceiling itself and
# the frame rate it bounds (`ceiling_fps`).
#
#   scripts/perf/perf-table.sh [FRAMES]      (default 20 frames per scene)
#
# TVR names the binary (default target/release/tvr, built if missing) and
# TVR_DATA the data folder (default ../shared/data beside the clone).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
tvr=${TVR:-$root/target/release/tvr}
data=${TVR_DATA:-$root/../shared/data}
frames=${1:-20}
[[ "$frames" =~ ^[1-9][0-9]*$ ]] || { echo "perf-table.sh: FRAMES must be a positive integer, not '$frames'" >&2; exit 2; }
[ -x "$tvr" ] || (cd "$root" && cargo build --release -p tvr)

rows=(
    "seed_format/cthead/cthead.cfg|$data/seed_format/cthead/cthead.cfg|"
    "visible_human_female_ct_head/vhf.cfg|$data/visible_human_female_ct_head/vhf.cfg|"
    "synthetic:416x416x247|synthetic:416x416x247|--slices 600"
)
echo "| scene | slices | light buffer | ms / frame | fps | samples/s | samples a frame | of ceiling (cache / memory) | ceiling (M/s, cache / memory) | \`ceiling_fps\` |"
echo "|---|---|---|---|---|---|---|---|---|---|"
for row in "${rows[@]}"; do
    IFS='|' read -r name scene extra <<<"$row"
    # shellcheck disable=SC2086
    json=$("$tvr" bench "$scene" --frames "$frames" --json --ceiling $extra)
    NAME="$name" python3 -c '
import json, os, sys
j = json.loads(sys.stdin.read())
print("| `%s` | %d | %d² | %.1f [%.1f–%.1f] | %.2f | %.1f M | %.2f M | %.1f %% / %.1f %% | %.0f / %.0f | %.2f |" % (
    os.environ["NAME"], j["slices"], j["shadow_res"], j["ms_per_frame"], j["ms_min"], j["ms_max"],
    j["fps"], j["samples_per_second"] / 1e6, j["samples_per_frame"] / 1e6,
    100 * j["fraction_of_ceiling_in_cache"], 100 * j["fraction_of_ceiling_in_memory"],
    j["ceiling_in_cache_samples_per_second"] / 1e6, j["ceiling_in_memory_samples_per_second"] / 1e6,
    j["ceiling_fps"]))
' <<<"$json"
done
echo
# The kernels and the CPU, from the last scene's run (all ran alike).
python3 -c 'import json, sys; j = json.loads(sys.stdin.read()); print("(%d cores, %d frames a scene, %s kernels on %s)" % (int(sys.argv[1]), j["frames"], j["kernels"], j["cpu"]))' "$(nproc)" <<<"$json"
