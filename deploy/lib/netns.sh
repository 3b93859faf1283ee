# Two hosts on one machine: network namespaces "edge" and "control" joined by a veth pair, for
# deploy/demo --two-hosts and the system test system_two_hosts (tests/system/two_hosts_test.sh).
# shellcheck shell=bash
#
#   source deploy/lib/netns.sh
#   netns_check || exit 77            # prints why namespaces cannot be made here
#   netns_setup [RATE]                # e.g. 1gbit; "" or "none": no rate limit. Trap netns_teardown.
#   netns_edge CMD...                 # runs CMD in the edge namespace (netns_control likewise)
#   netns_loss PERCENT                # drops PERCENT % of the packets each side receives (nftables)
#   netns_loss_off
#   netns_cut SECONDS                 # the link down for SECONDS, then up again
#   netns_counters                    # bytes and packets sent by each side, drops of each qdisc
#
# After netns_setup: NETNS_EDGE, NETNS_CONTROL (namespace names), NETNS_EDGE_DEV,
# NETNS_CONTROL_DEV (veth ends), NETNS_EDGE_IP, NETNS_CONTROL_IP (addresses, /30).
#
# Names carry a suffix unique to the run (the shell's pid and a random byte), so that parallel runs
# and leftovers of a killed run do not clash; the addresses are 10.231.N.1 and .2 with N from the
# same suffix (each pair lives in its own namespaces, so equal addresses would not clash either, but
# distinct ones read better in logs).
#
# The rate limit is a token bucket (tc tbf) on both veth ends, in the namespaces:
#   rate RATE, burst 256 KiB, limit NETNS_TBF_LIMIT bytes (default 32 MiB).
# The burst is a few frames' worth of MTU packets at most (256 KiB is 2 ms at 1 Gbit/s): a line
# never sends much faster than its rate. The queue's limit is kept above the senders' socket buffers
# (16 MiB in deploy/fastdds/two_hosts.xml): a sender that outruns the link then waits for room in
# its socket buffer instead of having its packets dropped at the queue, as a sender on a real
# 1 Gbit/s network card waits for the card's ring.
#
# Socket buffers: net.core.rmem_max/wmem_max cap what Fast DDS asks for (16 MiB). On kernels where
# they are per namespace they are raised in each namespace; where they are the host's (read only in
# a namespace, as on this kernel), netns_setup raises the host's values if they are lower (never
# lowers them) and says so: the 16 MiB buffers are silently cut to the cap otherwise.

NETNS_MTU=${NETNS_MTU:-1500}  # 9000: jumbo frames, with TH_MAX_MESSAGE=8972 (deploy/lib/two_hosts.sh)
NETNS_TBF_BURST=${NETNS_TBF_BURST:-256kb}
NETNS_TBF_LIMIT=${NETNS_TBF_LIMIT:-33554432}
NETNS_SOCKET_MAX=${NETNS_SOCKET_MAX:-33554432}
NETNS_EDGE=""
NETNS_CONTROL=""

netns_log() { printf '[netns] %s\n' "$*" >&2; }

# 0 when namespaces, veth pairs and (if RATE is given) tbf can be made here; else prints why.
netns_check() {
  local probe="fsprobe$$"
  if [ "$(id -u)" -ne 0 ]; then
    echo "network namespaces need root (ip netns add): not root here"
    return 1
  fi
  command -v ip >/dev/null || { echo "ip (iproute2) not installed"; return 1; }
  if ! ip netns add "$probe" 2>/dev/null; then
    echo "ip netns add refused (no CAP_SYS_ADMIN or no namespace support in this kernel or container)"
    return 1
  fi
  if ! ip -n "$probe" link add "${probe}a" type veth peer name "${probe}b" 2>/dev/null; then
    ip netns del "$probe" 2>/dev/null
    echo "ip link add type veth refused (no veth support)"
    return 1
  fi
  ip netns del "$probe" 2>/dev/null
  return 0
}

netns_edge() { ip netns exec "$NETNS_EDGE" "$@"; }
netns_control() { ip netns exec "$NETNS_CONTROL" "$@"; }

