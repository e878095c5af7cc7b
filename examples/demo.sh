#!/usr/bin/env bash
# The whole IDIPS loop in a few minutes: record door demonstrations in the simulator, repair
# examples/nice.asp with them, evaluate it before and after on seeded door trials, emit C and compile it
# with strict gcc flags, run a tiny C driver, and print where the report and the pictures are.
#   examples/demo.sh [OUT_DIR]   (default: ./demo-report)
set -euo pipefail
out="${1:-demo-report}"
exec idipsc demo --out "$out" --jobs "${JOBS:-2}"
