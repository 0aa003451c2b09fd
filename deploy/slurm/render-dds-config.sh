#!/usr/bin/env bash
# Renders one of pianola's multi-host DDS templates for this node:
#
#   render-dds-config.sh TEMPLATE OUT
#
# TEMPLATE is share/pianola/deploy/cyclonedds-multihost.xml.in, fastdds-multihost.xml.in or
# fastdds-discovery-server.xml.in (each documents its placeholders). Values come from the environment
# (see pianola.env); only the placeholders the template uses must be set:
#
#   @INTERFACE@            PIANOLA_INTERFACE            the fleet network's interface here (eth0, ib0)
#   @LOCAL_ADDRESS@        PIANOLA_LOCAL_ADDRESS        this node's IPv4 address (default: PIANOLA_INTERFACE's)
#   @PEER_1@ (@PEER_2@..)  PIANOLA_PEERS                peer hosts, separated by spaces or commas; Slurm
#                                                       ranges (gpu[01-08]) are expanded by scontrol;
#                                                       the @PEER_1@ line is repeated once per peer and
#                                                       the template's other @PEER_n@ lines are dropped
#   @MAX_INDEX@            PIANOLA_MAX_PROCS - 1        PIANOLA_MAX_PROCS: pianola processes per node
#   @MAX_INDEX_PLUS_ONE@   PIANOLA_MAX_PROCS
#   @SERVER_ADDRESS@       PIANOLA_DISCOVERY_SERVER     the Fast DDS discovery server's IPv4 address
#
# Host names are resolved to IPv4 addresses here (getent), as Fast DDS locators want addresses.
# XML comments are copied unchanged. OUT is written atomically; a placeholder left without a value
# is an error naming the variable.
set -euo pipefail

if [ "$#" -ne 2 ]; then
  echo "usage: $0 TEMPLATE OUT" >&2
  exit 2
fi
template=$1
out=$2
[ -r "$template" ] || { echo "$0: cannot read template $template" >&2; exit 1; }

resolve() {  # host name -> first IPv4 address (unchanged when it already is one or does not resolve)
  local a
  a=$(getent ahostsv4 "$1" 2>/dev/null | awk '{ print $1; exit }') || true
  printf '%s\n' "${a:-$1}"
}

peers=""
if [ -n "${PIANOLA_PEERS:-}" ]; then
  list=${PIANOLA_PEERS//,/ }
  hosts=()
  for h in $list; do
    if [[ $h == *"["* ]] && command -v scontrol >/dev/null 2>&1; then
      while read -r x; do hosts+=("$x"); done < <(scontrol show hostnames "$h")
    else
      hosts+=("$h")
    fi
  done
  for h in "${hosts[@]}"; do
    a=$(resolve "$h")
    case " $peers " in *" $a "*) ;; *) peers+="$a " ;; esac  # each address once
  done
fi

local_address=${PIANOLA_LOCAL_ADDRESS:-}
if [ -z "$local_address" ] && [ -n "${PIANOLA_INTERFACE:-}" ] && grep -q '@LOCAL_ADDRESS@' "$template"; then
  local_address=$(ip -4 -o addr show dev "$PIANOLA_INTERFACE" 2>/dev/null | awk '{ split($4, a, "/"); print a[1]; exit }') || true
fi
server=${PIANOLA_DISCOVERY_SERVER:-}
[ -z "$server" ] || server=$(resolve "$server")
max_procs=${PIANOLA_MAX_PROCS:-}
max_index=""
if [ -n "$max_procs" ]; then
  [[ $max_procs =~ ^[1-9][0-9]*$ ]] || { echo "$0: PIANOLA_MAX_PROCS must be a positive integer" >&2; exit 1; }
  max_index=$((max_procs - 1))
fi

mkdir -p "$(dirname "$out")"
tmp=$(mktemp "$(dirname "$out")/.$(basename "$out").XXXXXX")
trap 'rm -f "$tmp"' EXIT
awk -v iface="${PIANOLA_INTERFACE:-}" -v addr="$local_address" -v peers="$peers" \
    -v maxi="$max_index" -v maxp1="$max_procs" -v server="$server" '
  function need(value, placeholder, variable) {
    if (value == "") { printf "render-dds-config: %s needs %s\n", placeholder, variable > "/dev/stderr"; bad = 1 }
  }
  BEGIN { n = split(peers, peer, " "); bad = 0; incomment = 0 }
  {
    line = $0
    if (incomment || line ~ /<!--/) {             # comments: unchanged
      print line
      incomment = (line ~ /-->/) ? 0 : 1
      next
    }
    if (line ~ /@PEER_1@/) {
      need(peers, "@PEER_n@", "PIANOLA_PEERS")
      for (i = 1; i <= n; i++) { l = line; gsub(/@PEER_1@/, peer[i], l); print l }
      next
    }
    if (line ~ /@PEER_[0-9]+@/) next
    if (line ~ /@INTERFACE@/) { need(iface, "@INTERFACE@", "PIANOLA_INTERFACE"); gsub(/@INTERFACE@/, iface, line) }
    if (line ~ /@LOCAL_ADDRESS@/) {
      need(addr, "@LOCAL_ADDRESS@", "PIANOLA_LOCAL_ADDRESS or PIANOLA_INTERFACE")
      gsub(/@LOCAL_ADDRESS@/, addr, line)
    }
    if (line ~ /@MAX_INDEX_PLUS_ONE@/) { need(maxp1, "@MAX_INDEX_PLUS_ONE@", "PIANOLA_MAX_PROCS"); gsub(/@MAX_INDEX_PLUS_ONE@/, maxp1, line) }
    if (line ~ /@MAX_INDEX@/) { need(maxi, "@MAX_INDEX@", "PIANOLA_MAX_PROCS"); gsub(/@MAX_INDEX@/, maxi, line) }
    if (line ~ /@SERVER_ADDRESS@/) { need(server, "@SERVER_ADDRESS@", "PIANOLA_DISCOVERY_SERVER"); gsub(/@SERVER_ADDRESS@/, server, line) }
    if (line ~ /@[A-Z_0-9]+@/) { printf "render-dds-config: unknown placeholder in: %s\n", line > "/dev/stderr"; bad = 1 }
    print line
  }
  END { exit bad }
' "$template" > "$tmp"
chmod 0644 "$tmp"
mv -f "$tmp" "$out"
trap - EXIT
