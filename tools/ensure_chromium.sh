#!/usr/bin/env bash
# Make sure Debian's headless-capable chromium is at /usr/bin/chromium (tests/test_browser.py).
# Does nothing when it is there. Otherwise installs it with apt-get, as root or through
# passwordless sudo (never a password prompt), and prints one line. When it cannot (no apt-get,
# no root, the install fails), it prints one line saying what to install and exits 1, so that
# `make test` stops there instead of the browser test skipping silently.
set -uo pipefail

CHROMIUM=/usr/bin/chromium
PACKAGES="chromium fonts-dejavu-core"

cannot() {
    echo "ensure_chromium: $1; install Debian's chromium (sudo apt-get install $PACKAGES)" \
        "so that $CHROMIUM exists, then rerun" >&2
    exit 1
}

if [ -x "$CHROMIUM" ]; then
    exit 0
fi
command -v apt-get >/dev/null 2>&1 || cannot "no apt-get here"
APT="env DEBIAN_FRONTEND=noninteractive apt-get"
if [ "$(id -u)" -ne 0 ]; then
    sudo -n true 2>/dev/null || cannot "not root, and no passwordless sudo"
    APT="sudo -n $APT"
fi
log=$(mktemp)
trap 'rm -f "$log"' EXIT
# timeout: a stuck mirror or dpkg lock fails the install rather than hanging `make test`
if ! { timeout 600 $APT update -qq &&
    timeout 600 $APT install -y -qq --no-install-recommends $PACKAGES; } >"$log" 2>&1 ||
    [ ! -x "$CHROMIUM" ]; then
    cannot "apt-get could not install it ($(grep -v '^debconf' "$log" | tail -n 1))"
fi
echo "ensure_chromium: installed $("$CHROMIUM" --version 2>/dev/null || echo chromium)"
