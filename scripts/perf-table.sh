#!/usr/bin/env bash
# The performance table (scripts/perf/perf-table.sh), under the name the
# issues use: `scripts/perf-table.sh [FRAMES]`.
exec "$(dirname "${BASH_SOURCE[0]}")/perf/perf-table.sh" "$@"
