#!/usr/bin/env bash
# SPDX-License-Identifier: GPL-3.0-or-later
# Scale-out test: three bwthumb-server instances behind nginx (deploy/nginx/bwthumb.conf with the
# upstream and listen rewritten to loopback), a closed-loop load of 6 clients for 40 s, and during
# it: SIGKILL of one instance (restarted later, as a supervisor would), then SIGTERM of another
# (it drains and must exit 0) and its restart. Then 10 s of the same load against one instance
# directly, for comparison. Fails (exit 1) if any client request was not a 200 PNG, or if the
# SIGTERMed instance did not exit 0.
#
#   tests/deploy/scale_out.sh [BUILD_DIR]        (or: bash scripts/scale-out.sh, which builds first)
#   SCALE_OUT_MODE=overload tests/deploy/scale_out.sh [BUILD_DIR]
#   SCALE_OUT_MODE=shared tests/deploy/scale_out.sh [BUILD_DIR]
#
# Overload mode: no failures injected; the three instances get queue=$SCALE_OUT_QUEUE (4) and
# $SCALE_OUT_CLIENTS clients (default 4 x capacity, capacity = 3 x (workers + queue) requests
# held at once) post back to back for $SCALE_OUT_SECONDS (60) without waiting on a 503. Passes
# when every answer that reached a client is 200 or 503 with Retry-After: no 502 ("no live
# upstreams" when nginx marks every instance down), no 504, no connection error.
#
# Shared mode (the Redis-backed setup): a redis-server on 127.0.0.1:$SCALE_OUT_PORT+10 (no
# persistence, in the temp dir), the three instances with redis_url and their result cache on, and
# the same seeded mix of $SCALE_OUT_REQUESTS (400) requests over $SCALE_OUT_DISTINCT (40) parameter
# sets (tests/deploy/hit_ratio.py, $clients clients) sent three times, each with its own parameters:
# through nginx to the 3 instances, directly to 1 instance, and through nginx again after
# redis-server is SIGKILLed (the local-only fallback). Passes when every answer is a 200 PNG and
# the 3-instance hit ratio is within 5 percentage points of the 1-instance one (about 40 s).
#
# Takes about 60-70 s (3 s start-up, 40 s + 10 s of load, a few seconds of checks and clean-up).
# Talks to 127.0.0.1 only: ports $SCALE_OUT_PORT (nginx, default 18080) and the next three.
# Installs nginx with apt when missing (the package's own service is kept from starting).
# Environment: SCALE_OUT_SECONDS (40), SCALE_OUT_BASELINE_SECONDS (10), SCALE_OUT_CLIENTS (6),
# SCALE_OUT_WORKERS (render workers per instance, 1), SCALE_OUT_MODEL (.glb to post; default: a
# generated five-box model, or $BWTHUMB_CORPUS/valid/Box/glTF-Binary/Box.glb with
# SCALE_OUT_MODEL=corpus), SCALE_OUT_QUERY (size=64), SCALE_OUT_SERVER (another server binary),
# SCALE_OUT_CONF (another nginx site file, e.g. an older one to compare), SCALE_OUT_KEEP=1 keeps
# the temp dir.
set -euo pipefail

repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
here=$repo/tests/deploy
build=${1:-${BWTHUMB_BUILD_DIR:-$repo/build}}
server=${SCALE_OUT_SERVER:-$build/bin/bwthumb-server}
mode=${SCALE_OUT_MODE:-failures}
[[ $mode == failures || $mode == overload || $mode == shared ]] ||
  { echo "SCALE_OUT_MODE must be failures, overload or shared" >&2; exit 2; }
workers=${SCALE_OUT_WORKERS:-1}
queue_arg=()
if [[ $mode == overload ]]; then
  queue=${SCALE_OUT_QUEUE:-4}
  queue_arg=(--queue="$queue")
  seconds=${SCALE_OUT_SECONDS:-60}
  clients=${SCALE_OUT_CLIENTS:-$((4 * 3 * (workers + queue)))}
else
  seconds=${SCALE_OUT_SECONDS:-40}
  clients=${SCALE_OUT_CLIENTS:-6}
