#!/usr/bin/env bash
# The README's frame strip: six frames of the Cornell box block-slide animation, each
# rendered alone (a frame rendered alone equals the same frame of a sequential run, bit for
# bit), side by side (docs/scripts/png_strip.py, Python 3 with numpy).
# Usage: docs/scripts/frame_strip.sh [OUT.png] (default docs/images/block-slide-strip.png)
set -euo pipefail
cd "$(dirname "$0")/../.."
out="${1:-docs/images/block-slide-strip.png}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cargo build --release --quiet
frames=(0 19 38 57 76 95)
for f in "${frames[@]}"; do
  target/release/raymap animate scenes/cornell-box.gltf \
    --animation animations/cornell-block-slide.json --frames "$f..$((f + 1))" \
    --width 256 --spp 16 --photons 200000 -o "$work/frame_####.png" --quiet
done
files=()
for f in "${frames[@]}"; do files+=("$(printf '%s/frame_%04d.png' "$work" "$f")"); done
python3 docs/scripts/png_strip.py "$work/strip.png" "${files[@]}"
mv "$work/strip.png" "$out"
echo "wrote $out"
