# Shared by deploy/demo and deploy/test: install what is missing, configure and build.
# shellcheck shell=bash

FLATSIGHT_ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
FLATSIGHT_BUILD=${FLATSIGHT_BUILD:-$FLATSIGHT_ROOT/build}

# Debian packages the build, the tests and the demo need.
FLATSIGHT_PACKAGES=(
  cmake g++ make pkg-config rsync
  libfastrtps-dev fastddsgen fastdds-tools cyclonedds-dev cyclonedds-tools
  libopencv-dev libeigen3-dev libmodbus-dev zlib1g-dev catch2
  libyaml-cpp-dev libcli11-dev nlohmann-json3-dev libspdlog-dev libbenchmark-dev
  libaravis-dev libusb-1.0-0-dev aravis-tools
  libdeflate-dev libisal-dev
  opencv-doc
  libcpp-httplib-dev libsqlite3-dev sqlite3 chromium nodejs
  python3 python3-pymodbus python3-serial-asyncio python3-serial mbpoll socat openssl nftables
)

log() { printf '[flatsight] %s\n' "$*" >&2; }

install_missing_packages() {
  local missing=()
  for p in "${FLATSIGHT_PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  if [ ${#missing[@]} -eq 0 ]; then
    return 0
  fi
  if [ "$(id -u)" -ne 0 ]; then
    log "missing Debian packages: ${missing[*]}"
    log "install them as root: apt-get install ${missing[*]}"
    exit 1
  fi
  log "installing ${#missing[@]} Debian package(s): ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
}

# The demo and the tests configure alike (warnings as errors, as CI), so that running one after the
# other builds nothing twice. FLATSIGHT_WERROR=OFF in the environment turns that off for both.
configure_and_build() {
  local werror=${FLATSIGHT_WERROR:-ON}
  log "configuring in $FLATSIGHT_BUILD"
  # The log goes into the build directory: nothing is left in the checkout.
  mkdir -p "$FLATSIGHT_BUILD"
  cmake -S "$FLATSIGHT_ROOT" -B "$FLATSIGHT_BUILD" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DFLATSIGHT_WERROR="$werror" >"$FLATSIGHT_BUILD/configure.log" 2>&1 || {
    cat "$FLATSIGHT_BUILD/configure.log" >&2
    log "configure failed (log above: $FLATSIGHT_BUILD/configure.log)"
    exit 1
  }
  log "building with $(nproc) job(s)"
  cmake --build "$FLATSIGHT_BUILD" -j"$(nproc)"
}
