#!/usr/bin/env bash
# Vendors what the 3-D replay (skipsim run's replay.html) embeds, once, into the repository;
# the build and the tests never run it (they use the committed files), so neither needs
# Node.js nor the network. Re-run it to move to another three.js or to re-simplify the meshes.
#
# - orchestrator/skipsim/assets/three/three-replay.min.js: three.js (npm package `three`, version
#   THREE_VERSION) with its GLTFLoader and OrbitControls, bundled and minified by esbuild into
#   one classic script that defines the global `THREE` (a replay.html opens from disk, where a
#   browser refuses to load ES modules from other files); LICENSE and VERSION beside it.
# - models/data/meshes/: the visual meshes of Drake's model package (iiwa7 links 0-7, WSG 50
#   body and finger, from MODELS=DIR: a folder holding Drake's `iiwa_description` and
#   `wsg_50_description`, e.g. a checkout of github.com/RobotLocomotion/models) as binary glTF, simplified by gltfpack (npm `gltfpack`) to a quarter of
#   their triangles with 14-bit positions (KHR_mesh_quantization, which three's GLTFLoader
#   reads without a decoder): 3.9 MB of glTF + bin become about 0.4 MB.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
THREE_VERSION=${THREE_VERSION:-0.187.0}
MODELS=${MODELS:?set MODELS to the folder with Drake's iiwa_description and wsg_50_description}
MODELS=$(cd "$MODELS" && pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
npm init -y >/dev/null
npm install --silent --no-audit --no-fund "three@$THREE_VERSION" esbuild@0.28 gltfpack@1.3
cat >entry.js <<'JS'
export * from 'three';
export { GLTFLoader } from 'three/examples/jsm/loaders/GLTFLoader.js';
export { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';
JS
node_modules/.bin/esbuild entry.js --bundle --minify --format=iife --global-name=THREE \
    --legal-comments=none --outfile="$root/orchestrator/skipsim/assets/three/three-replay.min.js"
cp node_modules/three/LICENSE "$root/orchestrator/skipsim/assets/three/LICENSE"
echo "three $THREE_VERSION (npm), bundled with GLTFLoader and OrbitControls by esbuild $(node_modules/.bin/esbuild --version)" \
    >"$root/orchestrator/skipsim/assets/three/VERSION"

out=$root/models/data/meshes
mkdir -p "$out/iiwa7" "$out/wsg_50"
for i in 0 1 2 3 4 5 6 7; do
    node_modules/.bin/gltfpack -si 0.25 -i "$MODELS/iiwa_description/meshes/iiwa7/visual/link_$i.gltf" \
        -o "$out/iiwa7/link_$i.glb" >/dev/null
done
for m in wsg_body finger_with_tip; do
    node_modules/.bin/gltfpack -i "$MODELS/wsg_50_description/meshes/$m.gltf" -o "$out/wsg_50/$m.glb" >/dev/null
done
du -sh "$out" "$root/orchestrator/skipsim/assets/three/three-replay.min.js"
