#!/bin/sh
# The two source checks fail on a tree that breaks their rule, and pass on one that keeps it.
here=${1:?usage: check_checks.sh CHECKS_DIR}
set -e
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
mkdir -p "$tmp/libs/x" "$tmp/idl"
echo '#include <vector>' > "$tmp/libs/x/a.cpp"
sh "$here/check_libs_pure.sh" "$tmp" >/dev/null
echo '#include <fastdds/dds/domain/DomainParticipant.hpp>' > "$tmp/libs/x/b.cpp"
if sh "$here/check_libs_pure.sh" "$tmp" >/dev/null; then echo "DDS include not caught"; exit 1; fi
rm "$tmp/libs/x/b.cpp"
echo '#include <modbus/modbus.h>' > "$tmp/libs/x/c.cpp"
if sh "$here/check_libs_pure.sh" "$tmp" >/dev/null; then echo "Modbus include not caught"; exit 1; fi

git -C "$tmp" init -q
git -C "$tmp" -c user.email=t@t -c user.name=t commit -q --allow-empty -m init
echo 'module m { struct Frame { long a; }; };' > "$tmp/idl/Frame.idl"
git -C "$tmp" add idl/Frame.idl
sh "$here/check_no_generated_code.sh" "$tmp" >/dev/null
echo '// generated' > "$tmp/idl/FramePubSubTypes.cxx"
git -C "$tmp" add idl/FramePubSubTypes.cxx
if sh "$here/check_no_generated_code.sh" "$tmp" >/dev/null; then echo "generated code not caught"; exit 1; fi
echo "both checks catch what they look for"