fi
baseline_seconds=${SCALE_OUT_BASELINE_SECONDS:-10}
query=${SCALE_OUT_QUERY:-size=64}
lb_port=${SCALE_OUT_PORT:-18080}
ports=($((lb_port + 1)) $((lb_port + 2)) $((lb_port + 3)))
redis_port=$((lb_port + 10))
cache_args=(--cache_bytes=0)
if [[ $mode == shared ]]; then
  cache_args=(--redis_url="redis://127.0.0.1:$redis_port" --redis_prefix=scaleout)
  command -v redis-server >/dev/null || { echo "shared mode needs redis-server (bash scripts/install-deps.sh --tests)" >&2; exit 2; }
fi
drain_ms=2000

t_script=$(($(date +%s%N) / 1000000))
log() { local now=$(($(date +%s%N) / 1000000)); printf '[scale-out %6.1fs] %s\n' "$(((now - t_script) / 100))e-1" "$*" >&2; }
die() { log "FAIL: $*"; exit 1; }

[[ -x $server ]] || die "$server not found: build first (bash scripts/scale-out.sh builds)"

# --- nginx ------------------------------------------------------------------------------------
if ! dpkg-query -W -f='${Status}' nginx 2>/dev/null | grep -q "install ok installed"; then
  log "installing nginx (apt)"
  SUDO=""
  if [[ $(id -u) -ne 0 ]]; then SUDO="sudo"; fi
  # Keep the package's service from starting (it would listen on *:80): policy-rc.d says "no".
  made_policy=""
  if [[ ! -e /usr/sbin/policy-rc.d ]]; then
    printf '#!/bin/sh\nexit 101\n' | $SUDO tee /usr/sbin/policy-rc.d >/dev/null
    $SUDO chmod 0755 /usr/sbin/policy-rc.d
    made_policy=1
  fi
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends nginx >/dev/null
  if [[ -n $made_policy ]]; then $SUDO rm -f /usr/sbin/policy-rc.d; fi
  if [[ -d /run/systemd/system ]]; then $SUDO systemctl disable --now nginx >/dev/null 2>&1 || true; fi
fi
nginx_bin=$(command -v nginx || echo /usr/sbin/nginx)
[[ -x $nginx_bin ]] || die "nginx is not installed"

