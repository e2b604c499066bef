#!/usr/bin/env bash
# Compares two builds of tvr on one scene, for a machine too noisy to trust
# one run of each (docs/performance.md, "How to measure").
#
#   scripts/perf/bench-compare.sh [-r ROUNDS] [-f FRAMES] TVR_A TVR_B SCENE [FLAGS...]
#
# Two ways, each printing the median over rounds of B's time over A's, for
# the frames' median and for their minimum (the minimum frame is the
# steadier figure: load on the host only ever adds time):
#   alternating: `tvr bench` of A, then of B, on all cores, ROUNDS times;
#   paired:      A and B at the same time, one thread each on its own core
#                (taskset), then the cores swapped, so that both see the same
#                load. Needs two cores.
set -euo pipefail
rounds=8
frames=10
while getopts "r:f:" o; do
    case $o in
    r) rounds=$OPTARG ;;
    f) frames=$OPTARG ;;
    *) echo "usage: $0 [-r ROUNDS] [-f FRAMES] TVR_A TVR_B SCENE [FLAGS...]" >&2; exit 2 ;;
    esac
done
shift $((OPTIND - 1))
if [ $# -lt 3 ]; then
    echo "usage: $0 [-r ROUNDS] [-f FRAMES] TVR_A TVR_B SCENE [FLAGS...]" >&2
    exit 2
fi
a=$1 b=$2 scene=$3
shift 3
for t in "$a" "$b"; do
    [ -x "$t" ] || { echo "$0: $t: not an executable" >&2; exit 2; }
done
# Copies, so that a rebuild during the comparison changes neither.
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cp "$a" "$tmp/a" && cp "$b" "$tmp/b"

# "median min" of one `tvr bench --json` run.
bench() {
    local out
    out=$("$@" 2>"$tmp/err") || { echo "$0: $* failed:" >&2; cat "$tmp/err" >&2; exit 1; }
    local med min
    med=$(sed -n 's/^ *"ms_per_frame": \([0-9.e+-]*\),\{0,1\}$/\1/p' <<<"$out")
    min=$(sed -n 's/^ *"ms_min": \([0-9.e+-]*\),\{0,1\}$/\1/p' <<<"$out")
    [ -n "$med" ] && [ -n "$min" ] || { echo "$0: no timing in the output of $*" >&2; exit 1; }
    echo "$med $min"
}

# Reads lines "a_med a_min b_med b_min"; prints the medians and the ratios.
report() {
    awk -v name="$1" '
    function median(v, n,   i, j, t) {
        for (i = 2; i <= n; i++) for (j = i; j > 1 && v[j - 1] > v[j]; j--) { t = v[j]; v[j] = v[j - 1]; v[j - 1] = t }
        return n % 2 ? v[(n + 1) / 2] : (v[n / 2] + v[n / 2 + 1]) / 2
    }
    { n++; am[n] = $1; bm[n] = $3; rm[n] = $3 / $1; rn[n] = $4 / $2 }
    END {
        printf "%-12s A %.1f ms, B %.1f ms (medians); B/A: %.3f of the medians, %.3f of the minima (%d rounds)\n",
            name, median(am, n), median(bm, n), median(rm, n), median(rn, n), n
    }'
}

for r in $(seq "$rounds"); do
    x=$(bench "$tmp/a" bench "$scene" --frames "$frames" --json "$@") || exit 1
    y=$(bench "$tmp/b" bench "$scene" --frames "$frames" --json "$@") || exit 1
    echo "$x $y" >>"$tmp/alternating"
done
report alternating <"$tmp/alternating"

if [ "$(nproc)" -ge 2 ]; then
    for r in $(seq "$rounds"); do
        if [ $((r % 2)) = 1 ]; then ca=0 cb=1; else ca=1 cb=0; fi
        bench taskset -c $ca "$tmp/a" bench "$scene" --frames "$frames" --json --threads 1 "$@" >"$tmp/pa" &
        pid=$!
        bench taskset -c $cb "$tmp/b" bench "$scene" --frames "$frames" --json --threads 1 "$@" >"$tmp/pb" || exit 1
        wait $pid || exit 1
        echo "$(cat "$tmp/pa") $(cat "$tmp/pb")" >>"$tmp/paired"
    done
    report paired <"$tmp/paired"
fi
