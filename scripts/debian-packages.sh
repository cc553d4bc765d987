#!/usr/bin/env bash
# Installs the Debian packages skipsim needs that are missing (idempotent): gcc (the
# importer's C logger shim) and the DejaVu fonts (text in the plots); with --tests also
# valgrind (the leak check) and Chromium (the 3-D replay's browser test). Called by scripts/run.sh and scripts/setup.sh.
set -euo pipefail
need=()
command -v cc >/dev/null || need+=(gcc)
[ -f /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf ] || need+=(fonts-dejavu-core)
if [ "${1:-}" = "--tests" ]; then
    command -v valgrind >/dev/null || need+=(valgrind)
    [ -x /usr/bin/chromium ] || need+=(chromium)
fi
if [ ${#need[@]} -gt 0 ]; then
    echo "installing Debian packages: ${need[*]}"
    sudo_cmd=""
    [ "$(id -u)" -eq 0 ] || sudo_cmd="sudo"
    $sudo_cmd apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq "${need[@]}" >/dev/null
fi
