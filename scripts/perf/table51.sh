#!/usr/bin/env bash
# The seed's Table 5.1 on this machine: data set, resolution, frames per
# second at 1, 2 and 3 ranks, with pass-1/2/3 times and bytes sent per frame.
#
#   scripts/perf/table51.sh [FRAMES]        (default 10 frames per run)
#
# Each run is `mpirun -np R --bind-to none tvr bench SCENE --frames N --json`
# (OpenMPI would otherwise bind a lone rank and its threads to one core) at 512 × 512,
# threads per rank = cores / ranks (at least 1). The head and the beetle-size
# volume use halfvecdiv, the Visible Human head and the Human-size volume
# objdiv, as the seed did. The beetle (416×416×247) and the Visible Human
# male (512×512×1877) are not available here: their sizes are rendered with
# the project's synthetic volume (synthetic:WxHxD).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
tvr=${TVR:-$root/target/release/tvr}
data=${TVR_DATA:-$root/../shared/data}
frames=${1:-10}
cores=$(nproc)
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
[ -x "$tvr" ] || (cd "$root" && cargo build --release -p tvr)

rows=(
    "Head (UNC CT head)|$data/seed_format/cthead/cthead.cfg|halfvecdiv|"
    "Beetle size (synthetic)|synthetic:416x416x247|halfvecdiv|--slices 600"
    "Visible Human head|$data/visible_human_female_ct_head/vhf.cfg|objdiv|"
    "Human size (synthetic)|synthetic:512x512x1877|objdiv|--slices 1200"
)
printf '%-26s %-14s %s\n' "data set" "resolution" "1 rank | 2 ranks | 3 ranks (fps; pass 1/2/3 ms; MB sent per frame)"
for row in "${rows[@]}"; do
    IFS='|' read -r name scene decomp extra <<<"$row"
    cells=()
    res=""
    for r in 1 2 3; do
        threads=$(( cores / r )); [ "$threads" -ge 1 ] || threads=1
        # shellcheck disable=SC2086
        json=$(mpirun -np "$r" --oversubscribe --bind-to none "$tvr" bench "$scene" --frames "$frames" --json \
            --decomposition "$decomp" --threads "$threads" $extra 2>/dev/null)
        cell=$(python3 -c '
import json, sys
j = json.loads(sys.stdin.read())
print("%.2f fps; %.0f/%.0f/%.0f ms; %.2f MB" % (j["fps"], j["pass1_ms"], j["pass2_ms"], j["pass3_ms"], j["bytes_sent_per_frame"] / 1e6))
' <<<"$json")
        cells+=("$cell")
        [ -n "$res" ] || res=$(python3 -c 'import json,sys; d=json.loads(sys.stdin.read())["dims"]; print("%dx%dx%d" % tuple(d))' <<<"$json")
    done
    printf '%-26s %-14s %s | %s | %s\n' "$name ($decomp)" "$res" "${cells[0]}" "${cells[1]}" "${cells[2]}"
done
echo "($cores cores: 3 ranks oversubscribe them; 512 x 512, $frames frames each, median)"
