#!/usr/bin/env bash
# Regenerate the screenshots of the README's "A tour of the first five minutes":
#
#   bash scripts/tour_screenshots.sh          # from the repository root (after `make setup`)
#
# It writes, at 1280 x 800 (the laptop layout: controls and maps tabbed on the right),
#   docs/tour/room.png    `ssomotion view` on the demo room as it opens (3D view, controls tab)
#   docs/tour/motion.png  a synthesised "walk to the sofa, then sit on it" (seed 0) on one of
#                         its frames, the tri-plane maps tab in front, the penetration panel
#   docs/tour/ab.png      A/B: the same motion with the seed 1 one as the ghost (slot B)
# and the two motions under out/tour/ (git-ignored): sofa_seed0.npz, sofa_seed1.npz.
#
# Every picture is the real window, saved by `ssomotion view --screenshot` (the commands are
# printed as they run). The views run with DISPLAY unset, so `ssomotion view` starts its own
# private Xvfb at exactly 1280 x 800 (Xvfb must be installed; `make setup` installs it):
# a screen of the window's size whatever yours is, and no window on your desktop. The PNGs are
# re-encoded as 256-colour palette PNGs (they are committed). Synthesis takes a minute or
# two per motion on a 2-core CPU; the three views about 30 s each.
#
# Environment: PY (default .venv/bin/python); TOUR_FRAME_B / TOUR_FRAME_AB, the frames shown
# in motion.png / ab.png, 1-based as the timeline counts (default: 89 % of the seed 0 motion,
# in its sit, and 75 %); TOUR_REUSE=1 keeps the motions already in out/tour/ (no synthesis).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
OUT=out/tour
DOCS=docs/tour
SIZE=1280x800
INSTRUCTION="walk to the sofa, then sit on it"

command -v Xvfb >/dev/null 2>&1 || { echo "tour_screenshots: Xvfb is not installed (make setup installs it)" >&2; exit 1; }
mkdir -p "$OUT" "$DOCS"

run() { printf '+'; printf ' %q' "$@"; echo; "$@"; }
view() { run env -u DISPLAY -u WAYLAND_DISPLAY -u QT_QPA_PLATFORM "$PY" -m ssomotion view --size "$SIZE" "$@"; }

# 1. the two motions: the same instruction, seeds 0 and 1
for seed in 0 1; do
  if [ "${TOUR_REUSE:-0}" = 1 ] && [ -f "$OUT/sofa_seed$seed.npz" ]; then
    echo "reusing $OUT/sofa_seed$seed.npz (TOUR_REUSE=1)"
  else
    run "$PY" -m ssomotion synthesize --instruction "$INSTRUCTION" --seed "$seed" -o "$OUT/sofa_seed$seed.npz"
  fi
done
A=$OUT/sofa_seed0.npz
B=$OUT/sofa_seed1.npz
T=$("$PY" -c "import sys, numpy as np; print(len(np.load(sys.argv[1])['params']))" "$A")
FRAME_B=${TOUR_FRAME_B:-$(( T * 89 / 100 ))}
FRAME_AB=${TOUR_FRAME_AB:-$(( T * 75 / 100 ))}
echo "seed 0 motion: $T frames; motion.png shows frame $FRAME_B, ab.png frame $FRAME_AB"

# 2. the screenshots
view --screenshot "$OUT/room.png"
view --motion "$A" --instruction "$INSTRUCTION" --frame "$FRAME_B" --tab maps --screenshot "$OUT/motion.png"
view --motion "$A" --second "$B" --instruction "$INSTRUCTION" --frame "$FRAME_AB" --screenshot "$OUT/ab.png"

# 3. small committed PNGs: 256-colour palette, optimised
"$PY" - "$OUT" "$DOCS" room motion ab <<'EOF'
import sys
from pathlib import Path

from PIL import Image

src, dst, names = Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3:]
for name in names:
    img = Image.open(src / f"{name}.png").convert("RGB")
    pal = img.quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    out = dst / f"{name}.png"
    pal.save(out, optimize=True)
    print(f"{out}: {img.width}x{img.height}, {out.stat().st_size // 1024} kB")
EOF
