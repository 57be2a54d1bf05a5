#!/usr/bin/env bash
# bench/nats_vs_tcp.sh INBETWEEN [SECONDS]: one pose server (TCP and NATS at once) and one
# nats-server on 127.0.0.1; `inbetween load` against it over TCP and over NATS with the same clip
# and counts, and the CPU time the server (and nats-server) spent during each run, from
# /proc/PID/stat utime+stime. Cases: 200 subscriptions vs 200 characters × 1 watcher (sampling
# cost), and 1,000 subscriptions of one clip vs 1 character × 1,000 watchers (fan-out cost).
# CPU covers the warm-up second too, so per-frame figures divide by the frames of warm-up and
# window together (received × (SECONDS + 1) / SECONDS). Stops everything it started.
set -euo pipefail
tool=$1; seconds=${2:-10}
port=$((24000 + $$ % 1000)); tcp=$((port + 1000))
/usr/sbin/nats-server -a 127.0.0.1 -p $port >/dev/null 2>&1 & nats_pid=$!
sleep 0.5
"$tool" serve --listen 127.0.0.1:$tcp --http-listen off --nats nats://127.0.0.1:$port \
  --log-level warn --max-peer-subscriptions 5000 --max-server-subscriptions 5000 \
  --max-subscriptions 5000 --max-peer-connections 100 --max-connections 300 >/dev/null 2>&1 & serve_pid=$!
trap 'kill $serve_pid $nats_pid 2>/dev/null; wait 2>/dev/null' EXIT
sleep 2
hz=$(getconf CLK_TCK)
cpu() { awk '{print $14 + $15}' /proc/$1/stat; }
run() {  # run LABEL ARGS…: the load's summary, then CPU seconds of the server and nats-server
  local label=$1; shift
  local s0 n0 s1 n1
  s0=$(cpu $serve_pid); n0=$(cpu $nats_pid)
  out=$("$tool" load --clips DemoRig/walk --seconds "$seconds" --warmup 1 "$@")
  s1=$(cpu $serve_pid); n1=$(cpu $nats_pid)
  frames=$(echo "$out" | sed -n 's/.* \([0-9]*\) received, .*/\1/p' | head -1)
  echo "== $label: $*"
  echo "$out"
  awk -v s=$((s1 - s0)) -v n=$((n1 - n0)) -v hz=$hz -v f="$frames" -v t="$seconds" 'BEGIN {
    printf "server CPU %.2f s (%.1f %% of a core), nats-server CPU %.2f s; per frame delivered: server %.2f us, nats-server %.2f us\n",
      s / hz, 100 * s / hz / (t + 1), n / hz, 1e6 * s / hz / (f * (t + 1) / t), 1e6 * n / hz / (f * (t + 1) / t) }'
}
run "TCP, 200 subscriptions" --server 127.0.0.1:$tcp --connections 20 --subscriptions-per-connection 10
run "NATS, 200 characters x 1 watcher" --nats nats://127.0.0.1:$port --characters 200 --watchers-per-character 1 --connections 4
run "TCP, 1000 subscriptions of one clip" --server 127.0.0.1:$tcp --connections 50 --subscriptions-per-connection 20
run "NATS, 1 character x 1000 watchers" --nats nats://127.0.0.1:$port --characters 1 --watchers-per-character 1000 --connections 8
