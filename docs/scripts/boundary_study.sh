#!/usr/bin/env bash
# Reproduces the figures of docs/results.md.
# Usage: docs/scripts/boundary_study.sh OUT_DIR [cornell|shelves|plates|all]
# The Cornell box is compared with the independent reference in ../shared/reference; the
# shelves and plates scenes with our path tracer at 1024 spp (rendered into
# OUT_DIR/NAME-ref once).
set -euo pipefail
cd "$(dirname "$0")/../.."
out=${1:?output directory}
which=${2:-all}
mkdir -p "$out"
cargo build --release --quiet
bin=target/release/raymap
common=(--width 256 --height 256 --spp 4 --seed 7 --quiet --json)

run() { # scene, reference dir, name, extra args...
  local scene=$1 ref=$2 name=$3; shift 3
  # Resumable: finished renders are not made again.
  for aov in total indirect; do
    [ -f "$out/$name.$aov.compare.json" ] && continue
    local flag=(); [ "$aov" = indirect ] && flag=(--aov indirect)
    "$bin" render "$scene" "${common[@]}" "${flag[@]}" "$@" -o "$out/$name.$aov.exr" > "$out/$name.$aov.render.json"
    "$bin" compare "$out/$name.$aov.exr" "$ref/$aov.exr" --aov "$ref/aov.exr" --json \
      --error-map "$out/$name.$aov.error.png" --error-scale 0.5 > "$out/$name.$aov.compare.json"
  done
  [ -f "$out/$name.png" ] || "$bin" render "$scene" "${common[@]}" "$@" -o "$out/$name.png" > /dev/null
  echo "$name done" >&2
}

methods() { # scene, reference dir, prefix
  local s=$1 r=$2 p=$3
  run "$s" "$r" "$p-raymap-disc" --integrator raymap --domain disc --photons 200000 --k 50
  run "$s" "$r" "$p-raymap-hemisphere" --integrator raymap --domain hemisphere --photons 200000 --k 50
  run "$s" "$r" "$p-photonmap" --integrator photonmap --photons 200000 --k 50
  run "$s" "$r" "$p-photonmap-fg16" --integrator photonmap --final-gather 16 --photons 200000 --k 50
}

if [ "$which" = cornell ] || [ "$which" = all ]; then
  ref=../shared/reference/cornell_box
  methods "$ref/scene.gltf" "$ref" cornell
  # Convergence with the photon count.
  for n in 50000 800000; do
    run "$ref/scene.gltf" "$ref" "cornell-raymap-disc-$n" --integrator raymap --photons $n --k 50
  done
  # Rays indexed past their end point (the default is 1 cm here).
  for e in 0 0.0001 0.001 0.005 0.02 0.05 radius; do
    run "$ref/scene.gltf" "$ref" "cornell-raymap-ext-$e" --integrator raymap --photons 200000 --k 50 --extension $e
  done
fi

# Scenes compared with our path tracer at 1024 spp (rendered into OUT_DIR/NAME-ref once).
own_reference() { # scene, name
  local scene=$1 ref=$out/$2-ref
  mkdir -p "$ref"
  for aov in total indirect; do
    local flag=(); [ "$aov" = indirect ] && flag=(--aov indirect)
    [ -f "$ref/$aov.exr" ] || "$bin" render "$scene" --integrator path --width 256 --height 256 \
      --spp 1024 --seed 11 "${flag[@]}" --quiet -o "$ref/$aov.exr"
  done
  [ -f "$ref/aov.exr" ] || "$bin" render "$scene" --aov geometry --width 256 --height 256 --quiet -o "$ref/aov.exr"
  methods "$scene" "$ref" "$2"
}

if [ "$which" = shelves ] || [ "$which" = all ]; then
  own_reference scenes/cornell-shelves.gltf shelves
fi

if [ "$which" = plates ] || [ "$which" = all ]; then
  own_reference scenes/cornell-plates.gltf plates
  # A larger neighbourhood: less noise, more boundary bias.
  ref=$out/plates-ref
  for k in 200; do
    run scenes/cornell-plates.gltf "$ref" "plates-raymap-disc-k$k" --integrator raymap --photons 200000 --k $k
    run scenes/cornell-plates.gltf "$ref" "plates-raymap-hemisphere-k$k" --integrator raymap --domain hemisphere --photons 200000 --k $k
    run scenes/cornell-plates.gltf "$ref" "plates-photonmap-k$k" --integrator photonmap --photons 200000 --k $k
    run scenes/cornell-plates.gltf "$ref" "plates-photonmap-fg16-k$k" --integrator photonmap --final-gather 16 --photons 200000 --k $k
  done
  # Rays extended about as far as that neighbourhood's radius (≈ 2.6 cm).
  run scenes/cornell-plates.gltf "$ref" "plates-raymap-disc-k200-ext0.03" --integrator raymap --photons 200000 --k 200 --extension 0.03
  run scenes/cornell-plates.gltf "$ref" "plates-raymap-hemisphere-k200-ext0.03" --integrator raymap --domain hemisphere --photons 200000 --k 200 --extension 0.03
  # Rays extended by each estimate's own radius.
  run scenes/cornell-plates.gltf "$ref" "plates-raymap-disc-extradius" --integrator raymap --photons 200000 --k 50 --extension radius
  for d in disc hemisphere; do
    run scenes/cornell-plates.gltf "$ref" "plates-raymap-$d-k200-extradius" --integrator raymap --domain $d --photons 200000 --k 200 --extension radius
  done
  # Wider still.
  run scenes/cornell-plates.gltf "$ref" "plates-raymap-hemisphere-k400-extradius" --integrator raymap --domain hemisphere --photons 200000 --k 400 --extension radius
  run scenes/cornell-plates.gltf "$ref" "plates-photonmap-k400" --integrator photonmap --photons 200000 --k 400
fi
