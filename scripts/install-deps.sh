#!/usr/bin/env bash
# Installs what nape needs on a fresh Debian machine (idempotent; quiet when all is there).
# Debian packages: TetGen for nape-volume, Chromium for the viewer's browser test. Python
# packages (test clients such as meshio) go into .venv when tests/python/requirements.txt
# exists; the viewer's npm packages (three.js, esbuild, puppeteer-core) into viewer/node_modules.
set -euo pipefail
cd "$(dirname "$0")/.."

debs=(libtet1.5-dev tetgen chromium)
missing=()
for p in "${debs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
# Node.js for the npm test clients (tests/js), unless some node/npm is already installed
command -v npm >/dev/null || missing+=(nodejs npm)
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" -ne 0 ] && ! command -v sudo >/dev/null; then
    echo "nape needs Debian packages: ${missing[*]}" >&2
    echo "install them with: sudo apt-get install -y ${missing[*]}" >&2
    exit 1
  fi
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO=sudo
  echo "installing Debian packages: ${missing[*]}"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}"
fi

if [ -f tests/python/requirements.txt ]; then
  if [ ! -x .venv/bin/python ]; then
    python3 -m venv .venv
  fi
  if ! .venv/bin/python -m pip install -q -r tests/python/requirements.txt; then
    echo "could not install tests/python/requirements.txt into .venv" >&2
    exit 1
  fi
fi

# The viewer's packages (viewer/package-lock.json), reinstalled when the lock file changed.
if [ -f viewer/package-lock.json ] && ! cmp -s viewer/package-lock.json viewer/node_modules/.nape-lock; then
  if ! npm ci --prefix viewer --no-audit --no-fund --loglevel=error; then
    echo "could not install viewer/package-lock.json into viewer/node_modules" >&2
    exit 1
  fi
  cp viewer/package-lock.json viewer/node_modules/.nape-lock
fi

# npm test clients (tests/js: the Khronos glTF-Validator), installed from the lockfile
if [ -f tests/js/package-lock.json ] && \
   [ tests/js/package-lock.json -nt tests/js/node_modules/.package-lock.json ]; then
  if ! npm ci --prefix tests/js --no-audit --no-fund --silent; then
    echo "could not install tests/js (npm ci)" >&2
    exit 1
  fi
fi
