#!/usr/bin/env bash
# bench/nats_failover.sh [BUILD_DIR] [KILLS] [CHARACTERS]: takeover times of a cluster on NATS.
# Builds `inbetween` and nats_failover (Release, BUILD_DIR default build/release), then runs
# nats_failover: 3 routed nats-servers and 3 `inbetween serve --nats` on 127.0.0.1, CHARACTERS
# characters (default 30) watched, a random server SIGKILLed and restarted KILLS times (default
# 20); it prints each kill and min/median/max takeover, and stops every process it started.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${1:-$root/build/release}
INBETWEEN_TARGETS="inbetween nats_failover" "$root/scripts/build" "$build" Release
timeout 600 "$build/clients/nats/nats_failover" "$build/tools/inbetween" "${2:-20}" "${3:-30}"
