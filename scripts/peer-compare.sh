#!/usr/bin/env bash
# tvr against the peer a user without a GPU would pick: VTK 9.7's
# fixed-point CPU ray caster (no shadows), on the same volume, curves,
# light, camera orbit and image size (../shared/peers, see its README),
# 20 frames each at 512 x 512, in one run. tvr renders with its shadows.
# Prints both frame rates and their ratio.
#
#   scripts/peer-compare.sh
#
# The Python venv (vtk==9.7.2, numpy, pillow from PyPI) and the generated
# scene go in .peer/ in the checkout (ignored by git), built on first use.
# TVR names the binary (default target/release/tvr, built if missing),
# PEERS the peers' folder (default ../shared/peers beside the checkout).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
tvr=${TVR:-$root/target/release/tvr}
peers=${PEERS:-$root/../shared/peers}
work=$root/.peer
venv=$work/venv
frames=20
[ -d "$peers" ] || { echo "peer-compare.sh: no peers' folder at $peers (set PEERS)" >&2; exit 2; }
[ -x "$tvr" ] || (cd "$root" && cargo build --release -p tvr)
mkdir -p "$work"
if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c 'import vtk, numpy, PIL' 2>/dev/null; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet vtk==9.7.2 numpy pillow
fi
py=$venv/bin/python
raw=$work/data/head_256x256x159_uint8.raw
[ -f "$raw" ] || "$py" "$peers/gen_volume.py" "$work/data" >/dev/null
cfg=$("$py" "$peers/peer_scene.py" "$raw" 256 256 159 "$work/scene" | tail -n 1)

# tvr with shadows (the peer scene's 400 slices and 512² light buffer).
tvr_json=$("$tvr" bench "$cfg" --json --frames "$frames" --width 512 --height 512 \
    --elevation 20 --distance 2.295 --light-camera=-1,1,0.6 --background=0.1,0.1,0.12 2>/dev/null)
tvr_fps=$("$py" -c 'import json, sys; print(json.load(sys.stdin)["fps"])' <<<"$tvr_json")
kernels=$("$py" -c 'import json, sys; print(json.load(sys.stdin).get("kernels", "?"))' <<<"$tvr_json")

# VTK's fixed-point CPU ray caster, no shadows; its last line is
# `RESULT {json}` with "fps".
vtk_out=$("$py" "$peers/bench_vtk.py" --raw "$raw" --dims 256 256 159 --mapper fixed \
    --frames "$frames" 2>/dev/null)
vtk_fps=$(grep '^RESULT ' <<<"$vtk_out" | tail -n 1 | sed 's/^RESULT //' |
    "$py" -c 'import json, sys; print(json.load(sys.stdin)["fps"])')

"$py" - "$tvr_fps" "$vtk_fps" "$kernels" <<'PY'
import sys
t, v, k = float(sys.argv[1]), float(sys.argv[2]), sys.argv[3]
print(f"tvr bench, shadows ({k} kernels):          {t:8.2f} fps")
print(f"VTK fixed-point CPU ray caster, no shadows: {v:8.2f} fps")
print(f"ratio tvr / VTK:                            {t / v:8.2f}")
PY
