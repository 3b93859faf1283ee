#!/bin/bash
# system_deb_package: the Debian package as a plant installs it.
#   deb_package_test.sh BUILD_DIR SOURCE_DIR
# Makes the package with `cpack -G DEB`, checks its contents and declared dependencies, installs it
# with `apt-get install ./flatsight_*.deb`, checks the system user and directories it creates, the
# units (`systemd-analyze verify`, and `security --offline` printed), `flatsight --version`, and runs
# a short chain (simulate, extraction, integration, acquisition on an emulated strip) from the
# installed paths as the `flatsight` user; then purges the package. Skips (77) when not root or
# without apt-get / cpack, or when a flatsight package is already installed (not ours to remove).
set -euo pipefail
build=$(cd "${1:?usage: deb_package_test.sh BUILD_DIR SOURCE_DIR}" && pwd)
source_dir=$(cd "${2:?usage: deb_package_test.sh BUILD_DIR SOURCE_DIR}" && pwd)
fail() { echo "FAIL: $*" >&2; exit 1; }
[ "$(id -u)" -eq 0 ] || { echo "SKIP: installing a package needs root"; exit 77; }
command -v apt-get >/dev/null && command -v cpack >/dev/null || { echo "SKIP: apt-get or cpack missing"; exit 77; }
if dpkg-query -W -f='${Status}' flatsight 2>/dev/null | grep -q "install ok installed"; then
  echo "SKIP: a flatsight package is already installed on this machine"; exit 77
fi
work=$(mktemp -d /tmp/flatsight-deb-XXXXXX)
chmod 0755 "$work"
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
  pkill -KILL -u flatsight 2>/dev/null || true
  if dpkg-query -W -f='${Status}' flatsight 2>/dev/null | grep -q "install ok installed"; then
    apt-get remove --purge -y flatsight >"$work/purge.log" 2>&1 || cat "$work/purge.log" >&2
  fi
}
trap cleanup EXIT

echo "== cpack -G DEB ($(date +%T))"
(cd "$build" && cpack -G DEB -B "$work/pkg" >"$work/cpack.log" 2>&1) || { cat "$work/cpack.log" >&2; fail "cpack failed"; }
deb=$(ls "$work"/pkg/flatsight_*.deb)
echo "$deb: $(du -h "$deb" | cut -f1)"
dpkg-deb -I "$deb" >"$work/info.txt"
dpkg-deb -c "$deb" >"$work/contents.txt"
grep -E "^ Depends:" "$work/info.txt"
for dep in libfastrtps libopencv-core libmodbus adduser; do
  grep -E "^ Depends:.*$dep" "$work/info.txt" >/dev/null || fail "Depends does not name $dep"
done
for f in ./usr/bin/flatsight ./usr/bin/flatsight-acquisition ./usr/bin/flatsight-extraction \
         ./usr/bin/flatsight-integration ./usr/bin/flatsight-hmi-bridge \
         ./lib/systemd/system/flatsight-extraction.service ./etc/flatsight/extraction.yaml \
         ./etc/flatsight/flatsight.env ./usr/share/flatsight/scenarios/head_tail.yaml \
         ./usr/share/flatsight/security/make-site; do
  grep -E " $f\$" "$work/contents.txt" >/dev/null || fail "the package lacks $f"
done
dpkg-deb -e "$deb" "$work/control"
grep -qx /etc/flatsight/extraction.yaml "$work/control/conffiles" || fail "/etc/flatsight/extraction.yaml is not a conffile"

echo "== apt-get install ($(date +%T))"
apt-get install -y "$deb" >"$work/install.log" 2>&1 || { cat "$work/install.log" >&2; fail "apt-get install failed"; }
version=$(/usr/bin/flatsight --version)
[ "$version" = "flatsight $(sed -n 's/^project(flatsight VERSION \([0-9.]*\).*/\1/p' "$source_dir/CMakeLists.txt")" ] ||
  fail "flatsight --version says '$version'"
