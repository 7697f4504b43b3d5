#!/usr/bin/env bash
# Measured wall time of targeted on three carracing-test instances (left, straight, right), one worker.
cd "$(dirname "$0")/.."
export ROADSIDE_CACHE=${ROADSIDE_CACHE:-$(mktemp -d)}  # an empty cache: every cell is fitted
for it in 200 1000; do
  start=$(date +%s.%N)
  .venv/bin/python -m roadside bench --suite carracing-test --instances carracing-test-000 carracing-test-001 carracing-test-003 \
    --attacks targeted --victims carracing-ppo-bc --iterations $it --workers 1
  end=$(date +%s.%N)
  echo "iterations $it wall $(echo "$end - $start" | bc) s"
done
