#!/bin/sh
# The operators' page in Debian's chromium: installs puppeteer-core from the npm registry into
# CACHE_DIR (PUPPETEER_SKIP_DOWNLOAD: it drives the browser installed by apt, none is
# downloaded), then runs the Catch2 test TEST_BIN with it.
# usage: hmi_web_test.sh TEST_BIN CHECKER_MJS CACHE_DIR
# Exit 77 (skipped) when chromium, node, npm or the registry is unavailable.
set -u
test_bin=${1:?usage}; checker=${2:?usage}; cache=${3:?usage}
for tool in /usr/bin/node /usr/bin/chromium; do
  if [ ! -x "$tool" ]; then echo "SKIP: $tool is not installed"; exit 77; fi
done
if ! command -v npm >/dev/null 2>&1; then echo "SKIP: npm is not installed"; exit 77; fi
mkdir -p "$cache" || exit 1
if [ ! -d "$cache/node_modules/puppeteer-core" ]; then
  if ! (cd "$cache" && PUPPETEER_SKIP_DOWNLOAD=1 timeout 300 npm install --no-audit --no-fund --no-save \
        puppeteer-core@24 >npm-install.log 2>&1); then
    echo "SKIP: npm install puppeteer-core failed (no network?); see $cache/npm-install.log"
    tail -5 "$cache/npm-install.log"
    exit 77
  fi
fi
echo "puppeteer-core $(sed -n 's/.*"version": *"\([^"]*\)".*/\1/p' "$cache/node_modules/puppeteer-core/package.json" | head -1), $(/usr/bin/chromium --version 2>/dev/null)"
# The checker runs from the cache so that its import resolves to the package installed there.
cp "$checker" "$cache/hmi_web_check.mjs" || exit 1
FLATSIGHT_PUPPETEER_DIR="$cache" exec "$test_bin"
