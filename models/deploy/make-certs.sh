#!/bin/sh
# Makes certs/ for the deployment of this folder with openssl: a CA, and certificates (CN and
# DNS name as given) for the router, the service (CN pathvel-service: the identity the router's
# access control trusts) and robots. Example only: keep the CA key offline in a real deployment.
#   sh models/deploy/make-certs.sh router.example robot-a robot-b
set -eu
router=${1:-localhost}; shift || true
mkdir -p certs && cd certs
[ -f ca.key ] || openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:P-256 -nodes -days 3650 \
  -subj "/CN=pathvel deployment CA" -keyout ca.key -out ca.pem
leaf() {
  openssl req -newkey ec -pkeyopt ec_paramgen_curve:P-256 -nodes -subj "/CN=$1" -keyout "$1.key" -out "$1.csr"
  printf 'subjectAltName=DNS:%s\n' "$2" > "$1.ext"
  openssl x509 -req -in "$1.csr" -CA ca.pem -CAkey ca.key -CAcreateserial -days 825 -extfile "$1.ext" -out "$1.pem"
  rm -f "$1.csr" "$1.ext"
}
[ $# -gt 0 ] || set -- robot-a
leaf router "$router"
leaf pathvel-service "$router"
for r in "$@"; do leaf "$r" "$router"; done
echo "certs/: ca.pem, router.{pem,key}, pathvel-service.{pem,key}, robots: $*"
