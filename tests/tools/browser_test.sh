#!/usr/bin/env bash
# Runs web_viewer/test/browser_test.mjs: fusion-serve serving the built viewer, fusion-replay
# feeding it a real capture, Chromium headless checking the page and the WebXR client mode.
# Usage: browser_test.sh BUILD_DIR DATA_DIR
set -euo pipefail
build=$(cd "$1" && pwd)
data=$(cd "$2" 2> /dev/null && pwd || echo "$2")
root=$(cd "$(dirname "$0")/../.." && pwd)
clip=$( (find "$data" -name '*walk*.bvh' -path '*bandai*' 2> /dev/null || true) | sort | sed -n 1p)
if [ -z "$clip" ]; then
  echo "captures not unpacked under $data: skipped"
  exit 77  # SKIP_RETURN_CODE (tests/CMakeLists.txt)
fi
if [ ! -x /usr/bin/chromium ]; then
  echo "FAIL: /usr/bin/chromium is missing (tools/setup.sh installs it)"
  exit 1
fi
# The tests' small SMPL-X model (3,000 vertices about the default skeleton's joints): the mesh.
# Its fingertips are the distal finger joints' vertices (vertex i sits on joint i).
tmp=$(mktemp -d)
smplx=$tmp/test_smplx.npz
"$build/bin/fusion-test-smplx" "$smplx" 3000
echo '{"fingertip_vertices": [39, 27, 30, 36, 33, 54, 42, 45, 51, 48]}' > "$tmp/tips.json"
cd "$root/web_viewer"
node test/browser_test.mjs --bin "$build/bin" --web-root "$build/web_viewer/dist" --clip "$clip" \
  --screenshot "$build/web_viewer/screenshot.png" --smplx "$smplx" --smplx-config "$tmp/tips.json" \
  --mesh-screenshot "$build/web_viewer/screenshot_mesh.png"
