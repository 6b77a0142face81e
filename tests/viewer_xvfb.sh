#!/bin/sh
# Runs a viewer test under a virtual X server; without xvfb-run the test is skipped (exit 77, ctest's
# SKIP_RETURN_CODE) with a message, so a machine without Xvfb still runs everything else.
if ! command -v xvfb-run >/dev/null 2>&1; then
  echo "SKIP: xvfb-run is missing (Debian package xvfb); the viewer tests need a virtual X server"
  exit 77
fi
exec xvfb-run -a -s "-screen 0 1280x1024x24" "$@"
