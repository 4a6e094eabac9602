"""``ssomotion view``: the interactive 3D debugger (the ``viewer`` package, pyvista + Qt).

This command is the one place under ``ssomotion/`` that reaches the ``viewer`` package,
and it imports it only when run (the library stays importable without Qt).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ssomotion.errors import InputFileError, SSOMotionError, ValueRangeError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "view", help="the interactive 3D visual debugger (scene, SSO, maps, body, motion)",
        description="Open the viewer on SCENE (any scene file, an SSO .npz / compact_occ.npy; default: the demo "
                    "room). Click the floor to set a walk goal, click furniture for sit / lie / walk to, "
                    "Shift+click to move the start and Shift+drag to turn it. Keys: Space play/pause, Left/Right "
                    "step frame, Shift+Left/Right turn the start, N step round, D step denoising, R reset, "
                    "P screenshot. Without a display it renders off-screen instead.")  # fmt: skip
    p.add_argument("scene", nargs="?", type=Path, metavar="SCENE", help="scene or SSO file (default: the demo room)")
    p.add_argument("--motion", type=Path, metavar="M.npz", help="a motion .npz to play (params (T, 69), joints, fps, ...)")
    p.add_argument("--checkpoint", type=Path, metavar="C", help="synthesis checkpoint (enables Synthesize / Step)")
    p.add_argument("--screenshot", type=Path, metavar="PATH",
                   help="load everything, save the whole window as PNG to PATH and exit")
    p.add_argument("--start", nargs=3, type=float, metavar=("X", "Y", "HEADING"),
                   help="start pose: pelvis x, y (m) and heading (deg; 0 faces +y, counter-clockwise)")
    p.add_argument("--size", default="1600x1000", metavar="WxH", help="window size in pixels (default 1600x1000)")
    p.set_defaults(func=run)


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ValueRangeError(f"--size: expected WIDTHxHEIGHT like 1600x1000, got {text!r}") from None
    if not (320 <= w <= 8192 and 240 <= h <= 8192):
        raise ValueRangeError(f"--size: {w}x{h} is outside 320x240 .. 8192x8192")
    return w, h


def run(args: argparse.Namespace) -> int:
    size = _size(args.size)
    for path, what in ((args.scene, "scene"), (args.motion, "motion"), (args.checkpoint, "checkpoint")):
        if path is not None and not path.exists():
            raise InputFileError(path, f"no such {what} file")
    try:
        from viewer.app import run_view
    except ImportError as e:
        raise SSOMotionError(f"the viewer needs pyvistaqt and PySide6 ({e}); pip install -e '.[viewer]'") from None
    start = tuple(args.start) if args.start else None
    return run_view(args.scene, args.motion, args.checkpoint, args.screenshot, start, size)
