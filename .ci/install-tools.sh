#!/usr/bin/env bash
# Everything portcheck and this workspace's tests need beyond rustup and a C
# compiler, provisioned without root into private prefixes:
# CBMC 6.6 (install-cbmc.sh) and libclang for bindgen (install-libclang.sh).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
bash "$here/install-cbmc.sh"
bash "$here/install-libclang.sh"
