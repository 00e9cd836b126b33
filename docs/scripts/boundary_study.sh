#!/usr/bin/env bash
# Reproduces the figures of docs/results.md on the reference Cornell box.
# Usage: docs/scripts/boundary_study.sh OUT_DIR   (needs ../shared/reference beside the checkout)
set -euo pipefail
cd "$(dirname "$0")/../.."
out=${1:?output directory}
mkdir -p "$out"
ref=../shared/reference/cornell_box
cargo build --release --quiet
rm_=target/release/raymap
common=(--width 256 --height 256 --spp 4 --seed 7 --quiet --json)

run() { # name, extra args...
  local name=$1; shift
  for aov in total indirect; do
    local flag=(); [ "$aov" = indirect ] && flag=(--aov indirect)
    "$rm_" render "$ref/scene.gltf" "${common[@]}" "${flag[@]}" "$@" -o "$out/$name.$aov.exr" > "$out/$name.$aov.render.json"
    "$rm_" compare "$out/$name.$aov.exr" "$ref/$aov.exr" --aov "$ref/aov.exr" --json \
      --error-map "$out/$name.$aov.error.png" --error-scale 0.25 > "$out/$name.$aov.compare.json"
  done
  echo "$name done" >&2
}

# Boundary bias at equal photon count and k.
run raymap-disc --integrator raymap --domain disc --photons 200000 --k 50
run raymap-hemisphere --integrator raymap --domain hemisphere --photons 200000 --k 50
run photonmap --integrator photonmap --photons 200000 --k 50
run photonmap-fg16 --integrator photonmap --final-gather 16 --photons 200000 --k 50
run raymap-fg16 --integrator raymap --final-gather 16 --photons 200000 --k 50
# Convergence with the photon count.
for n in 50000 800000; do run raymap-disc-$n --integrator raymap --photons $n --k 50; done
# Ray extension past the end point.
for e in 0 0.001 0.005 0.01 0.02 0.05; do run raymap-ext-$e --integrator raymap --photons 200000 --k 50 --extension $e; done
