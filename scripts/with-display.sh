#!/usr/bin/env bash
# Run a command with an X display: the user's own if there is one, else a private Xvfb.
# Headless jobs do not need it; the viewer and its tests do.
set -euo pipefail
if [ -n "${DISPLAY:-}" ] || ! command -v Xvfb >/dev/null 2>&1; then
  exec "$@"
fi
xpid=""
for n in $(seq 90 140); do
  [ -e "/tmp/.X${n}-lock" ] || [ -e "/tmp/.X11-unix/X${n}" ] && continue
  Xvfb ":$n" -screen 0 1600x1000x24 -nolisten tcp >/dev/null 2>&1 &
  xpid=$!
  for _ in $(seq 50); do [ -e "/tmp/.X11-unix/X${n}" ] && break; sleep 0.1; done
  sleep 0.2
  if kill -0 "$xpid" 2>/dev/null && [ -e "/tmp/.X11-unix/X${n}" ]; then
    disp=":$n"
    break
  fi
  xpid=""  # another Xvfb took this number first: try the next one
done
[ -n "$xpid" ] || { echo "with-display: could not start Xvfb" >&2; exit 1; }
trap 'kill $xpid 2>/dev/null || true' EXIT
export DISPLAY="$disp"
"$@"
