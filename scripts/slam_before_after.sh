#!/bin/bash
# MIT-CSAIL and Intel, two rover binaries back to back in one run:
#   scripts/slam_before_after.sh BEFORE_ROVER AFTER_ROVER
# prints, per binary, SLAM time per scan, real-time factor, loop closure's
# share, closures accepted, MIT's free floor (m², its central loop is closed
# under 930) and the Intel score on the scorable relations.
set -eu
cd "$(dirname "$0")/.."
out=$(mktemp -d)
for r in "$@"; do
    echo "== $r"
    "$r" slam tests/data/slam_mit_csail/mit-csail.clf.gz --out "$out/mit.yaml" | grep -E "loop closure|time:|tried"
    python3 - "$out/mit.pgm" <<'PY'
import sys
b = open(sys.argv[1], 'rb').read()
toks, i = [], 0
while len(toks) < 4:
    while b[i:i + 1].isspace():
        i += 1
    if b[i:i + 1] == b'#':
        while b[i:i + 1] != b'\n':
            i += 1
        continue
    j = i
    while not b[j:j + 1].isspace():
        j += 1
    toks.append(b[i:j])
    i = j
print("  MIT free floor: %.0f m²" % (b[i + 1:].count(254) * 0.05 * 0.05))
PY
    "$r" slam tests/data/slam_intel_lab/intel-corrected.log.gz --poses "$out/intel.txt" > /dev/null 2>&1
    "$r" slam --score tests/data/slam_intel_lab/intel.relations "$out/intel.txt" --time-offset 976052857.338 | grep -E "matched|translation" | sed 's/^/  Intel: /'
done
rm -rf "$out"
