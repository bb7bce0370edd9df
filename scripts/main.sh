#!/usr/bin/env bash
# The main job from a fresh clone: set-up, then the paper's tensile test (L = 30, W = 10,
# kappa = 0.16, chi = 3.7, d_T = 0.1, 0.1 % of L per step) until the strip breaks.
# Writes results/stretch/{curve.csv,events.csv,summary.json,snapshots/,frames/,fig2_necking.png,fig3_slip_lines.png};
# frames/ holds a frame every 0.02 of stretch to the rupture, for `tissue animate results/stretch`
# (the movie) and `tissue export results/stretch --vtk` (ParaView).
# Extra arguments go to `tissue stretch` (see `tissue stretch --help`).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/tissue stretch --out results/stretch --frames-every 0.02 "$@"