# --- temp dir, clean-up -------------------------------------------------------------------------
tmp=$(mktemp -d /tmp/bwthumb-scale-out.XXXXXX)
chmod 0755 "$tmp"  # nginx workers (nobody) must reach their temp paths
declare -A pid=()
nginx_pid=""
load_pid=""
# shellcheck disable=SC2317  # invoked by the EXIT trap
cleanup() {
  local rc=$?
  local p
  for p in "${pid[@]}" $load_pid; do
    if [[ -n $p ]] && kill -0 "$p" 2>/dev/null; then { kill -KILL "$p" && wait "$p"; } 2>/dev/null || true; fi
  done
  if [[ -n $nginx_pid ]] && kill -0 "$nginx_pid" 2>/dev/null; then
    kill -TERM "$nginx_pid" 2>/dev/null || true  # fast shutdown: the master stops its workers
    for _ in $(seq 50); do kill -0 "$nginx_pid" 2>/dev/null || break; sleep 0.1; done
    pkill -KILL -P "$nginx_pid" 2>/dev/null || true
    kill -KILL "$nginx_pid" 2>/dev/null || true
  fi
  { wait; } 2>/dev/null || true
  if [[ -n ${SCALE_OUT_KEEP:-} ]]; then log "kept $tmp"; else rm -rf "$tmp"; fi
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

for p in "$lb_port" "${ports[@]}"; do
  if (exec 3<>"/dev/tcp/127.0.0.1/$p") 2>/dev/null; then die "127.0.0.1:$p is already in use"; fi
done

# --- model ----------------------------------------------------------------------------------------
model=${SCALE_OUT_MODEL:-}
if [[ $model == corpus ]]; then
  model=${BWTHUMB_CORPUS:-$repo/../shared/corpus}/valid/Box/glTF-Binary/Box.glb
  [[ -f $model ]] || die "corpus model $model not found (set BWTHUMB_CORPUS)"
elif [[ -z $model ]]; then
  model=$tmp/table.glb
  python3 "$here/make_model.py" "$model"
fi
log "model: $model ($(stat -c %s "$model") bytes), query: $query"

# --- instances --------------------------------------------------------------------------------
start_instance() {  # $1 = index 0..2
  local i=$1 port=${ports[$1]}
  "$server" --host=127.0.0.1 --port="$port" --admin_port=0 --workers="$workers" "${cache_args[@]}" --drain_ms=$drain_ms \
    "${queue_arg[@]}" --log_requests=false >>"$tmp/server-$i.log" 2>&1 &
  pid[$i]=$!
}
wait_healthy() {  # $1 = port; up to 10 s
  local port=$1
  for _ in $(seq 100); do
    if curl -fsS -o /dev/null --max-time 1 "http://127.0.0.1:$port/healthz" 2>/dev/null; then return 0; fi
    sleep 0.1
  done
  return 1
}
if [[ $mode == shared ]]; then
  if (exec 3<>"/dev/tcp/127.0.0.1/$redis_port") 2>/dev/null; then die "127.0.0.1:$redis_port is already in use"; fi
  redis-server --port "$redis_port" --bind 127.0.0.1 --save "" --appendonly no --dir "$tmp" \
    --maxmemory 256mb --maxmemory-policy volatile-lru >"$tmp/redis.log" 2>&1 &
  pid[redis]=$!
  for _ in $(seq 100); do (exec 3<>"/dev/tcp/127.0.0.1/$redis_port") 2>/dev/null && break; sleep 0.1; done
  log "redis-server on 127.0.0.1:$redis_port"
fi
for i in 0 1 2; do start_instance $i; done
for i in 0 1 2; do wait_healthy "${ports[$i]}" || die "instance $i (port ${ports[$i]}) did not come up: $(tail -3 "$tmp/server-$i.log")"; done

code=$(curl -sS -o "$tmp/probe.png" -w '%{http_code}' --max-time 30 --data-binary @"$model" \
  -H 'Content-Type: model/gltf-binary' "http://127.0.0.1:${ports[0]}/v1/thumbnails?$query" || true)
if [[ $code != 200 ]]; then
  die "bwthumb-server does not render yet (POST /v1/thumbnails -> $code: $(head -c 300 "$tmp/probe.png" 2>/dev/null))"
fi
for i in 1 2; do  # the first render of a process is slower (library start-up): warm all three
  curl -sS -o /dev/null --max-time 30 --data-binary @"$model" -H 'Content-Type: model/gltf-binary' \
    "http://127.0.0.1:${ports[$i]}/v1/thumbnails?$query" || true
done
log "3 instances up on ${ports[*]} (workers=$workers each, ${cache_args[*]}, drain_ms=$drain_ms)"

python3 "$here/nginx_loopback.py" --conf "${SCALE_OUT_CONF:-$repo/deploy/nginx/bwthumb.conf}" --prefix "$tmp" \
  --listen "$lb_port" --upstream "$(IFS=,; echo "${ports[*]}")" \
  --inflight "$((3 * (workers + ${queue:-16})))" >/dev/null
"$nginx_bin" -t -q -p "$tmp" -c "$tmp/nginx.conf" 2>"$tmp/nginx-t.log" || die "nginx -t: $(cat "$tmp/nginx-t.log")"
"$nginx_bin" -p "$tmp" -c "$tmp/nginx.conf" -g 'daemon off;' 2>>"$tmp/error.log" &
nginx_pid=$!
wait_healthy "$lb_port" || die "nginx did not come up: $(tail -3 "$tmp/error.log")"
log "nginx on 127.0.0.1:$lb_port"

run_load() {  # $1 = port, $2 = seconds, $3 = name of the result files in $tmp
  python3 "$here/load_client.py" run --port "$1" --path "/v1/thumbnails?$query" --model "$model" \
    --clients "$clients" --seconds "$2" --out "$tmp/$3.json" >"$tmp/$3.out" 2>&1
}
print_load_average() {
  echo
  echo "== load average (1/5/15 min) at start: $load_start; at end: $(cut -d' ' -f1-3 /proc/loadavg)"
}

# --- overload: 4 x capacity through nginx, nothing killed ------------------------------------------
if [[ $mode == overload ]]; then
  load_start=$(cut -d' ' -f1-3 /proc/loadavg)
  log "overload: $clients clients for $seconds s (capacity 3 x (workers $workers + queue $queue) = $((3 * (workers + queue))))"
  run_load "$lb_port" "$seconds" lb
  print_load_average
  echo "== overload: 3 instances behind nginx, $clients clients, ${seconds} s (workers=$workers queue=$queue per instance, $(nproc) cores) =="
  python3 "$here/load_client.py" summary "$tmp/lb.json" --accept-503 --label "3 instances via nginx" --json "$tmp/lb-summary.json"
  echo "  nginx: $(wc -l <"$tmp/access.log") requests logged; statuses sent: $(awk '{print $2}' "$tmp/access.log" | sort | uniq -c |
    awk '{printf "%s%s x%s", sep, $2, $1; sep = ", "}'); 503 by nginx itself (limit_conn): $(awk -F'"' '$2 == "" || $2 == "-"' "$tmp/access.log" | wc -l);" \
    "\"no live upstreams\" in error.log: $(grep -c 'no live upstreams' "$tmp/error.log" || true)"
  failures=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["failures"])' "$tmp/lb-summary.json")
  if [[ $failures != 0 ]]; then log "FAIL: $failures client answers were neither 200 nor 503 with Retry-After"; exit 1; fi
  log "PASS: only 200 and 503 with Retry-After reached the clients"
  exit 0
