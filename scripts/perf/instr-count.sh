#!/usr/bin/env bash
# Counts the instructions one frame's render pass executes, under
# valgrind's callgrind, for a machine too noisy to time small changes on
# (docs/performance.md, "How to measure"). The count is the same from run
# to run; it is not a time (a gather counts as one instruction), so a
# change that saves instructions must still be timed with
# scripts/perf/bench-compare.sh.
#
#   scripts/perf/instr-count.sh TVR SCENE [FLAGS...]
#
# Prints the instructions of the render pass (`render_pass_on_worker`,
# everything it calls included) and of the eye and light kernels, for the
# orbit's first frame on one thread. Needs valgrind (Debian: `valgrind`);
# about a minute for the CT head.
set -euo pipefail
if [ $# -lt 2 ]; then
    echo "usage: $0 TVR SCENE [FLAGS...]" >&2
    exit 2
fi
command -v valgrind >/dev/null || { echo "$0: valgrind is not installed (apt install valgrind)" >&2; exit 2; }
tvr=$1
shift
out=$(mktemp /tmp/instr-count.XXXXXX)
trap 'rm -f "$out" "$out.vg" "$out.err"' EXIT
if ! valgrind --tool=callgrind --callgrind-out-file="$out" --log-file="$out.vg" \
    "$tvr" bench "$@" --frames 1 --threads 1 >/dev/null 2>"$out.err"; then
    echo "$0: $tvr bench failed under valgrind:" >&2
    cat "$out.err" >&2
    exit 1
fi
# The render pass with all it calls; the kernels' own instructions, which
# callgrind lists per source file of their inlined code, summed.
callgrind_annotate --inclusive=yes --threshold=100 "$out" 2>/dev/null |
    awk '!/=>/ && /passes.rs:tvr_render_cpu::passes::render_pass_on_worker / && !done {
             gsub(",", "", $1); print "render pass   " $1; done = 1 }'
callgrind_annotate --threshold=100 "$out" 2>/dev/null |
    awk '!/=>/ && /simd[0-9]*::eye_block( |$)/ { gsub(",", "", $1); e += $1 }
         !/=>/ && /simd[0-9]*::light_block( |$)/ { gsub(",", "", $1); l += $1 }
         END { printf "eye kernel    %d\nlight kernel  %d\n", e, l }'
