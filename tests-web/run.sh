#!/usr/bin/env bash
# Browser tests of the viewer: builds `tvr`, starts a real `tvr serve` on a
# copy of the seed's nucleon from TVR_DATA, or without it on the carried
# quarter head in the nucleon's scene files (a copy, so P can write its
# curve files), runs the Playwright tests in headless Chromium, keeps screenshots in
# tests-web/out/<pass>/screenshots/, stops the server and ends with
# `N passed, N failed` (non-zero exit on any failure). Two passes: one
# process, then (where mpirun exists; TVR_WEB_MPI=0 skips it) two ranks
# under `mpirun -np 2`, rank 0 serving.
#
# Installs what is missing: Debian's chromium (apt-get, as root) and the
# npm package playwright-core (npm ci in tests-web/).
set -u
HERE=$(cd "$(dirname "$0")" && pwd)
ROOT=$(cd "$HERE/.." && pwd)
DATA=${TVR_DATA:-$ROOT/../shared/data}
OUT=${OUT:-$HERE/out}
NUCLEON=$DATA/seed_format/nucleon

fail() {
  echo "tests-web: $*" >&2
  echo "0 passed, 1 failed"
  exit 1
}

if ! command -v chromium >/dev/null 2>&1 && [ ! -x "${CHROMIUM:-/usr/bin/chromium}" ]; then
  echo "tests-web: installing chromium" >&2
  if [ "$(id -u)" = 0 ]; then SUDO=; else SUDO=sudo; fi
  ($SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq chromium) >&2 ||
    fail "could not install chromium"
fi
if [ ! -d "$HERE/node_modules/playwright-core" ]; then
  command -v npm >/dev/null 2>&1 || fail "npm is missing (apt-get install nodejs npm)"
  (cd "$HERE" && npm ci --no-audit --no-fund --loglevel=error) >&2 || fail "npm ci failed"
fi
# Without the data folder, the same scene files over the quarter CT head
# the repository carries (data/headsq_quarter): the seed nucleon's config
# and curves, its volume line naming the head. (The carried fuel is mostly
# empty under the nucleon's curves: the picture hardly changes with the
# camera.) Under CI=true the nucleon must be there.
SCENE=nucleon
if [ ! -f "$NUCLEON/nucleon.cfg" ]; then
  [ "${CI:-}" = true ] && fail "no $NUCLEON/nucleon.cfg (TVR_DATA); under CI=true the data sets must be there"
  SCENE=headsq_quarter
  echo "tests-web: no $NUCLEON/nucleon.cfg (TVR_DATA): the viewer is tested on the carried quarter head in the nucleon's scene files" >&2