echo "$version"
getent passwd flatsight >/dev/null || fail "no system user flatsight"
[ "$(stat -c %U "/var/lib/flatsight/strips")" = flatsight ] || fail "/var/lib/flatsight/strips is not the flatsight user's"
for u in /lib/systemd/system/flatsight-*.service; do
  systemd-analyze verify "$u" >"$work/verify.log" 2>&1 || { cat "$work/verify.log" >&2; fail "systemd-analyze verify $u"; }
  score=$(systemd-analyze security --offline=true "$u" 2>/dev/null | grep -o "Overall exposure level.*" || true)
  echo "$(basename "$u"): ${score:-no score}"
done

echo "== a short chain from the installed paths, as the flatsight user ($(date +%T))"
# env and setpriv exec the command (no process in between, and no shell function, which would run
# in a subshell of its own in the background): $! is the service itself and SIGTERM reaches it.
as_flatsight=(env FLATSIGHT_DOMAIN=$((150 + $$ % 50)) FLATSIGHT_DDS_PROFILES=/etc/flatsight/one_host.xml
  HOME=/var/lib/flatsight setpriv --reuid=flatsight --regid=flatsight --init-groups)
chain=$work/chain
install -d -o flatsight -g flatsight "$chain"
scenario=/usr/share/flatsight/scenarios/head_tail.yaml
"${as_flatsight[@]}" /usr/bin/flatsight simulate --scenario "$scenario" --frames 1 --out "$chain/sim" >"$work/sim.log" 2>&1 ||
  { cat "$work/sim.log" >&2; fail "flatsight simulate"; }
"${as_flatsight[@]}" /usr/bin/flatsight chain --scenario "$scenario" --frames 1 --out "$chain/roll" >"$work/roll.log" 2>&1 ||
  { cat "$work/roll.log" >&2; fail "flatsight chain"; }
printf 'calibration: %s\nstripe_params: %s\n' "$chain/sim/calibration.yaml" "$chain/roll/stripe.yaml" >"$chain/extraction.yaml"
printf 'interval_m: 1.0\nout_dir: %s\ncalibration: %s\n' "$chain/strips" "$chain/sim/calibration.yaml" >"$chain/integration.yaml"
printf 'emulator:\n  scenario: %s\n  seed: 2\ncamera:\n  source: emulator\n  frames_per_m: 20\n  max_rate_hz: 100\nspeed:\n  source: emulator\n' \
  "$scenario" >"$chain/acquisition.yaml"
chown flatsight:flatsight "$chain"/*.yaml
"${as_flatsight[@]}" /usr/bin/flatsight-integration --config "$chain/integration.yaml" >"$work/integration.log" 2>&1 &
pids+=($!)
"${as_flatsight[@]}" /usr/bin/flatsight-extraction --config "$chain/extraction.yaml" >"$work/extraction.log" 2>&1 &
pids+=($!)
sleep 3
"${as_flatsight[@]}" /usr/bin/flatsight-acquisition --config "$chain/acquisition.yaml" --wait-for-readers 30 >"$work/acquisition.log" 2>&1 &
pids+=($!)
deadline=$(($(date +%s) + 120))
until grep -q "tail out" "$work/integration.log" 2>/dev/null; do
  [ "$(date +%s)" -lt "$deadline" ] || { tail -20 "$work"/*.log >&2; fail "no strip tail within 120 s"; }
  sleep 1
done
csv=$(find "$chain/strips" -name profiles.csv | head -1)
[ -n "$csv" ] || fail "no profiles.csv under $chain/strips"
rows=$(($(wc -l <"$csv") - 1))
[ "$rows" -ge 2 ] || fail "$csv has $rows profiles"
[ "$(stat -c %U "$csv")" = flatsight ] || fail "$csv is not written by the flatsight user"
echo "chain: $csv with $rows profiles"
cleanup
pids=()
[ ! -e /usr/bin/flatsight ] || fail "/usr/bin/flatsight is still there after the purge"
getent passwd flatsight >/dev/null && fail "the purge left the flatsight user"
echo "PASS ($(date +%T))"
