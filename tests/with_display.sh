#!/bin/sh
# Runs a test program with an X display: the current one, or a virtual one from xvfb-run when
# there is none. Without either, the program runs as it is (the viewer tests then skip).
if [ -n "$DISPLAY" ] || ! command -v xvfb-run >/dev/null 2>&1; then exec "$@"; fi
exec xvfb-run -a -s "-screen 0 1920x1080x24" "$@"
