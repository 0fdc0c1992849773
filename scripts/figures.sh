#!/usr/bin/env bash
# Redraw every picture the README and docs/ show (docs/images/*), from a plan made now, and
# rewrite the numbers the README quotes (scripts/readme_numbers.py; the README's own run,
# tests/test_readme.py, leaves its timings in out/readme_timings.json):
#   make figures        (or: bash scripts/figures.sh)
# The Sussman anomaly is planned on panda_blocks with a fixed seed, bounded by work
# (--deterministic), so the plan and its pictures do not depend on the machine's load.
# The browser-view screenshot needs Debian's chromium (headless).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
# shellcheck disable=SC1091
source ./env.sh
IMAGES="$ROOT/docs/images"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
plan="$work/sussman.tmp"   # the pictures' titles name the file: sussman.tmp

say() { printf '[figures] %s\n' "$*"; }

say "planning the Sussman anomaly on panda_blocks (seed 0, deterministic)"
tmkit plan --scene panda_blocks --goal "(and (on block_a block_b) (on block_b block_c))" \
  --seed 0 --deterministic -o "$plan" >/dev/null
tmkit check "$plan" --scene panda_blocks >/dev/null

say "docs/images/sussman_storyboard.png"
tmkit render "$plan" --scene panda_blocks -o "$IMAGES/sussman_storyboard.png"
say "docs/images/sussman.gif"
tmkit render "$plan" --scene panda_blocks -o "$IMAGES/sussman.gif"
say "docs/images/sussman_joints.png"
tmkit plot "$plan" --scene panda_blocks -o "$IMAGES/sussman_joints.png"
say "README.md: the numbers it quotes, from this plan, the code, the last README run (scripts/readme_numbers.py)"
python scripts/readme_numbers.py update --plan "$plan"
say "docs/images/view.png"
tmkit view "$plan" --scene panda_blocks --port 0 --at 4.2 --screenshot "$IMAGES/view.png"
say "done: $(cd "$IMAGES" && ls | tr '\n' ' ')"