fi
# copy_scene DIR: the scene served, in a folder of its own (P writes curves).
copy_scene() {
  if [ "$SCENE" = nucleon ]; then
    cp "$NUCLEON"/* "$1"/ && chmod -R u+w "$1"
    return
  fi
  cp "$ROOT"/data/headsq_quarter/headsq_quarter* "$1"/ || return 1
  printf 'headsq_quarter.nhdr\nNucleonRed.curve\nNucleonGreen.curve\nNucleonBlue.curve\nNucleonAlpha.curve\n128\n256\nnot flipped\nobjdiv\n' >"$1/nucleon.cfg"
  local c='# %s transfer curve: one control point "density value" per line\n'
  printf "$c"'0.0000 0.3000\n1.0000 1.0000\n' Red >"$1/NucleonRed.curve"
  printf "$c"'0.0000 0.6000\n1.0000 0.7000\n' Green >"$1/NucleonGreen.curve"
  printf "$c"'0.0000 1.0000\n1.0000 0.2000\n' Blue >"$1/NucleonBlue.curve"
  printf "$c"'0.0000 0.0000\n0.2000 0.0000\n0.6000 0.3000\n1.0000 0.8000\n' Alpha >"$1/NucleonAlpha.curve"
}
(cd "$ROOT" && cargo build --release -p tvr) >&2 || fail "cargo build --release -p tvr failed"
TVR=$ROOT/target/release/tvr

WORKS=()
SERVER_PID=
cleanup() {
  if [ -n "$SERVER_PID" ] && kill -0 "$SERVER_PID" 2>/dev/null; then
    kill "$SERVER_PID" 2>/dev/null
    for _ in $(seq 50); do kill -0 "$SERVER_PID" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$SERVER_PID" 2>/dev/null
  fi
  for w in "${WORKS[@]}"; do rm -rf "$w"; done
}
trap cleanup EXIT
rm -rf "$OUT" && mkdir -p "$OUT"
PASSED=0
FAILED=0
ok() { echo "ok - $*"; PASSED=$((PASSED + 1)); }
no() { echo "FAIL - $*"; FAILED=$((FAILED + 1)); }

# One pass: `pass NAME RANKS LAUNCHER…` serves a fresh copy of the nucleon
# with `LAUNCHER… tvr serve`, runs the browser tests, then stops it.
pass() {
  local name=$1 ranks=$2
  shift 2
  local work out url lines rc
  work=$(mktemp -d /tmp/tvr-tests-web.XXXXXX)
  WORKS+=("$work")
  out=$OUT/$name
  mkdir -p "$out/screenshots"
  copy_scene "$work" || { no "$name: could not write the $SCENE scene"; return; }
  "$@" "$TVR" serve "$work/nucleon.cfg" --port 0 >"$out/server.stdout" 2>"$out/server.stderr" &
  SERVER_PID=$!
  url=
  for _ in $(seq 600); do
    url=$(grep -m1 '^http://' "$out/server.stdout" 2>/dev/null || true)
    [ -n "$url" ] && break
    kill -0 "$SERVER_PID" 2>/dev/null || break
    sleep 0.1
  done
  if [ -z "$url" ]; then
    no "$name: tvr serve printed no URL: $(tail -5 "$out/server.stderr")"
    return
  fi
  lines=$(wc -l <"$out/server.stdout")
  echo "tests-web: $name: server at ${url%%\?*} (pid $SERVER_PID)" >&2
  TVR_URL=$url TVR_SCENE_DIR=$work TVR_RANKS=$ranks OUT=$out node "$HERE/viewer.test.js" |
    tee "$out/tests.log" | grep -v ' passed, .* failed$' | sed "s/^\(ok\|FAIL\) - /\1 - $name: /"
  local p f
  read -r p f < <(node -e 'const r=require(process.argv[1]);console.log(r.passed,r.failed)' "$out/results.json" 2>/dev/null || echo "0 1")
  PASSED=$((PASSED + p))
  FAILED=$((FAILED + f))
  # The server's own part: still running after every test, one line printed.
  if kill -0 "$SERVER_PID" 2>/dev/null; then
    ok "$name: the server is still running after the tests"
  else
    no "$name: the server died during the tests: $(tail -5 "$out/server.stderr")"
  fi
  if [ "$lines" = 1 ] && [ "$(wc -l <"$out/server.stdout")" = 1 ]; then
    ok "$name: tvr serve printed exactly one line, the URL"
  else
    no "$name: tvr serve printed $(wc -l <"$out/server.stdout") lines on stdout"
  fi
  kill "$SERVER_PID" 2>/dev/null
  for _ in $(seq 100); do kill -0 "$SERVER_PID" 2>/dev/null || break; sleep 0.1; done
  if kill -0 "$SERVER_PID" 2>/dev/null; then
    no "$name: the server did not stop within 10 s of SIGTERM"
  else
    wait "$SERVER_PID"
    rc=$?
    # One process ends cleanly (0); mpirun reports its ranks' signal.
    if [ "$rc" = 0 ] || [ "$ranks" != 1 ]; then
      ok "$name: the server stopped on SIGTERM (exit $rc)"
    else
      no "$name: the server exited with $rc on SIGTERM"
    fi
  fi
  SERVER_PID=
  echo "tests-web: $name: screenshots in $out/screenshots" >&2
}

pass one-rank 1 env
if [ "${TVR_WEB_MPI:-1}" != 0 ] && command -v mpirun >/dev/null 2>&1; then
  pass mpirun-2 2 env OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 \
    OMPI_MCA_rmaps_base_oversubscribe=1 OMPI_MCA_mpi_yield_when_idle=1 \
    mpirun -np 2 --oversubscribe
else
  echo "tests-web: no mpirun (or TVR_WEB_MPI=0): the two-rank pass is skipped" >&2
fi
echo "$PASSED passed, $FAILED failed"
[ "$FAILED" = 0 ]
