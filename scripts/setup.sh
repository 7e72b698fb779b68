#!/usr/bin/env bash
# Idempotent set-up on Debian with Python 3.11: system packages (when root), venv, Python packages.
# Used by scripts/demo.sh and scripts/test.sh; safe to run again.
set -euo pipefail
cd "$(dirname "$0")/.."

APT_PACKAGES=(libosmesa6 libegl1 libegl-mesa0 libgl1-mesa-dri postgresql chromium)  # postgresql: study storage tests; chromium: browser tests
missing=()
for pkg in "${APT_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing+=("$pkg")
done
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" = 0 ]; then
    echo "[setup] apt-get install ${missing[*]}"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
  else
    echo "[setup] please install with sudo: apt-get install ${missing[*]}" >&2
  fi
fi

PYTHON=${PYTHON:-python3.11}
command -v "$PYTHON" >/dev/null || PYTHON=python3
if [ ! -x .venv/bin/python ]; then
  echo "[setup] creating .venv with $PYTHON"
  "$PYTHON" -m venv .venv
fi
stamp=.venv/.requirements.sha
want=$(cat requirements.txt requirements-post.txt | sha256sum | cut -d' ' -f1)
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  echo "[setup] installing Python packages (first time: a few minutes)"
  .venv/bin/pip install -q --upgrade pip
  .venv/bin/pip install -q -r requirements.txt
  .venv/bin/pip install -q -r requirements-post.txt 2>&1 | grep -v "incompatible\|pyrender 0.1.45 requires" || true
  echo "$want" > "$stamp"
fi
# The package itself, editable, with its `smoogpt` console command (dependencies come from above).
if [ ! -x .venv/bin/smoogpt ]; then
  .venv/bin/pip install -q --no-deps --no-build-isolation -e . >/dev/null 2>&1 \
    || echo "[setup] could not install the smoogpt command (python -m smoogpt works all the same)" >&2
fi
