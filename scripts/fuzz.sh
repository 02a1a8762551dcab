#!/usr/bin/env bash
# Builds the libFuzzer targets with clang (ASan+UBSan, build-fuzz/ or $BWTHUMB_FUZZ_BUILD_DIR), writes
# seeds (synthetic scenes in every encoding + ../shared/corpus or $BWTHUMB_CORPUS when present),
# replays the checked-in regressions (tests/fuzz/regressions/TARGET/*), then fuzzes each target for
# SECONDS (default 30). Usage: scripts/fuzz.sh [SECONDS] [TARGET...]
# Targets: gltf (the whole loader), prepass, accessors, draco, meshopt (one loader part each),
# stl, obj, ply, off, 3mf (the other input formats), model (format sniffing), params, upload.
# Long run:  scripts/fuzz.sh 3600 gltf    (the grown corpus build-fuzz/corpus/TARGET is kept and reused)
# Slow units: in the loader targets an input whose loader work costs more than
# $BWTHUMB_FUZZ_SLOW_CPU_MS of CPU time (default 1000: ASan build, 10x the release loader's 100 ms
# rule, docs/reliability.md; the isolated Draco decoder's CPU counts) traps in
# tests/fuzz/cpu_guard.h and is kept as build-fuzz/artifacts/TARGET/crash-* (a ~CpuGuard frame in
# its stack), failing the run. CPU time, because libFuzzer's -report_slow_units and -timeout count
# wall time, which on a shared machine measures the neighbours; they stay as a backstop at
# $BWTHUMB_FUZZ_TIMEOUT_S wall seconds (default 30: slow-unit-* and timeout-* fail the run too).
# Campaign mode (BWTHUMB_FUZZ_CAMPAIGN=1): after a finding the target is restarted on its corpus until
# SECONDS are spent, so that one finding does not end the campaign; every finding is kept.
# BWTHUMB_FUZZ_SKIP_BUILD=1 skips the build and the seeds (for targets run in parallel after one build).
# Summary lines ("fuzz TARGET: N execs ...") go to stdout and build-fuzz/fuzz-summary-TARGET.txt.
# Exit status 1 when any target crashed, timed out or had a slow unit; the reproducer is in
# build-fuzz/artifacts/TARGET/.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-30}"
shift || true
targets=("$@")
if ((${#targets[@]} == 0)); then targets=(gltf prepass accessors draco meshopt stl obj ply off 3mf model params upload head); fi
build_dir="${BWTHUMB_FUZZ_BUILD_DIR:-build-fuzz}"
corpus="${BWTHUMB_CORPUS:-../shared/corpus}"
export BWTHUMB_FUZZ_SLOW_CPU_MS="${BWTHUMB_FUZZ_SLOW_CPU_MS:-1000}"
timeout_s="${BWTHUMB_FUZZ_TIMEOUT_S:-30}"
seeds="$build_dir/fuzz-seeds"

if [[ -z "${BWTHUMB_FUZZ_SKIP_BUILD:-}" ]]; then
  bash scripts/install-deps.sh
  cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++ \
    -DBWTHUMB_FUZZ=ON -DBWTHUMB_BUILD_BENCH=OFF >/dev/null
  cmake --build "$build_dir" -j"${BWTHUMB_JOBS:-2}" --target make_fuzz_seeds $(printf 'fuzz_%s ' "${targets[@]}")
  rm -rf "$seeds"
  if [[ -d "$corpus" ]]; then
    "$build_dir/bin/make_fuzz_seeds" "$seeds" "$corpus"
  else
    echo "fuzz: no corpus at $corpus; synthetic seeds only" >&2
    "$build_dir/bin/make_fuzz_seeds" "$seeds"
  fi
fi

# Inputs up to this many bytes: the loader targets' rule is about inputs <= 64 KiB; params and
# upload keep room for whole models in a request.
max_len() {
  case "$1" in
    accessors) echo 4096 ;;
    params | upload) echo 1100000 ;;
    *) echo 65536 ;;
  esac
}

export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1:allocator_may_return_null=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
status=0
for t in "${targets[@]}"; do
  bin="$build_dir/bin/fuzz_$t"
  work="$build_dir/corpus/$t"
  artifacts="$build_dir/artifacts/$t"
  summary="$build_dir/fuzz-summary-$t.txt"
  rm -rf "$artifacts"
  mkdir -p "$work" "$artifacts" "$seeds/$t"
  regressions=tests/fuzz/regressions/$t
  if [[ -d $regressions ]] && compgen -G "$regressions/[!.]*" >/dev/null; then
    echo "=== fuzz_$t: replaying $(ls "$regressions" | wc -l) regression inputs ==="
    "$bin" -runs=1 -rss_limit_mb=2048 -timeout="$timeout_s" "$regressions"/[!.]* >"$build_dir/replay-$t.log" 2>&1 ||
      { echo "fuzz_$t: REGRESSION input fails again (see $build_dir/replay-$t.log)"; status=1; }
  fi
  echo "=== fuzz_$t for ${seconds}s (slow unit: ${BWTHUMB_FUZZ_SLOW_CPU_MS} ms CPU, wall backstop: ${timeout_s}s) ==="
  log="$build_dir/fuzz-$t.log"
  : >"$log"
  start=$SECONDS
  execs=0
  runs=0
  while :; do
    left=$((seconds - (SECONDS - start)))
    ((left > 0)) || break
    set +e
    "$bin" -max_total_time="$left" -timeout="$timeout_s" -report_slow_units="$timeout_s" -rss_limit_mb=2048 \
      -max_len="$(max_len "$t")" -print_final_stats=1 -artifact_prefix="$artifacts/" "$work" "$seeds/$t" >>"$log" 2>&1
    rc=$?
    set -e
    runs=$((runs + 1))
    n=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | tail -1 | grep -o '[0-9]*$' || echo 0)
    execs=$((execs + ${n:-0}))
    ((rc == 0)) || status=1
    [[ -n "${BWTHUMB_FUZZ_CAMPAIGN:-}" && $rc != 0 ]] || break
    echo "--- fuzz_$t restarted after exit $rc ---" >>"$log"
  done
  cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 | grep -o '[0-9]*' || echo "?")
  units=$(ls "$work" | wc -l)
  crashes=$(ls "$artifacts" | grep -vc '^slow-unit-' || true)
  slow=$(ls "$artifacts" | grep -c '^slow-unit-' || true)
  ((slow == 0)) || status=1
  line="fuzz $t: ${execs} execs in $((SECONDS - start))s ($runs runs), coverage ${cov} edges, corpus ${units} inputs, artifacts ${crashes}, slow units ${slow}"
  echo "$line" | tee "$summary"
  if ((status != 0)); then
    grep -m1 -A30 'ERROR: \|runtime error\|deadly signal\|timeout after\|Slowest unit' "$log" || tail -40 "$log"
  fi
done
exit $status
