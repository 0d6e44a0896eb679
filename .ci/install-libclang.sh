#!/usr/bin/env bash
# Provision libclang (which bindgen loads) without root and without system
# packages.
#
# The PyPI package `libclang` ships a self-contained libclang.so (LLVM linked
# in; it needs only libc, libm, libdl, libpthread, librt). We download the
# pinned wheel with pip, check its hash, and keep only libclang.so in PREFIX.
# bindgen finds it there through portcheck-build (crates/portcheck-build),
# which also points it at the C compiler's own headers (<stddef.h>, ...).
#
# Usage: install-libclang.sh [PREFIX]
#   (default: $PORTCHECK_LIBCLANG_PREFIX, else $HOME/.local/share/portcheck/libclang)
set -euo pipefail

version=18.1.1
wheel="libclang-$version-py2.py3-none-manylinux2010_x86_64.whl"
sha256=c533091d8a3bbf7460a00cb6c1a71da93bffe148f172c7d03b1c31fbf8aa2a0b

prefix="${1:-${PORTCHECK_LIBCLANG_PREFIX:-$HOME/.local/share/portcheck/libclang}}"
if [ -f "$prefix/libclang.so" ] && [ -f "$prefix/VERSION" ] && [ "$(cat "$prefix/VERSION")" = "$version" ]; then
  echo "libclang already provisioned: $prefix/libclang.so ($version)"
  exit 0
fi
if [ "$(uname -m)" != x86_64 ] || [ "$(uname -s)" != Linux ]; then
  echo "install-libclang.sh: only x86_64 Linux is provisioned; set LIBCLANG_PATH to a libclang of your system" >&2
  exit 1
fi
py=$(command -v python3 || true)
if [ -z "$py" ] || ! "$py" -m pip --version >/dev/null 2>&1; then
  echo "install-libclang.sh: needs python3 with pip to download the libclang wheel from PyPI;" \
       "install pip for your user (python3 -m ensurepip --user) or set LIBCLANG_PATH" >&2
  exit 1
fi

mkdir -p "$(dirname "$prefix")" 2>/dev/null && [ -w "$(dirname "$prefix")" ] || {
  echo "install-libclang.sh: cannot write $(dirname "$prefix"); pass a writable PREFIX or set PORTCHECK_LIBCLANG_PREFIX" >&2
  exit 1
}
state=$(mktemp -d)
trap 'rm -rf "$state"' EXIT
echo "libclang==$version --hash=sha256:$sha256" >"$state/requirements.txt"
echo "fetching libclang $version (PyPI wheel) into $prefix"
"$py" -m pip download --quiet --no-deps --only-binary=:all: --platform manylinux2010_x86_64 \
  --require-hashes -r "$state/requirements.txt" -d "$state" >/dev/null
"$py" - "$state/$wheel" "$state/out" <<'PY'
import sys, zipfile
with zipfile.ZipFile(sys.argv[1]) as z:
    name = next(n for n in z.namelist() if n.endswith("clang/native/libclang.so"))
    with z.open(name) as src, open(sys.argv[2], "wb") as dst:
        dst.write(src.read())
PY
rm -rf "$prefix.tmp" && mkdir -p "$prefix.tmp"
mv "$state/out" "$prefix.tmp/libclang.so"
echo "$version" >"$prefix.tmp/VERSION"
rm -rf "$prefix" && mv "$prefix.tmp" "$prefix"
echo "libclang provisioned: $prefix/libclang.so  (found automatically; or export LIBCLANG_PATH=$prefix)"
