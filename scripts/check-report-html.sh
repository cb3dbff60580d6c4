#!/usr/bin/env bash
# Opens a run directory's report.html in headless Chromium and checks what a reader would
# see: every figure decoded by the browser (the page counts them into
# data-figures-rendered on <body>), and a full-page screenshot that is not blank.
#
#   scripts/check-report-html.sh RUN_DIR [SCREENSHOT.png]
#
# Needs Debian's Chromium (`apt-get install chromium`; or set CHROMIUM=/path/to/chrome).
# Exit status: 0 all good, 1 a check failed, 2 bad usage or no browser.
set -euo pipefail

usage() { echo "usage: $0 RUN_DIR [SCREENSHOT.png]" >&2; exit 2; }
[[ $# -ge 1 && $# -le 2 ]] || usage
run_dir=$1
page="$run_dir/report.html"
[[ -f $page ]] || { echo "$0: $page: missing (runs write it at their end; 'swarm report $run_dir' rewrites it)" >&2; exit 2; }
page=$(cd "$(dirname "$page")" && pwd)/report.html
shot=${2:-$run_dir/report-screenshot.png}

chromium=${CHROMIUM:-$(command -v chromium || command -v chromium-browser || true)}
[[ -n $chromium && -x $chromium ]] || {
    echo "$0: no Chromium found; install Debian's with 'apt-get install chromium' or set CHROMIUM" >&2
    exit 2
}

profile=$(mktemp -d)
trap 'rm -rf "$profile"' EXIT
# The flags keep a headless Chromium off the network (this machine refuses its background
# connections) and let it run as root in a container.
flags=(--headless --no-sandbox --disable-gpu --disable-quic --no-first-run
    --disable-background-networking --disable-component-update --disable-sync
    --hide-scrollbars "--user-data-dir=$profile")

expected=$(grep -o '<figure ' "$page" | wc -l)
[[ $expected -gt 0 ]] || { echo "FAIL: $page has no figures" >&2; exit 1; }

dom=$(timeout 120 "$chromium" "${flags[@]}" --virtual-time-budget=10000 --dump-dom "file://$page" 2>/dev/null)
rendered=$(grep -o 'data-figures-rendered="[0-9]*/[0-9]*"' <<<"$dom" | head -1 | grep -o '[0-9]*/[0-9]*' || true)
if [[ $rendered != "$expected/$expected" ]]; then
    echo "FAIL: Chromium rendered ${rendered:-no count of} figures, the page has $expected" >&2
    exit 1
fi
echo "ok: Chromium decoded $rendered figures"

timeout 120 "$chromium" "${flags[@]}" --window-size=1400,9000 "--screenshot=$shot" "file://$page" >/dev/null 2>&1
[[ -s $shot ]] || { echo "FAIL: no screenshot written to $shot" >&2; exit 1; }
python3 "$(dirname "$0")/png_ink.py" "$shot"
