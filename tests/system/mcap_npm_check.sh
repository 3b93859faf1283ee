#!/bin/sh
# Cross-check of McapWriter with a reader nobody here wrote: the MCAP TypeScript library from npm.
# usage: mcap_npm_check.sh MCAP_SAMPLE CHECKER_MJS CACHE_DIR [FLATSIGHT]
# With FLATSIGHT (the command line), also a recording of emulated frames and speed as the recorder
# writes them (`flatsight simulate --record`): @mcap/core's channels, schemas, counts and bytes
# must equal `flatsight recording info --json`'s.
# Exit 77 (skipped) when npm, node or the registry is unavailable.
set -u
sample=${1:?usage}; checker=${2:?usage}; cache=${3:?usage}; flatsight=${4:-}
node=/usr/bin/node
if [ ! -x "$node" ]; then echo "SKIP: Debian's nodejs ($node) is not installed"; exit 77; fi
if ! command -v npm >/dev/null 2>&1; then echo "SKIP: npm is not installed"; exit 77; fi
mkdir -p "$cache" || exit 1
if [ ! -d "$cache/node_modules/@mcap/core" ] || [ ! -d "$cache/node_modules/@mcap/nodejs" ]; then
  if ! (cd "$cache" && timeout 300 npm install --no-audit --no-fund --no-save \
        @mcap/core @mcap/nodejs >npm-install.log 2>&1); then
    echo "SKIP: npm install @mcap/core @mcap/nodejs failed (no network?); see $cache/npm-install.log"
    tail -5 "$cache/npm-install.log"
    exit 77
  fi
fi
echo "@mcap/core $(sed -n 's/.*"version": *"\([^"]*\)".*/\1/p' "$cache/node_modules/@mcap/core/package.json" | head -1)"
# The checker runs from the cache so that its imports resolve to the packages installed there.
cp "$checker" "$cache/mcap_npm_check.mjs" || exit 1
file="$cache/sample.mcap"
"$sample" write "$file" || { echo "FAIL: McapWriter could not write $file"; exit 1; }
ours=$("$sample" summary "$file") || { echo "FAIL: McapReader rejects $file: $ours"; exit 1; }
theirs=$("$node" "$cache/mcap_npm_check.mjs" "$file") || { echo "FAIL: @mcap/core: $theirs"; exit 1; }
echo "McapReader: $ours"
echo "@mcap/core: $theirs"
"$node" -e '
const util = require("node:util");
const a = JSON.parse(process.argv[1]), b = JSON.parse(process.argv[2]);
if (!util.isDeepStrictEqual(a, b)) { console.log("FAIL: the two readers disagree"); process.exit(1); }
if (!a.read_all || !a.crc_validated || a.message_count === 0) { console.log("FAIL: not read whole"); process.exit(1); }
console.log("PASS: both readers agree on " + a.message_count + " messages on " + a.channels.length + " channels");
' "$ours" "$theirs"
[ $? -eq 0 ] || exit 1
# The checker's CRC validation is live: a byte flipped inside the first chunk must be refused.
"$node" -e '
const fs = require("node:fs");
const b = fs.readFileSync(process.argv[1]);
b[100000] ^= 1;  // inside the first chunk of the sample (its chunks are 256 KiB)
fs.writeFileSync(process.argv[2], b);
' "$file" "$cache/flipped.mcap"
if flipped=$("$node" "$cache/mcap_npm_check.mjs" "$cache/flipped.mcap"); then
  echo "FAIL: @mcap/core accepted a file with a flipped byte: $flipped"; exit 1
fi
echo "@mcap/core on a flipped byte: $flipped"
case "$flipped" in *CRC*) ;; *) echo "FAIL: the refusal does not name a CRC"; exit 1 ;; esac
"$sample" summary "$cache/flipped.mcap" >/dev/null 2>"$cache/flipped.err" && { echo "FAIL: McapReader accepted the flipped byte"; exit 1; }
echo "McapReader on a flipped byte: $(cat "$cache/flipped.err")"
# A file cut short (a writer that crashed) is refused by @mcap/core (no Footer); once recovered,
# both readers read it whole and agree again.
size=$(stat -c %s "$file")
head -c $((size * 3 / 5)) "$file" > "$cache/cut.mcap"
if cut=$("$node" "$cache/mcap_npm_check.mjs" "$cache/cut.mcap"); then
  echo "FAIL: @mcap/core accepted a file cut short: $cut"; exit 1
fi
echo "@mcap/core on the file cut at $((size * 3 / 5)) of $size bytes: $cut"
"$sample" recover "$cache/cut.mcap" "$cache/recovered.mcap" || { echo "FAIL: recover"; exit 1; }
ours=$("$sample" summary "$cache/recovered.mcap") || { echo "FAIL: McapReader rejects the recovered file: $ours"; exit 1; }
theirs=$("$node" "$cache/mcap_npm_check.mjs" "$cache/recovered.mcap") || { echo "FAIL: @mcap/core on the recovered file: $theirs"; exit 1; }
echo "McapReader (recovered): $ours"
echo "@mcap/core (recovered): $theirs"
"$node" -e '
const util = require("node:util");
const a = JSON.parse(process.argv[1]), b = JSON.parse(process.argv[2]);
if (!util.isDeepStrictEqual(a, b) || a.message_count === 0) { console.log("FAIL: the readers disagree on the recovered file"); process.exit(1); }
' "$ours" "$theirs" || exit 1
if [ -n "$flatsight" ]; then
  scenario=$(cd "$(dirname "$0")/../.." && pwd)/deploy/scenarios/head_tail.yaml
  rec="$cache/emulated.mcap"
  "$flatsight" simulate --scenario "$scenario" --frames 40 --record-raw-every 8 --record "$rec" 2>/dev/null ||
    { echo "FAIL: flatsight simulate --record"; exit 1; }
  info=$("$flatsight" recording info --json "$rec") || { echo "FAIL: flatsight recording info: $info"; exit 1; }
  theirs=$("$node" "$cache/mcap_npm_check.mjs" "$rec") || { echo "FAIL: @mcap/core on $rec: $theirs"; exit 1; }
  echo "@mcap/core (emulated recording): $theirs"
  "$node" -e '
const util = require("node:util");
const info = JSON.parse(process.argv[1]), b = JSON.parse(process.argv[2]);
const a = {
  channels: info.channels.map((c) => ({ topic: c.topic, message_encoding: c.message_encoding,
    schema_name: c.schema, schema_encoding: c.schema_encoding, message_count: c.messages, bytes: c.bytes }))
    .sort((x, y) => (x.topic < y.topic ? -1 : x.topic > y.topic ? 1 : 0)),
  message_count: info.messages, read_all: info.complete, crc_validated: info.status === "ok" };
if (!util.isDeepStrictEqual(a, b)) {
  console.log("FAIL: flatsight recording info and @mcap/core disagree: " + JSON.stringify(a)); process.exit(1);
}
if (info.frames.count !== 40 || info.frames.raw !== 5 || info.frames.zlib !== 35) {
  console.log("FAIL: recording info frames " + JSON.stringify(info.frames)); process.exit(1);
}
console.log("PASS: recording info and @mcap/core agree on " + a.message_count + " messages on " +
  a.channels.length + " channels (" + info.frames.zlib + " zlib and " + info.frames.raw + " RAW frames, ratio " +
  info.frames.compression_ratio.toFixed(3) + ")");
' "$info" "$theirs" || exit 1
fi
echo "PASS"
