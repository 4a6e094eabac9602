#!/usr/bin/env bash
# Idempotent set-up: Debian packages the project needs, then .venv at the repository root.
set -euo pipefail
cd "$(dirname "$0")/.."

DEBS=(libusb-1.0-0 libgl1 libegl1 libglu1-mesa xvfb xauth libxcb-icccm4 libxcb-keysyms1 libxcb-xinerama0 \
      libxkbcommon-x11-0 libxcb-image0 libxcb-render-util0 libxcb-randr0 libxcb-shape0 libxcb-xfixes0 \
      libxcb-cursor0 libxcb-xkb1 libxrender1 libxi6 libxkbcommon0 libdbus-1-3 libfontconfig1 libglib2.0-0 \
      gcc)  # gcc: the tri-plane kernels are compiled ahead of time (ssomotion.occupancy.build_kernels)
missing=()
for p in "${DEBS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing Debian packages: ${missing[*]}"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

PY=${PYTHON:-python3.11}
if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv with $PY"
  "$PY" -m venv .venv
fi
log=.venv/setup.log
pip() { .venv/bin/python -m pip "$@" >>"$log" 2>&1 || { cat "$log"; echo "setup: pip $* failed (log: $log)"; exit 1; }; }
: >"$log"
pip install -q --upgrade pip setuptools wheel
# torch/torchvision come from this machine's disk (pip's find-links); pin them first so nothing pulls another build.
echo "setup: installing torch and the project into .venv (log: $log)"
pip install -q "torch==2.14.1" "torchvision==0.29.1"
pip install -q -e ".[test,viewer]"
# The editable install leaves our sources uncompiled; where PYTHONDONTWRITEBYTECODE is set
# (as on these machines) every command would compile them again at start-up (0.06-0.13 s
# of `synthesize`'s imports, measured). Python still recompiles any file edited since.
.venv/bin/python -m compileall -q ssomotion viewer >>"$log" 2>&1
echo "setup: done (.venv ready)"
