#!/usr/bin/env bash
# Install Debian's headless Chromium and its WebDriver (chromium, chromium-driver) for the A/B test's
# browser tests and screenshots, where they are missing: apt-get as root, once. Where they cannot be
# installed (not root, no apt) it says so and exits 0: the browser tests then skip, naming why.
#   utils/setup_browser.sh
set -euo pipefail

if [ -x /usr/bin/chromium ] && [ -x /usr/bin/chromedriver ]; then
  exit 0
fi
if [ "$(id -u)" -ne 0 ] || ! command -v apt-get >/dev/null; then
  echo "$0: chromium and chromium-driver are missing and cannot be installed here (needs root and apt-get);" \
    "the browser tests will skip" >&2
  exit 0
fi
echo "$0: installing chromium and chromium-driver (Debian's packages, about 30 s)" >&2
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq >/dev/null || echo "$0: apt-get update failed; trying the install anyway" >&2
if ! apt-get install -y -qq chromium chromium-driver >/dev/null; then
  echo "$0: apt-get could not install chromium chromium-driver; the browser tests will skip" >&2
fi
