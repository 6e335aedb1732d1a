#!/usr/bin/env bash
# Make a CA and certificates for fortune-bridge's mutual TLS (openssl):
#   tools/bridge-certs.sh DIR STATION_IP [FIELD_NAME ...]
# writes DIR/ca.pem (give it to every host), DIR/ca.key (keep it off the
# hosts), DIR/station.pem + station.key (the ground station; its
# certificate names STATION_IP, which field hosts verify) and, for each
# FIELD_NAME (default: field), DIR/NAME.pem + NAME.key. Keys are EC P-256,
# mode 0600; certificates last 30 days. For a real deployment use your
# own PKI; this is for tests and first trials.
set -euo pipefail
if [ $# -lt 2 ]; then
  echo "usage: $0 DIR STATION_IP [FIELD_NAME ...]" >&2
  exit 2
fi
dir=$1; ip=$2; shift 2
fields=("$@"); [ ${#fields[@]} -gt 0 ] || fields=(field)
command -v openssl >/dev/null || { echo "error: openssl not found" >&2; exit 1; }
mkdir -p "$dir"
umask 077
key() { openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$1" 2>/dev/null; }
key "$dir/ca.key"
openssl req -x509 -new -key "$dir/ca.key" -sha256 -days 30 -subj "/CN=fortune-bridge test CA" \
  -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" \
  -out "$dir/ca.pem" 2>/dev/null
leaf() { # NAME SAN
  key "$dir/$1.key"
  openssl req -new -key "$dir/$1.key" -subj "/CN=$1" -out "$dir/$1.csr" 2>/dev/null
  printf 'basicConstraints=critical,CA:FALSE\nkeyUsage=critical,digitalSignature\nextendedKeyUsage=serverAuth,clientAuth\nsubjectAltName=%s\n' "$2" >"$dir/$1.ext"
  openssl x509 -req -in "$dir/$1.csr" -CA "$dir/ca.pem" -CAkey "$dir/ca.key" -CAcreateserial \
    -days 30 -sha256 -extfile "$dir/$1.ext" -out "$dir/$1.pem" 2>/dev/null
  rm -f "$dir/$1.csr" "$dir/$1.ext"
}
leaf station "IP:$ip,DNS:station"
for f in "${fields[@]}"; do leaf "$f" "DNS:$f"; done
rm -f "$dir/ca.srl"
chmod 644 "$dir"/*.pem
echo "$dir: ca.pem station.pem/.key ${fields[*]/%/.pem/.key}"