netns_setup() {
  local rate=${1:-}
  local suffix
  suffix=$(printf '%05d%02x' $(($$ % 100000)) $((RANDOM % 256)))
  local n=$(((10#${suffix:0:5} + 0x${suffix:5:2}) % 250 + 1))
  NETNS_EDGE="flatsight-edge-$suffix"
  NETNS_CONTROL="flatsight-control-$suffix"
  NETNS_EDGE_DEV="fse$suffix"      # 15 characters at most for an interface name
  NETNS_CONTROL_DEV="fsc$suffix"
  NETNS_EDGE_IP="10.231.$n.1"
  NETNS_CONTROL_IP="10.231.$n.2"
  ip netns add "$NETNS_EDGE" || return 1
  ip netns add "$NETNS_CONTROL" || { netns_teardown; return 1; }
  ip link add "$NETNS_EDGE_DEV" netns "$NETNS_EDGE" type veth peer name "$NETNS_CONTROL_DEV" netns "$NETNS_CONTROL" ||
    { netns_teardown; return 1; }
  ip -n "$NETNS_EDGE" addr add "$NETNS_EDGE_IP/30" dev "$NETNS_EDGE_DEV" &&
    ip -n "$NETNS_CONTROL" addr add "$NETNS_CONTROL_IP/30" dev "$NETNS_CONTROL_DEV" &&
    ip -n "$NETNS_EDGE" link set lo up && ip -n "$NETNS_CONTROL" link set lo up &&
    ip -n "$NETNS_EDGE" link set "$NETNS_EDGE_DEV" mtu "$NETNS_MTU" up &&
    ip -n "$NETNS_CONTROL" link set "$NETNS_CONTROL_DEV" mtu "$NETNS_MTU" up ||
    { netns_teardown; return 1; }
  # Multicast (Fast DDS' default discovery) leaves by the veth: the only interface with a route.
  ip -n "$NETNS_EDGE" route add 224.0.0.0/4 dev "$NETNS_EDGE_DEV" 2>/dev/null || true
  ip -n "$NETNS_CONTROL" route add 224.0.0.0/4 dev "$NETNS_CONTROL_DEV" 2>/dev/null || true
  netns_socket_buffers
  if [ -n "$rate" ] && [ "$rate" != none ]; then
    netns_rate "$rate" || { netns_teardown; return 1; }
  fi
  netns_log "edge $NETNS_EDGE ($NETNS_EDGE_DEV $NETNS_EDGE_IP) <-> control $NETNS_CONTROL ($NETNS_CONTROL_DEV $NETNS_CONTROL_IP)${rate:+, rate $rate}"
}

# Raises net.core.{r,w}mem_max to NETNS_SOCKET_MAX where it is lower (see the header).
netns_socket_buffers() {
  local key ns cur
  for key in net.core.rmem_max net.core.wmem_max; do
    for ns in "$NETNS_EDGE" "$NETNS_CONTROL"; do
      cur=$(ip netns exec "$ns" sysctl -n "$key")
      [ "$cur" -ge "$NETNS_SOCKET_MAX" ] && continue
      # (sysctl exits 0 even when the kernel refuses: the value read back tells.)
      ip netns exec "$ns" sysctl -q -w "$key=$NETNS_SOCKET_MAX" >/dev/null 2>&1
      [ "$(ip netns exec "$ns" sysctl -n "$key")" -ge "$NETNS_SOCKET_MAX" ] && continue
      # The host's value (the namespace shows it and cannot change it).
      sysctl -q -w "$key=$NETNS_SOCKET_MAX" >/dev/null 2>&1
      if [ "$(sysctl -n "$key")" -ge "$NETNS_SOCKET_MAX" ]; then
        netns_log "$key was $cur (host-wide on this kernel): raised to $NETNS_SOCKET_MAX for the 16 MiB socket buffers"
      else
        netns_log "WARNING: $key is $cur and cannot be raised: Fast DDS' 16 MiB socket buffers are cut to it"
      fi
    done
  done
}

# tbf on both veth ends (see the header for burst and limit).
netns_rate() {
  local rate=$1
  ip netns exec "$NETNS_EDGE" tc qdisc replace dev "$NETNS_EDGE_DEV" root tbf rate "$rate" \
    burst "$NETNS_TBF_BURST" limit "$NETNS_TBF_LIMIT" &&
    ip netns exec "$NETNS_CONTROL" tc qdisc replace dev "$NETNS_CONTROL_DEV" root tbf rate "$rate" \
      burst "$NETNS_TBF_BURST" limit "$NETNS_TBF_LIMIT"
}

# Random loss of PERCENT % of the packets each side receives, as on a noisy wire: an nftables
# netdev ingress rule on each veth end sees every IP packet (each fragment of a fragmented UDP
# datagram on its own, before reassembly). Needs nft (Debian: nftables). Counters: netns_counters.
netns_loss() {
  local percent=$1 ns dev
  command -v nft >/dev/null || { netns_log "nft not installed (Debian package nftables)"; return 1; }
  for side in edge control; do
    if [ $side = edge ]; then ns=$NETNS_EDGE; dev=$NETNS_EDGE_DEV; else ns=$NETNS_CONTROL; dev=$NETNS_CONTROL_DEV; fi
    ip netns exec "$ns" nft -f - <<NFT || return 1
table netdev flatsight_loss
delete table netdev flatsight_loss
table netdev flatsight_loss {
  chain ingress {
    type filter hook ingress device "$dev" priority 0; policy accept;
    numgen random mod 100 < $percent counter drop
  }
}
NFT
  done
}

netns_loss_off() {
  ip netns exec "$NETNS_EDGE" nft delete table netdev flatsight_loss 2>/dev/null || true
  ip netns exec "$NETNS_CONTROL" nft delete table netdev flatsight_loss 2>/dev/null || true
}

# Packets the loss rules dropped, both sides together.
netns_loss_dropped() {
  local total=0 n
  for ns in "$NETNS_EDGE" "$NETNS_CONTROL"; do
    n=$(ip netns exec "$ns" nft list table netdev flatsight_loss 2>/dev/null | sed -n 's/.*counter packets \([0-9]*\).*/\1/p')
    total=$((total + ${n:-0}))
  done
  echo "$total"
}

# The link down for SECONDS, then up. The kernel removes the routes through a device that goes
# down; the address's own route comes back with it, the multicast route is added again here.
netns_cut() {
  local seconds=$1
  ip -n "$NETNS_EDGE" link set "$NETNS_EDGE_DEV" down
  sleep "$seconds"
  ip -n "$NETNS_EDGE" link set "$NETNS_EDGE_DEV" up
  ip -n "$NETNS_EDGE" route replace 224.0.0.0/4 dev "$NETNS_EDGE_DEV" 2>/dev/null || true
  ip -n "$NETNS_CONTROL" route replace 224.0.0.0/4 dev "$NETNS_CONTROL_DEV" 2>/dev/null || true
}

# "edge_tx_bytes=N edge_tx_packets=N control_tx_bytes=N control_tx_packets=N edge_qdisc_dropped=N
#  control_qdisc_dropped=N" from the veth ends' counters (ip -s link) and their qdiscs (tc -s).
netns_counters() {
  local side ns dev
  for side in edge control; do
    if [ $side = edge ]; then ns=$NETNS_EDGE; dev=$NETNS_EDGE_DEV; else ns=$NETNS_CONTROL; dev=$NETNS_CONTROL_DEV; fi
    printf '%s_tx_bytes=%s ' "$side" "$(ip netns exec "$ns" cat "/sys/class/net/$dev/statistics/tx_bytes")"
    printf '%s_tx_packets=%s ' "$side" "$(ip netns exec "$ns" cat "/sys/class/net/$dev/statistics/tx_packets")"
    printf '%s_qdisc_dropped=%s ' "$side" \
      "$(ip netns exec "$ns" tc -s qdisc show dev "$dev" | sed -n 's/.*(dropped \([0-9]*\),.*/\1/p' | head -1)"
  done
  echo
}

netns_teardown() {
  [ -n "$NETNS_EDGE" ] && ip netns del "$NETNS_EDGE" 2>/dev/null
  [ -n "$NETNS_CONTROL" ] && ip netns del "$NETNS_CONTROL" 2>/dev/null
  NETNS_EDGE=""
  NETNS_CONTROL=""
  return 0
}
