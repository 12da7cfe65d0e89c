#!/usr/bin/env bash
# Cold start of `quadrobust run` (empty kernel cache) and warm start (cache filled).
# Run from the repository root with the package installed:  bash benchmarks/cold_start.sh
set -euo pipefail
out=$(mktemp -d)
find "$(python -c 'import quadrobust, os; print(os.path.dirname(quadrobust.__file__))')" \
  -name '*.nbi' -o -name '*.nbc' | xargs -r rm -f
s=$(date +%s.%N); quadrobust run scenario1 -c pidsmc --out "$out/cold" >/dev/null; e=$(date +%s.%N)
echo "cold (kernels compiled): $(echo "$e - $s" | bc) s"
s=$(date +%s.%N); quadrobust run scenario1 -c pidsmc --out "$out/warm" >/dev/null; e=$(date +%s.%N)
echo "warm (kernel cache hit): $(echo "$e - $s" | bc) s"
rm -rf "$out"
