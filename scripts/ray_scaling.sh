#!/usr/bin/env bash
# Wall time of one grid on 1, 2 and 4 local Ray workers (issue #14): `targeted` at 20 iterations
# on the first 16 carracing-test instances, each run from an empty cache, not recorded.
set -euo pipefail
cd "$(dirname "$0")/.."
instances=$(seq -f "carracing-test-%03g" 0 15)
for workers in ${WORKERS:-1 2 4}; do
  export ROADSIDE_CACHE=$(mktemp -d)  # every cell is fitted
  start=$(date +%s.%N)
  .venv/bin/python -m roadside bench --suite carracing-test --instances $instances --attacks targeted \
    --victims carracing-ppo-bc --iterations 20 --backend ray --workers "$workers" --no-record
  end=$(date +%s.%N)
  echo "ray workers $workers wall $(echo "$end - $start" | bc) s"
  rm -rf "$ROADSIDE_CACHE"
done
