#!/bin/sh
# Generate a private CA and certificates for Zenoh TLS / mTLS (test or small deployments).
# usage: deploy/gen-certs.sh OUT_DIR [SERVER_NAME] [CLIENT_NAME...]
#   OUT_DIR/ca.pem ca.key                  the certificate authority (keep ca.key offline)
#   OUT_DIR/<name>.pem <name>.key          a certificate per name, signed by the CA; the
#                                          server's has SAN DNS:<name> (IP:<name> for an
#                                          IPv4 address), DNS:localhost, IP:127.0.0.1
set -eu
out=${1:?usage: gen-certs.sh OUT_DIR [SERVER_NAME] [CLIENT_NAME...]}
server=${2:-coordinator}
shift 2 2>/dev/null || shift $#
mkdir -p "$out"
cd "$out"
openssl req -x509 -newkey rsa:2048 -nodes -days 30 -subj "/CN=sgoce-test-ca" \
    -keyout ca.key -out ca.pem 2>/dev/null
cert() {  # name san
    openssl req -newkey rsa:2048 -nodes -subj "/CN=$1" -keyout "$1.key" -out "$1.csr" 2>/dev/null
    printf 'subjectAltName=%s\nextendedKeyUsage=serverAuth,clientAuth\n' "$2" > "$1.ext"
    openssl x509 -req -in "$1.csr" -CA ca.pem -CAkey ca.key -CAcreateserial -days 30 \
        -extfile "$1.ext" -out "$1.pem" 2>/dev/null
    rm -f "$1.csr" "$1.ext"
}
case "$server" in
    *[!0-9.]*) san="DNS:$server" ;;
    *) san="IP:$server" ;;
esac
cert "$server" "$san,DNS:localhost,IP:127.0.0.1"
for c in "$@"; do cert "$c" "DNS:$c"; done
echo "certificates in $out: ca.pem $server.pem ${*:-}"
