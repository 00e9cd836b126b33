#!/bin/bash
# The rest-radius estimate against the classic kNN on animation frames: path-traced
# references (1024 spp) of frames 0, 24 and 48 of the block slide and the glass sphere,
# both estimates rendered by `raymap animate` at the README's settings, and the
# comparison by region. Usage: docs/scripts/estimate_study.sh OUT_DIR (about 20 minutes
# on two cores).
set -euo pipefail
out=${1:?usage: estimate_study.sh OUT_DIR}
mkdir -p "$out"
cd "$(dirname "$0")/../.."
cargo build --release --bin raymap --example frame_reference
for pair in "slide cornell-box.gltf cornell-block-slide" "glass cornell-glass.gltf glass-sphere-caustics"; do
  set -- $pair
  name=$1 scene=scenes/$2 anim=animations/$3.json
  for f in 0 24 48; do
    [ -f "$out/$name-$f-ref.exr" ] ||
      ./target/release/examples/frame_reference "$scene" "$anim" "$f" "$out/$name-$f-ref.exr" 1024 256
  done
  for est in knn rest-radius; do
    mkdir -p "$out/$name-$est"
    ./target/release/raymap animate "$scene" --animation "$anim" --frames 0..49 --width 256 \
      --spp 4 --photons 100000 -o "$out/$name-$est/f_####.exr" --stats "$out/$name-$est.json" \
      --quiet --estimate "$est"
  done
  for f in 0 24 48; do
    for est in knn rest-radius; do
      printf '%s frame %s %s: ' "$name" "$f" "$est"
      ./target/release/raymap compare "$out/$name-$est/f_$(printf %04d "$f").exr" \
        "$out/$name-$f-ref.exr" --aov "$out/$name-$f-ref.aov.exr" --json |
        python3 -c 'import json,sys; r=json.load(sys.stdin)["regions"]; print(" ".join(f"{k} rel_mse {v["rel_mse"]:.4f} lum {v["lum_ratio"]:.4f}" for k,v in r.items()))'
    done
  done
done
