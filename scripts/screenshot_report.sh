#!/usr/bin/env bash
# Opens a study report's index.html in headless Chromium (Debian's `chromium` package) and saves a
# full-page screenshot beside it: the check that the static page renders from disk.
#   scripts/screenshot_report.sh runs/study-quick/report [out.png]
set -euo pipefail
dir=${1:?usage: $0 REPORT_DIR [OUT.png]}
out=${2:-$dir/index.png}
page=$(realpath "$dir/index.html")
[ -f "$page" ] || { echo "no $dir/index.html: run drdp report first" >&2; exit 1; }
browser=$(command -v chromium || command -v chromium-browser || command -v google-chrome || true)
[ -n "$browser" ] || { echo "no Chromium found: apt install chromium" >&2; exit 1; }
profile=$(mktemp -d)
trap 'rm -rf "$profile"' EXIT
"$browser" --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
  --disable-background-networking --disable-component-update --disable-sync \
  --user-data-dir="$profile" --window-size=1400,2400 --screenshot="$(realpath -m "$out")" \
  "file://$page" >/dev/null 2>&1
[ -s "$out" ] || { echo "Chromium wrote no screenshot" >&2; exit 1; }
echo "screenshot: $out"