fi

# --- shared: the hit ratio of 3 instances sharing Redis against 1 instance -------------------------
if [[ $mode == shared ]]; then
  mix=(--model "$model" --distinct "${SCALE_OUT_DISTINCT:-40}" --requests "${SCALE_OUT_REQUESTS:-400}"
       --clients "$clients" --seed "${SCALE_OUT_SEED:-1}")
  load_start=$(cut -d' ' -f1-3 /proc/loadavg)
  rc=0
  python3 "$here/hit_ratio.py" --port "$lb_port" "${mix[@]}" --salt azimuth=11 --label "3 instances + Redis via nginx" \
    --out "$tmp/three.json" || rc=1
  python3 "$here/hit_ratio.py" --port "${ports[0]}" "${mix[@]}" --salt azimuth=12 --label "1 instance directly" \
    --out "$tmp/one.json" || rc=1
  kill -KILL "${pid[redis]}"
  wait "${pid[redis]}" 2>/dev/null || true
  log "redis-server SIGKILLed"
  python3 "$here/hit_ratio.py" --port "$lb_port" "${mix[@]}" --salt azimuth=13 --label "3 instances via nginx, Redis killed" \
    --out "$tmp/down.json" || rc=1
  warnings=$(cat "$tmp"/server-*.log | grep -c '"event":"shared_store_down"' || true)
  print_load_average
  echo "== shared: 3 instances sharing redis-server vs 1 instance ($(nproc) cores, workers=$workers, $clients clients) =="
  python3 - "$tmp/three.json" "$tmp/one.json" "$tmp/down.json" "$warnings" <<'EOF' || rc=1
import json, sys
three, one, down = (json.load(open(p)) for p in sys.argv[1:4])
for r in (three, one, down):
    print(f"  {r['label']:<40} hit ratio {r['hit_ratio']:.3f} (ideal {r['ideal_hit_ratio']:.3f}; "
          f"{r['miss']} miss, {r['hit']} local, {r['hit-shared']} shared, {r['failures']} failures, {r['seconds']} s)")
d = 100 * (one["hit_ratio"] - three["hit_ratio"])
print(f"  hit ratio of 3 instances minus 1 instance: {-d:+.1f} percentage points (target: within 5); "
      f"local-only fallback minus 1 instance: {100 * (down['hit_ratio'] - one['hit_ratio']):+.1f} points; "
      f"shared_store_down warnings: {sys.argv[4]}")
sys.exit(0 if abs(d) <= 5 and not (three["failures"] or one["failures"] or down["failures"]) else 1)
EOF
  if [[ $warnings != 3 ]]; then log "FAIL: expected one shared_store_down warning per instance, got $warnings"; rc=1; fi
  if ((rc == 0)); then log "PASS: 3 instances sharing Redis within 5 points of 1 instance; no request failed, Redis down included"; fi
  exit $rc
fi

