#!/usr/bin/env bash
# The NHP accuracy benchmark of docs/nhp.md ("End to end, 20 random poses"): 20 simulated
# photographs of the sample (10 ceramic markers of 4 mm, seed 7; roll, pitch, yaw uniform in +-10
# degrees from Python's random.seed(2026)), then `nhp evaluate` against the first one's CT, and the
# total rotation error (the norm of the three angle errors) per photograph: mean and max. Twice: the
# CT spheres' diameter measured by each fit (the default), and given (--marker-diameter-mm 4).
#   tools/nhp-accuracy.sh OUT_DIR [extra `nhp simulate` options, e.g. --slice-mm 3]
# Needs a built orthoguide (build/app/orthoguide, or $ORTHOGUIDE) and python3. About 2 minutes.
set -euo pipefail
out=${1:?usage: tools/nhp-accuracy.sh OUT_DIR [nhp simulate options]}
shift
bin=${ORTHOGUIDE:-$(dirname "$0")/../build/app/orthoguide}
[[ -x $bin ]] || { echo "nhp-accuracy: no orthoguide at $bin (build first, or set ORTHOGUIDE)"; exit 1; }
rm -rf "$out"
mkdir -p "$out"
python3 -c '
import random
random.seed(2026)
for i in range(1, 21): print(i, *(round(random.uniform(-10, 10), 2) for _ in range(3)))
' | while read -r i r p y; do
  "$bin" nhp simulate --markers 10 --seed 7 --diameter-mm 4 --pose="$r,$p,$y" "$@" --out "$out/sim-$i" >/dev/null
done
total() {
  awk -v what="$1" '/^sim-/ { r = $4; p = $6; y = $8; t = sqrt(r * r + p * p + y * y); s += t; n++; if (t > m) m = t }
       END { if (n) printf "%s: total rotation error over %d photographs: mean %.3f deg, max %.3f deg\n", what, n, s / n, m }' "$2"
}
"$bin" nhp evaluate --dir "$out" --volume "$out/sim-1/ct_markers.nii.gz" --out "$out" | tee "$out/evaluate.txt"
total "diameter fitted" "$out/evaluate.txt"
echo
"$bin" nhp evaluate --dir "$out" --volume "$out/sim-1/ct_markers.nii.gz" --marker-diameter-mm 4 --out "$out/known-diameter" |
  tee "$out/evaluate-known-diameter.txt"
total "diameter fitted" "$out/evaluate.txt"
total "diameter known (4 mm)" "$out/evaluate-known-diameter.txt"
