#!/usr/bin/env bash
# The system programs the test suite needs, from Debian's packages: the AVR toolchain and
# simavr (firmware build and simulated-MCU tests), a C compiler (the host build of the
# firmware core, the C header checks), Chromium (browser tests of the report and the console).
# Installs only what is missing; needs root (or sudo) and Debian's package lists.
set -euo pipefail
need=()
have() { dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q "install ok installed"; }
for pkg in gcc make gcc-avr avr-libc binutils-avr simavr libsimavr-dev libelf-dev avrdude \
           chromium socat; do
  have "$pkg" || need+=("$pkg")
done
if [ ${#need[@]} -eq 0 ]; then
  exit 0
fi
if ! command -v apt-get >/dev/null 2>&1; then
  echo "error: the tests need these Debian packages, and apt-get is not here: ${need[*]}" >&2
  exit 2
fi
sudo=""
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1; then sudo="sudo"; else
    echo "error: installing ${need[*]} needs root (or sudo)" >&2
    exit 2
  fi
fi
echo "installing test tools: ${need[*]}" >&2
$sudo apt-get update -qq
DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${need[@]}" \
  >/dev/null
