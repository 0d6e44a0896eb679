#!/usr/bin/env bash
# Provision CBMC on Debian 12 without touching the system libc.
#
# Debian 12 has no cbmc package; Debian 13 (trixie) carries cbmc 6.6.  We fetch
# the .debs with a private apt state (own sources list, own cache) and unpack
# them into PREFIX.  The binary then runs through the prefix's own dynamic
# loader; `PREFIX/bin/cbmc` is a wrapper that does exactly that.
#
# Usage: install-cbmc.sh [PREFIX]   (default: $HOME/.local/share/portcheck/cbmc)
set -euo pipefail

prefix="${1:-${PORTCHECK_CBMC_PREFIX:-$HOME/.local/share/portcheck/cbmc}}"
if [ -x "$prefix/bin/cbmc" ] && "$prefix/bin/cbmc" --version >/dev/null 2>&1; then
  echo "cbmc already provisioned: $prefix/bin/cbmc ($("$prefix/bin/cbmc" --version))"
  exit 0
fi

mkdir -p "$(dirname "$prefix")" 2>/dev/null && [ -w "$(dirname "$prefix")" ] || {
  echo "install-cbmc.sh: cannot write $(dirname "$prefix"); pass a writable PREFIX or set PORTCHECK_CBMC_PREFIX" >&2
  exit 1
}

# Use the mirror the machine's own apt sources use (uncommented lines only).
uri=$(cat /etc/apt/sources.list /etc/apt/sources.list.d/*.sources /etc/apt/sources.list.d/*.list 2>/dev/null \
  | grep -vE '^[[:space:]]*#' | grep -oE 'https?://[^ ]*/debian/?( |$)' | grep -v security | head -n1 | tr -d ' ' || true)
uri="${uri:-http://deb.debian.org/debian}"

state=$(mktemp -d)
trap 'rm -rf "$state"' EXIT
chmod 755 "$state"
mkdir -p "$state/lists/partial" "$state/archives/partial" "$state/debs" "$state/etc/preferences.d"
cat >"$state/sources.list" <<SRC
deb [signed-by=/usr/share/keyrings/debian-archive-keyring.gpg] $uri trixie main
SRC
touch "$state/status"
opts=(-o Dir::Etc::SourceList="$state/sources.list" -o Dir::Etc::SourceParts=/dev/null
      -o Dir::Etc::PreferencesParts="$state/etc/preferences.d"
      -o Dir::State="$state" -o Dir::State::Lists="$state/lists" -o Dir::State::status="$state/status"
      -o Dir::Cache="$state" -o Dir::Cache::archives="$state/archives"
      -o APT::Architecture=amd64 -o Debug::NoLocking=1 -o APT::Sandbox::User=root)

echo "fetching cbmc from $uri (suite trixie) into $prefix"
apt-get "${opts[@]}" -qq update
(cd "$state/debs" && apt-get "${opts[@]}" -qq download cbmc minisat libc6 libstdc++6 libgcc-s1)

rm -rf "$prefix.tmp" && mkdir -p "$prefix.tmp"
for deb in "$state"/debs/*.deb; do dpkg -x "$deb" "$prefix.tmp"; done
mkdir -p "$prefix.tmp/bin"
for tool in cbmc goto-cc goto-instrument; do
  [ -x "$prefix.tmp/usr/bin/$tool" ] || continue
  cat >"$prefix.tmp/bin/$tool" <<WRAP
#!/bin/sh
# Runs Debian 13's $tool through its own loader and libraries (see install-cbmc.sh).
p=\$(cd "\$(dirname "\$0")/.." && pwd)
exec "\$p/usr/lib/x86_64-linux-gnu/ld-linux-x86-64.so.2" --library-path "\$p/usr/lib/x86_64-linux-gnu:\$p/usr/lib" "\$p/usr/bin/$tool" "\$@"
WRAP
  chmod +x "$prefix.tmp/bin/$tool"
done
rm -rf "$prefix" && mv "$prefix.tmp" "$prefix"
"$prefix/bin/cbmc" --version
echo "cbmc provisioned: $prefix/bin/cbmc  (export PORTCHECK_CBMC=$prefix/bin/cbmc)"
