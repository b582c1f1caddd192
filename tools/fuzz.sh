#!/usr/bin/env bash
# Builds (if needed) and runs every libFuzzer target (tests/fuzz, docs/bad-input.md) for a bounded
# time or number of runs, from the seed corpora in tests/fuzz/corpus/<target>/, and prints the
# executions and coverage of each. Exit status 1 when any target found a crash, leak, UB or timeout
# (the input is kept as <work>/<target>/crash-*, printed below).
#   tools/fuzz.sh [-t SECONDS | -r RUNS] [-s SEED] [-b BUILD_DIR] [-w WORK_DIR] [TARGET...]
#   default: -t 20 per target, a random seed, -b build-fuzz (configured with clang and -DOG_FUZZ=ON
#   if missing). -s fixes libFuzzer's seed: the same inputs in the same order on every run (CI).
set -uo pipefail
cd "$(dirname "$0")/.."
seconds=20 runs="" seed="" build=build-fuzz work=""
while getopts "t:r:s:b:w:" opt; do
  case $opt in
    t) seconds=$OPTARG ;;
    r) runs=$OPTARG ;;
    s) seed=$OPTARG ;;
    b) build=$OPTARG ;;
    w) work=$OPTARG ;;
    *) echo "usage: tools/fuzz.sh [-t SECONDS | -r RUNS] [-s SEED] [-b BUILD_DIR] [-w WORK_DIR] [TARGET...]" >&2; exit 2 ;;
  esac
done
shift $((OPTIND - 1))
if [[ ! -f $build/build.ninja ]]; then
  CC=clang CXX=clang++ cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DOG_FUZZ=ON \
    -DOG_BUILD_TESTS=OFF -DOG_BUILD_BENCH=OFF >/dev/null || exit 1
fi
cmake --build "$build" --target og_fuzz -j "$(nproc 2>/dev/null || echo 2)" >/dev/null || { echo "fuzz build failed" >&2; exit 1; }
work=${work:-$(mktemp -d /tmp/og-fuzz.XXXXXX)}
targets=("$@")
if [[ ${#targets[@]} -eq 0 ]]; then  # every target but the hunt-only ones (run those by name)
  for f in tests/fuzz/fuzz_*.cpp; do
    grep -q '^// fuzz.sh: hunt-only' "$f" && continue
    n=$(basename "$f" .cpp); targets+=("${n#fuzz_}")
  done
fi
limit=(-max_total_time="$seconds")
[[ -n $runs ]] && limit=(-runs="$runs")
[[ -n $seed ]] && limit+=(-seed="$seed")
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:allocator_may_return_null=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$PWD/tools/sanitizers/lsan.supp:print_suppressions=0}
failed=0
printf '%-14s %10s %8s %8s %6s  %s\n' target executions cov ft corpus result
for t in "${targets[@]}"; do
  exe=$build/tests/fuzz/fuzz_$t
  mkdir -p "$work/$t/corpus"
  cp -n tests/fuzz/corpus/"$t"/* "$work/$t/corpus/" 2>/dev/null
  rm -f "$work/$t/corpus/external.txt"
  if [[ -f tests/fuzz/corpus/$t/external.txt ]]; then  # seeds from installed packages
    grep -v '^#' "tests/fuzz/corpus/$t/external.txt" | while read -r seed; do
      [[ -f $seed ]] && cp -n "$seed" "$work/$t/corpus/"
    done
  fi
  log=$work/$t/log.txt
  (cd "$work/$t" && "$OLDPWD/$exe" "${limit[@]}" -timeout=10 -rss_limit_mb=2048 -max_len=65536 \
    -print_final_stats=1 -artifact_prefix="$work/$t/" corpus >"$log" 2>&1)
  rc=$?
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1)
  last=$(grep -E '^#[0-9]+' "$log" | tail -1)
  cov=$(sed -n 's/.* cov: \([0-9]*\).*/\1/p' <<<"$last")
  ft=$(sed -n 's/.* ft: \([0-9]*\).*/\1/p' <<<"$last")
  corp=$(sed -n 's/.* corp: \([0-9]*\).*/\1/p' <<<"$last")
  result=ok
  if [[ $rc -ne 0 ]]; then
    result="FAILED (rc $rc): $(ls "$work/$t"/crash-* "$work/$t"/leak-* "$work/$t"/timeout-* "$work/$t"/oom-* 2>/dev/null | head -1), log $log"
    failed=1
  fi
  printf '%-14s %10s %8s %8s %6s  %s\n' "$t" "${execs:-?}" "${cov:-?}" "${ft:-?}" "${corp:-?}" "$result"
done
echo "work folder: $work"
exit $failed
