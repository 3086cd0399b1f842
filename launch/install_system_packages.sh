#!/bin/sh
# The system packages pref_torchrl's tests and the human labeler need (Debian), as root or through sudo:
#   chromium    the labeler's browser tests (Playwright drives Debian's chromium; its own download is blocked here)
#   libosmesa6  MuJoCo's software renderer, for MetaWorld frames on a machine without a display
# Usage: sh launch/install_system_packages.sh      (.ci/run runs it too)
set -eu
if [ "$(id -u)" -eq 0 ]; then SUDO=""; else SUDO="sudo"; fi
if command -v chromium >/dev/null 2>&1 && { ldconfig -p 2>/dev/null || /sbin/ldconfig -p; } | grep -q libOSMesa; then
    echo "chromium and libosmesa6 are installed"
    exit 0
fi
$SUDO apt-get update -qq
$SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium libosmesa6