# --- load through nginx, with failures injected ---------------------------------------------------
load_start=$(cut -d' ' -f1-3 /proc/loadavg)
events=$tmp/events.txt
: >"$events"
mark() { echo "$(date +%s.%N) $*" >>"$events"; log "$*"; }
run_load "$lb_port" "$seconds" lb &
load_pid=$!
t0=$(($(date +%s%N) / 1000000))
at() {  # sleep until $1 seconds after the load started
  local left=$(($1 * 1000 - ($(date +%s%N) / 1000000 - t0)))
  if ((left > 0)); then sleep "$((left / 1000)).$(printf '%03d' $((left % 1000)))"; fi
}
term_status=""
at $((seconds * 10 / 40))
mark "SIGKILL instance 0"
kill -KILL "${pid[0]}"
wait "${pid[0]}" 2>/dev/null || true
at $((seconds * 18 / 40))
mark "SIGTERM instance 1 (drains)"
kill -TERM "${pid[1]}"
set +e
# Bounded: drain_ms + deadline_ms (10 s) + margin, then it counts as a failed drain.
for _ in $(seq 200); do kill -0 "${pid[1]}" 2>/dev/null || break; sleep 0.1; done
if kill -0 "${pid[1]}" 2>/dev/null; then kill -KILL "${pid[1]}"; fi
wait "${pid[1]}"
term_status=$?
set -e
mark "instance 1 exited ($term_status); restart"
start_instance 1
wait_healthy "${ports[1]}" || die "instance 1 did not restart"
mark "instance 1 ready again"
at $((seconds * 30 / 40))
mark "restart instance 0"
start_instance 0
wait_healthy "${ports[0]}" || die "instance 0 did not restart"
mark "instance 0 ready again"
wait "$load_pid"
load_pid=""
log "$(cat "$tmp/lb.out")"

# --- one instance directly ----------------------------------------------------------------------
log "baseline: ${baseline_seconds} s against instance 0 directly"
run_load "${ports[0]}" "$baseline_seconds" one

# --- report -------------------------------------------------------------------------------------
print_load_average
echo "== scale-out: 3 instances behind nginx, $clients clients, ${seconds} s (workers=$workers per instance, $(nproc) cores) =="
python3 "$here/load_client.py" summary "$tmp/lb.json" --events "$events" --label "3 instances via nginx" --json "$tmp/lb-summary.json"
retried=$(awk -F'"' '$4 ~ /,/' "$tmp/access.log" | wc -l)  # "$upstream_status" lists every attempt
echo "  nginx: $(wc -l <"$tmp/access.log") requests logged, $retried retried on another instance;" \
  "answered by: $(awk -F'"' '{n = split($2, a, ", "); print a[n]}' "$tmp/access.log" | sort | uniq -c |
    awk '{printf "%s%s x%s", sep, $2, $1; sep = ", "}')"
echo "== baseline: 1 instance directly, $clients clients, ${baseline_seconds} s =="
python3 "$here/load_client.py" summary "$tmp/one.json" --label "1 instance direct" --json "$tmp/one-summary.json"
python3 - "$tmp/lb-summary.json" "$tmp/one-summary.json" <<'EOF'
import json, sys
lb, one = (json.load(open(p)) for p in sys.argv[1:3])
steady = lb["phases"][0]["req_per_s"] if lb.get("phases") else lb["req_per_s"]
base = one["req_per_s"] or float("nan")
print(f"== throughput: 3 instances {lb['req_per_s']:.2f} req/s over the whole run (kill, drain and restarts included), "
      f"{steady:.2f} req/s before the first kill; 1 instance {one['req_per_s']:.2f} req/s; "
      f"ratio {steady / base:.2f}x (steady) / {lb['req_per_s'] / base:.2f}x (whole run)")
EOF

failures=$(python3 -c 'import json,sys; print(sum(json.load(open(p))["failures"] for p in sys.argv[1:]))' \
  "$tmp/lb-summary.json" "$tmp/one-summary.json")
rc=0
if [[ $term_status != 0 ]]; then log "FAIL: the SIGTERMed instance exited $term_status (expected 0 after draining)"; rc=1; fi
if [[ $failures != 0 ]]; then log "FAIL: $failures client requests failed"; rc=1; fi
if ((rc == 0)); then log "PASS: no client request failed; SIGTERM drained and exited 0"; fi
exit $rc
