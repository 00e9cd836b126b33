#!/usr/bin/env bash
# Runs each input of hostile_inputs.py through `raymap render` (8x8, 1 spp, 2,000 photons;
# the huge-wall Cornell box with 100,000): exit status, wall time, peak RSS, the error.
# Usage: docs/scripts/hostile_inputs.sh [OUT_DIR]  (from the repository's root, after
# `cargo build --release`).
set -u
out=${1:-hostile}
raymap=$(pwd)/target/release/raymap
python3 docs/scripts/hostile_inputs.py "$out" >/dev/null
cd "$out"
for f in scale.gltf sparse.gltf bombs.gltf bigwall.gltf instances-same.gltf \
  instances-distinct.gltf repeated.gltf scene/fifo.gltf scene/zero.gltf scene/dotdot.gltf \
  scene/pct.gltf scene/abs.gltf scene/passwd.gltf scene/proc.gltf dag.gltf; do
  photons=2000
  [ "$f" = bigwall.gltf ] && photons=100000
  /usr/bin/time -f "%e %M" -o time.txt timeout 300 "$raymap" render "$f" --width 8 --height 8 \
    --spp 1 --photons "$photons" -o out.png --quiet >/dev/null 2>err.txt
  rc=$?
  read -r secs kb < <(tail -n 1 time.txt)
  printf "%-26s exit %3s %7.2f s %8.1f MiB  %s\n" "$f" "$rc" "$secs" \
    "$(awk -v k="$kb" 'BEGIN { print k / 1024 }')" "$(grep -m1 error err.txt | cut -c1-110)"
done
