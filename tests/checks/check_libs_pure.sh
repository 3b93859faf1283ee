#!/bin/sh
# Fails if any file under libs/ includes a DDS (Fast DDS / Fast CDR / RTPS) or Modbus header:
# the measurement must run and be tested without middleware.
root=${1:?usage: check_libs_pure.sh SOURCE_DIR}
hits=$(grep -rnE '#[[:space:]]*include[[:space:]]*[<"](fastdds|fastrtps|fastcdr|modbus)[/.]|#[[:space:]]*include[[:space:]]*[<"]flatsight/(idl|dds)/' "$root/libs" || true)
if [ -n "$hits" ]; then
  echo "libs/ must not include DDS or Modbus headers:"
  echo "$hits"
  exit 1
fi
echo "libs/ is free of DDS and Modbus headers"
