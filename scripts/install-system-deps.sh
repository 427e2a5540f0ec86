#!/usr/bin/env bash
# Debian packages the project needs: Mesa for headless offscreen rendering (EGL, OSMesa),
# Chromium for the browser tests. Installs only what is missing; needs root (or sudo).
set -euo pipefail
packages=(libegl1 libegl-mesa0 libgl1-mesa-dri libgles2 libosmesa6 chromium)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0
echo "installing system packages: ${missing[*]}"
SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO="sudo"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
