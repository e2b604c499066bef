#!/usr/bin/env bash
# Browser tests of the viewer: builds `tvr`, starts a real `tvr serve` on a
# copy of the seed's nucleon (so P can write its curve files), runs the
# Playwright tests in headless Chromium, keeps screenshots in
# tests-web/out/screenshots/, stops the server and ends with
# `N passed, N failed` (non-zero exit on any failure).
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
[ -f "$NUCLEON/nucleon.cfg" ] || fail "no $NUCLEON/nucleon.cfg (set TVR_DATA)"
(cd "$ROOT" && cargo build --release -p tvr) >&2 || fail "cargo build --release -p tvr failed"
TVR=$ROOT/target/release/tvr

WORK=$(mktemp -d /tmp/tvr-tests-web.XXXXXX)
SERVER_PID=
cleanup() {
  if [ -n "$SERVER_PID" ] && kill -0 "$SERVER_PID" 2>/dev/null; then
    kill "$SERVER_PID" 2>/dev/null
    for _ in $(seq 50); do kill -0 "$SERVER_PID" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$SERVER_PID" 2>/dev/null
  fi
  rm -rf "$WORK"
}
trap cleanup EXIT

cp "$NUCLEON"/* "$WORK"/ && chmod -R u+w "$WORK" || fail "could not copy the nucleon scene"
rm -rf "$OUT" && mkdir -p "$OUT/screenshots"
"$TVR" serve "$WORK/nucleon.cfg" --port 0 >"$OUT/server.stdout" 2>"$OUT/server.stderr" &
SERVER_PID=$!
URL=
for _ in $(seq 600); do
  URL=$(grep -m1 '^http://' "$OUT/server.stdout" 2>/dev/null || true)
  [ -n "$URL" ] && break
  kill -0 "$SERVER_PID" 2>/dev/null || fail "tvr serve exited: $(cat "$OUT/server.stderr")"
  sleep 0.1
done
[ -n "$URL" ] || fail "tvr serve printed no URL in 60 s"
LINES=$(wc -l <"$OUT/server.stdout")
echo "tests-web: server at ${URL%%\?*} (pid $SERVER_PID)" >&2

TVR_URL=$URL TVR_SCENE_DIR=$WORK OUT=$OUT node "$HERE/viewer.test.js" | tee "$OUT/tests.log" | grep -v ' passed, .* failed$'
read -r PASSED FAILED < <(node -e 'const r=require(process.argv[1]);console.log(r.passed,r.failed)' "$OUT/results.json" 2>/dev/null || echo "0 1")

# The server's own part: still running after every test, one line printed.
if kill -0 "$SERVER_PID" 2>/dev/null; then
  echo "ok - the server is still running after the tests"; PASSED=$((PASSED + 1))
else
  echo "FAIL - the server died during the tests: $(tail -5 "$OUT/server.stderr")"; FAILED=$((FAILED + 1))
fi
if [ "$LINES" = 1 ] && [ "$(wc -l <"$OUT/server.stdout")" = 1 ]; then
  echo "ok - tvr serve printed exactly one line, the URL"; PASSED=$((PASSED + 1))
else
  echo "FAIL - tvr serve printed $(wc -l <"$OUT/server.stdout") lines on stdout"; FAILED=$((FAILED + 1))
fi
kill "$SERVER_PID" 2>/dev/null
for _ in $(seq 50); do kill -0 "$SERVER_PID" 2>/dev/null || break; sleep 0.1; done
if kill -0 "$SERVER_PID" 2>/dev/null; then
  echo "FAIL - the server did not stop within 5 s of SIGTERM"; FAILED=$((FAILED + 1))
else
  wait "$SERVER_PID"; RC=$?
  if [ "$RC" = 0 ]; then
    echo "ok - the server stopped cleanly on SIGTERM"; PASSED=$((PASSED + 1))
  else
    echo "FAIL - the server exited with $RC on SIGTERM"; FAILED=$((FAILED + 1))
  fi
fi
SERVER_PID=
echo "tests-web: screenshots in $OUT/screenshots" >&2
echo "$PASSED passed, $FAILED failed"
[ "$FAILED" = 0 ]
