#!/usr/bin/env bash
# The schema only grows: each released version must conform to the current one (flatc --conform
# fails on removed, renamed, retyped or renumbered fields and on reordered union members).
set -euo pipefail
dir=$1
status=0
for old in "$dir"/released/*.fbs; do
  if flatc --conform "$old" "$dir/fusion.fbs"; then
    echo "ok: fusion.fbs conforms to $(basename "$old")"
  else
    echo "FAIL: fusion.fbs breaks $(basename "$old")"
    status=1
  fi
done
exit $status
