#!/usr/bin/env bash
# Builds the libFuzzer targets with clang (ASan+UBSan, build-fuzz/ or $BWTHUMB_FUZZ_BUILD_DIR), writes
# seeds (synthetic scenes in every encoding + ../shared/corpus or $BWTHUMB_CORPUS when present),
# replays the checked-in crash regressions (tests/fuzz/regressions/TARGET/*), then fuzzes each
# target for SECONDS (default 30). Usage: scripts/fuzz.sh [SECONDS] [TARGET...]
# Long run:  scripts/fuzz.sh 14400            (4 h per target; the grown corpus is kept and reused)
# Summary lines ("fuzz TARGET: N execs ...") go to stdout and build-fuzz/fuzz-summary.txt.
# Exit status 1 when any target crashed; the reproducer is build-fuzz/artifacts/TARGET/crash-*.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-30}"
shift || true
targets=("$@")
if ((${#targets[@]} == 0)); then targets=(gltf params upload); fi
build_dir="${BWTHUMB_FUZZ_BUILD_DIR:-build-fuzz}"
corpus="${BWTHUMB_CORPUS:-../shared/corpus}"

bash scripts/install-deps.sh
cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++ \
  -DBWTHUMB_FUZZ=ON -DBWTHUMB_BUILD_BENCH=OFF >/dev/null
cmake --build "$build_dir" -j"${BWTHUMB_JOBS:-2}" --target make_fuzz_seeds $(printf 'fuzz_%s ' "${targets[@]}")

seeds="$build_dir/fuzz-seeds"
rm -rf "$seeds"
if [[ -d "$corpus" ]]; then
  "$build_dir/bin/make_fuzz_seeds" "$seeds" "$corpus"
else
  echo "fuzz: no corpus at $corpus; synthetic seeds only" >&2
  "$build_dir/bin/make_fuzz_seeds" "$seeds"
fi

export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1:allocator_may_return_null=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
summary="$build_dir/fuzz-summary.txt"
: >"$summary"
status=0
for t in "${targets[@]}"; do
  bin="$build_dir/bin/fuzz_$t"
  work="$build_dir/corpus/$t"
  artifacts="$build_dir/artifacts/$t"
  mkdir -p "$work" "$artifacts"
  regressions=tests/fuzz/regressions/$t
  if [[ -d $regressions ]] && compgen -G "$regressions/*" >/dev/null; then
    echo "=== fuzz_$t: replaying $(ls "$regressions" | wc -l) regression inputs ==="
    "$bin" -runs=1 -rss_limit_mb=2048 "$regressions"/* >"$build_dir/replay-$t.log" 2>&1 ||
      { echo "fuzz_$t: REGRESSION input crashes again (see $build_dir/replay-$t.log)"; status=1; }
  fi
  echo "=== fuzz_$t for ${seconds}s ==="
  log="$build_dir/fuzz-$t.log"
  set +e
  "$bin" -max_total_time="$seconds" -timeout=20 -rss_limit_mb=2048 -max_len=1100000 -print_final_stats=1 \
    -artifact_prefix="$artifacts/" "$work" "$seeds/$t" >"$log" 2>&1
  rc=$?
  set -e
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo "?")
  cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 | grep -o '[0-9]*' || echo "?")
  units=$(ls "$work" | wc -l)
  crashes=$(ls "$artifacts" | wc -l)
  line="fuzz $t: ${execs} execs in ${seconds}s, coverage ${cov} edges, corpus ${units} inputs, artifacts ${crashes}, exit ${rc}"
  echo "$line" | tee -a "$summary"
  if ((rc != 0)); then
    status=1
    grep -m1 -A30 'ERROR: \|runtime error\|deadly signal\|timeout after' "$log" || tail -40 "$log"
  fi
done
exit $status
