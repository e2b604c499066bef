#!/usr/bin/env bash
# Renders the same frames with two tvr binaries and compares them byte for
# byte (.npy, premultiplied f32) and by their benchmark sample counts:
#   scripts/check-frames.sh OLD_TVR NEW_TVR [DATA]
# For refactors that must not change a picture. Needs mpirun for the
# 3-rank cases and the real data sets (DATA, default $TVR_DATA or
# ../shared/data).
set -uo pipefail
old=${1:?usage: check-frames.sh OLD_TVR NEW_TVR [DATA]}
new=${2:?usage: check-frames.sh OLD_TVR NEW_TVR [DATA]}
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
data=${3:-${TVR_DATA:-$root/../shared/data}}
[ -d "$data" ] || { echo "check-frames: no data folder $data" >&2; exit 2; }
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
same=0 differ=0
cthead=$data/seed_format/cthead/cthead.cfg
vhf=$data/visible_human_female_ct_head/vhf.cfg
nucleon=$data/seed_format/nucleon/nucleon.cfg
cases=(
  "cthead|1|$cthead"
  "cthead-back|1|$cthead --light-world 0,0,-1 --azimuth 30"
  "vhf|1|$vhf"
  "nucleon|1|$nucleon"
  "nucleon-scatter|1|$nucleon --scattering 0.3"
  "synthetic|1|synthetic:96x80x64 --azimuth 40 --elevation 20"
  "engine-vti|1|$data/engine/engine.vti --width 256 --height 256"
)
for d in objdiv halfvecdiv; do
  for c in direct radixk reduce; do
    cases+=("cthead-np3-$d-$c|3|$cthead --decomposition $d --compositor $c")
  done
done
cases+=("vhf-np3-objdiv|3|$vhf --decomposition objdiv")
cases+=("nucleon-np2-objdiv-back|2|$nucleon --decomposition objdiv --light-world 0,0,-1")
run() { # bin ranks args... -> output
  local bin=$1 n=$2; shift 2
  if [ "$n" -eq 1 ]; then "$bin" "$@"; else mpirun -np "$n" "$bin" "$@"; fi
}
for c in "${cases[@]}"; do
  IFS='|' read -r name n args <<<"$c"
  # shellcheck disable=SC2086
  run "$old" "$n" render $args -o "$out/$name.old.npy" >/dev/null 2>"$out/err" || { echo "FAIL $name: old binary: $(tail -1 "$out/err")"; differ=$((differ+1)); continue; }
  # shellcheck disable=SC2086
  run "$new" "$n" render $args -o "$out/$name.new.npy" >/dev/null 2>"$out/err" || { echo "FAIL $name: new binary: $(tail -1 "$out/err")"; differ=$((differ+1)); continue; }
  # shellcheck disable=SC2086
  so=$(run "$old" "$n" bench $args --frames 2 --json 2>/dev/null | sed -n 's/.*"samples_per_frame": *\([0-9.e+]*\).*/\1/p')
  # shellcheck disable=SC2086
  sn=$(run "$new" "$n" bench $args --frames 2 --json 2>/dev/null | sed -n 's/.*"samples_per_frame": *\([0-9.e+]*\).*/\1/p')
  if cmp -s "$out/$name.old.npy" "$out/$name.new.npy" && [ -n "$so" ] && [ "$so" = "$sn" ]; then
    echo "same   $name (cmp identical, $so samples a frame)"; same=$((same+1))
  else
    echo "DIFFER $name (cmp: $(cmp "$out/$name.old.npy" "$out/$name.new.npy" 2>&1 | head -1); samples $so vs $sn)"; differ=$((differ+1))
  fi
done
echo "check-frames: $same same, $differ differ"
[ "$differ" -eq 0 ]
