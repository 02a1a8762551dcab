#!/usr/bin/env bash
# Byte identity of every corpus thumbnail between a base revision and the working tree: builds the
# `bwthumb` CLI of REV (default: main's merge base, HEAD~1 when on main) in a temporary worktree,
# renders the corpus at 64, 256 and 1024 px in png, gray and svg with both binaries, and compares
# every file byte for byte. Prints one line per differing file and a summary; exits 1 on any
# difference. For refactors that must not change a pixel (issue: the styles architecture).
#
#   bash scripts/byte-identity.sh [REV] [--old-bin PATH]   # PATH: use a prebuilt old CLI instead
set -euo pipefail
cd "$(dirname "$0")/.."
rev="" old_bin=""
while (($#)); do
  case "$1" in
    --old-bin) old_bin="$2"; shift 2 ;;
    *) rev="$1"; shift ;;
  esac
done
corpus="${BWTHUMB_CORPUS:-$PWD/../shared/corpus}/valid"
[[ -d "$corpus" ]] || { echo "byte-identity: no corpus at $corpus (set BWTHUMB_CORPUS)"; exit 2; }
work="$(mktemp -d /tmp/bwthumb-identity.XXXXXX)"
trap 'git worktree remove --force "$work/src" >/dev/null 2>&1 || true; rm -rf "$work"' EXIT
if [[ -z "$old_bin" ]]; then
  rev="${rev:-HEAD~1}"
  git worktree add --detach "$work/src" "$rev" >/dev/null
  BWTHUMB_BUILD_DIR="$work/build" BWTHUMB_TARGETS=bwthumb bash "$work/src/scripts/build.sh" >/dev/null
  old_bin="$work/build/bin/bwthumb"
fi
BWTHUMB_TARGETS=bwthumb bash scripts/build.sh >/dev/null
new_bin="${BWTHUMB_BUILD_DIR:-build}/bin/bwthumb"
for side in old new; do
  bin="$old_bin"; [[ $side == new ]] && bin="$new_bin"
  "$bin" batch "$corpus" "$work/$side" --sizes 64,256,1024 --formats png,gray,svg -j 2 >/dev/null 2>&1
done
files=0 differ=0
while IFS= read -r -d '' f; do
  rel="${f#"$work/old/"}"
  files=$((files + 1))
  if ! cmp -s "$f" "$work/new/$rel"; then echo "differs: $rel"; differ=$((differ + 1)); fi
done < <(find "$work/old" -type f \( -name '*.png' -o -name '*.svg' \) -print0)
new_files=$(find "$work/new" -type f \( -name '*.png' -o -name '*.svg' \) | wc -l)
echo "byte-identity: $files files compared, $differ differ, new side has $new_files files"
((differ == 0 && files == new_files && files > 0))
