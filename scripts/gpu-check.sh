#!/usr/bin/env bash
# The GPU renderer's device check: one table of frames per second on the
# GPU backend against the CPU backend on the same machine, with the
# difference of one frame, for the seed's CT head and two large synthetic
# volumes at 512² and 1024².
#
#   scripts/gpu-check.sh [--quick] [--tvr PATH] [--data DIR] [--loader DIR]
#
# Runs where nothing can be installed: it uses a tvr binary built elsewhere
# (--tvr, default target/release/tvr) and the machine's Vulkan loader and
# driver, or with --loader DIR the Debian packages carried in DIR (e.g.
# `apt-get download libvulkan1`), unpacked into / first; where the NVIDIA
# driver's ICD file is at /usr/local/nvidia/share/vulkan/icd.d/, it is
# named in VK_DRIVER_FILES unless that is set. --data is the
# folder holding seed_format/cthead (default $TVR_DATA, else ../shared/data;
# the row is left out without it). --quick: small volumes and images, few
# frames, the same code path (what the tests run on lavapipe). Needs
# python3 (standard library only) to read the JSON and .npy files.
set -uo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
quick=0
tvr=$root/target/release/tvr
data=${TVR_DATA:-$root/../shared/data}
loader=
while [ $# -gt 0 ]; do
    case $1 in
        --quick) quick=1 ;;
        --tvr) tvr=$2; shift ;;
        --data) data=$2; shift ;;
        --loader) loader=$2; shift ;;
        *) echo "usage: gpu-check.sh [--quick] [--tvr PATH] [--data DIR] [--loader DIR]" >&2; exit 2 ;;
    esac
    shift
done
if [ -n "$loader" ]; then
    for f in "$loader"/*.deb; do [ -f "$f" ] && dpkg -x "$f" /; done
    ldconfig 2>/dev/null || true
fi
nv=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
[ -z "${VK_DRIVER_FILES:-}" ] && [ -f "$nv" ] && export VK_DRIVER_FILES=$nv
[ -x "$tvr" ] || { echo "gpu-check: no tvr binary at $tvr (build it: cargo build --release -p tvr)" >&2; exit 2; }
command -v python3 >/dev/null || { echo "gpu-check: python3 is needed to read the results" >&2; exit 2; }
export LP_NUM_THREADS=${LP_NUM_THREADS:-$(nproc)}
[ -n "${XDG_RUNTIME_DIR:-}" ] || { XDG_RUNTIME_DIR=$(mktemp -d); export XDG_RUNTIME_DIR; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# Cases: name|scene|slices ("" = the scene's)|sizes
if [ "$quick" = 1 ]; then
    gpu_frames=5 cpu_frames=2
    cases=("synthetic 64x64x40|synthetic:64x64x40|96|96 128")
    [ -f "$data/seed_format/cthead/cthead.cfg" ] && cases=("CT head (config)|$data/seed_format/cthead/cthead.cfg|64|96" "${cases[@]}")
else
    gpu_frames=50 cpu_frames=5
    cases=("synthetic 416x416x247|synthetic:416x416x247|600|512 1024"
           "synthetic 512x512x1877|synthetic:512x512x1877|2816|512 1024")
    [ -f "$data/seed_format/cthead/cthead.cfg" ] && cases=("CT head (config)|$data/seed_format/cthead/cthead.cfg||512 1024" "${cases[@]}")
fi

# json FILE KEY[.KEY]: a value of tvr bench --json ("-" where absent).
json() {
    python3 - "$1" "$2" <<'PY'
import json, sys
v = json.load(open(sys.argv[1]))
for k in sys.argv[2].split('.'):
    v = v.get(k) if isinstance(v, dict) else None
print('-' if v is None else ('%.4g' % v if isinstance(v, float) else v))
PY
}
maxabs() {
    python3 - "$1" "$2" <<'EOF'
import array, struct, sys
def load(p):
    b = open(p, 'rb').read()
    hl = struct.unpack('<H', b[8:10])[0]
    a = array.array('f'); a.frombytes(b[10 + hl:]); return a
a, b = load(sys.argv[1]), load(sys.argv[2])
print("%.2e" % max(abs(x - y) for x, y in zip(a, b)))
EOF
}

"$tvr" bench synthetic:16x16x16 --backend gpu --frames 1 --json --width 16 --height 16 >"$work/probe.json" 2>"$work/probe.err" ||
    { echo "gpu-check: the GPU backend does not start: $(tail -1 "$work/probe.err")" >&2; exit 1; }
adapter=$(python3 -c 'import json,sys; a=json.load(open(sys.argv[1]))["adapter"]; print("%s (%s; %s)" % (a["name"], a["device_type"], a["driver"]))' "$work/probe.json")
echo "adapter: $adapter"
echo "cpu: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ //') ($(nproc) threads)"
printf '%-24s %-6s %-7s %10s %12s %12s %10s %10s %9s %9s\n' scene image slices "gpu fps" "gpu p1 ms" "gpu p2 ms" "ceiling" "cpu fps" "gpu/cpu" "max abs"
fail=0
for c in "${cases[@]}"; do
    IFS='|' read -r name scene slices sizes <<<"$c"
    sl=()
    [ -n "$slices" ] && sl=(--slices "$slices")
    for s in $sizes; do
        common=("$scene" --width "$s" --height "$s" "${sl[@]}")
        if ! "$tvr" bench "${common[@]}" --backend gpu --frames "$gpu_frames" --json --ceiling >"$work/g.json" 2>"$work/err" ||
           ! "$tvr" bench "${common[@]}" --backend cpu --frames "$cpu_frames" --json >"$work/c.json" 2>>"$work/err" ||
           ! "$tvr" render "${common[@]}" --backend gpu -o "$work/g.npy" >/dev/null 2>>"$work/err" ||
           ! "$tvr" render "${common[@]}" --backend cpu -o "$work/c.npy" >/dev/null 2>>"$work/err"; then
            echo "gpu-check: $name at ${s}²: $(tail -1 "$work/err")" >&2
            fail=1
            continue
        fi
        gf=$(json "$work/g.json" fps) cf=$(json "$work/c.json" fps)
        printf '%-24s %-6s %-7s %10s %12s %12s %10s %10s %9s %9s\n' "$name" "${s}²" "$(json "$work/g.json" slices)" \
            "$gf" "$(json "$work/g.json" gpu_ms.pass1)" "$(json "$work/g.json" gpu_ms.pass2)" "$(json "$work/g.json" fraction_of_ceiling_in_memory)" "$cf" \
            "$(python3 -c "print('%.1f' % ($gf / $cf))")" "$(maxabs "$work/g.npy" "$work/c.npy")"
    done
done
echo "(fps: median of $gpu_frames orbit frames on the GPU, $cpu_frames on the CPU; gpu p1/p2 ms: median GPU time of each pass from timestamp queries, "-" where none (one rank has no pass 1); ceiling: the frame's samples a second over the GPU sampler's rate from memory, same texture format)"
exit $fail
