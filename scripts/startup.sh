#!/usr/bin/env bash
# Start-up of a `bwthumb render` process (docs/perf/floor.md, "Start-up"): a model with no
# triangles, so the process exits right after reading its input, against a trivial C++ program
# (iostream, nothing else) measured in the same run, interleaved. Per binary: shared objects
# loaded, instructions executed in user space (valgrind callgrind, load-independent), and the
# medians of task-clock and elapsed time over --reps runs (perf stat, else /usr/bin/time).
#
#   bash scripts/startup.sh [--bin build/bin/bwthumb] [--reps 30] [--rounds 3]
set -euo pipefail
cd "$(dirname "$0")/.."
bin="${BWTHUMB_BUILD_DIR:-build}/bin/bwthumb" reps=30 rounds=3
while (($#)); do
  case "$1" in
    --bin) bin="$2"; shift 2 ;;
    --reps) reps="$2"; shift 2 ;;
    --rounds) rounds="$2"; shift 2 ;;
    *) echo "startup: unknown option $1" >&2; exit 2 ;;
  esac
done
[[ -x "$bin" ]] || { echo "startup: no binary $bin (build the bwthumb target)" >&2; exit 2; }
work="$(mktemp -d /tmp/bwthumb-startup.XXXXXX)"
trap 'rm -rf "$work"' EXIT
printf '#include <iostream>\nint main() { std::cout << ""; return 0; }\n' > "$work/trivial.cpp"
"${CXX:-c++}" -O2 "$work/trivial.cpp" -o "$work/trivial"
printf 'solid empty\nendsolid empty\n' > "$work/empty.stl"
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg); $(nproc) cores; $rounds rounds of $reps runs"
run() {  # prints "task_ms elapsed_ms" of one perf stat -r batch
  { perf stat -x, -e task-clock -r "$reps" "$@" 2>&1 >/dev/null || true; } | awk -F, '/task-clock/ {t=$1} END {printf "%.2f ", t}'
  local t0 t1
  t0=$(date +%s%N)
  for ((i = 0; i < reps; ++i)); do "$@" >/dev/null 2>&1 || true; done
  t1=$(date +%s%N)
  awk -v a="$t0" -v b="$t1" -v n="$reps" 'BEGIN {printf "%.2f\n", (b - a) / 1e6 / n}'
}
declare -A task elapsed
for ((r = 0; r < rounds; ++r)); do
  for who in trivial bwthumb; do
    if [[ $who == trivial ]]; then cmd=("$work/trivial"); else cmd=("$bin" render "$work/empty.stl" -o "$work/out.png"); fi
    read -r t e < <(run "${cmd[@]}")
    task[$who]+="$t " elapsed[$who]+="$e "
  done
done
median() { tr ' ' '\n' | grep . | sort -g | awk '{v[NR]=$1} END {print v[int((NR+1)/2)]}'; }
echo "| binary | shared objects | user instructions (M) | task-clock ms | elapsed ms | ÷ trivial (elapsed) |"
echo "|---|---|---|---|---|---|"
te=$(echo "${elapsed[trivial]}" | median)
for who in trivial bwthumb; do
  if [[ $who == trivial ]]; then cmd=("$work/trivial"); else cmd=("$bin" render "$work/empty.stl" -o "$work/out.png"); fi
  objs=$(ldd "${cmd[0]}" | grep -c '=>\|ld-linux')
  ir="-"
  if command -v valgrind >/dev/null; then
    ir=$({ valgrind --tool=callgrind --callgrind-out-file=/dev/null "${cmd[@]}" 2>&1 || true; } | awk '/Collected/ {printf "%.1f", $4 / 1e6}')
  fi
  e=$(echo "${elapsed[$who]}" | median)
  echo "| $who | $objs | $ir | $(echo "${task[$who]}" | median) | $e | $(awk -v a="$e" -v b="$te" 'BEGIN {printf "%.1f", a / b}') |"
done
