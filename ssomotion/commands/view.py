"""``ssomotion view``: the interactive 3D debugger (the ``viewer`` package, pyvista + Qt).

This command, ``ssomotion demo`` and ``ssomotion bench viewer`` (:mod:`viewer.bench`) are
the only places under ``ssomotion/`` that reach the ``viewer`` package, and they import it
only when run (the library stays importable without Qt; ``tests/test_import_graph.py``).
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
                    "step frame, Shift+Left/Right turn the start, N step round, Shift+N synthesize to the end, "
                    "D step denoising, F follow camera, R reset, P screenshot. Without a display it renders "
                    "off-screen instead.")  # fmt: skip
    p.add_argument("scene", nargs="?", type=Path, metavar="SCENE", help="scene or SSO file (default: the demo room)")
    p.add_argument("--motion", type=Path, metavar="M.npz", help="a motion .npz to play (params (T, 69), joints, fps, ...)")
    p.add_argument("--second", type=Path, metavar="M.npz",
                   help="a second motion .npz shown beside it as the A/B ghost (slot B, frame-synced; as File > Open "
                        "second motion…)")
    p.add_argument("--frame", type=int, metavar="N",
                   help="show frame N of --motion (1 = the first, as the timeline counts; default 1)")
    p.add_argument("--tab", choices=("controls", "maps"),
                   help="the side panel in front when the controls and the maps share a tabbed column (the laptop "
                        "layout, e.g. --size 1280x800; the default layout has the controls in front)")
    p.add_argument("--checkpoint", type=Path, metavar="C", help="synthesis checkpoint (enables Synthesize / Step)")
    p.add_argument("--screenshot", type=Path, metavar="PATH",
                   help="load everything, save the whole window as PNG to PATH and exit")
    p.add_argument("--start", nargs=3, type=float, metavar=("X", "Y", "HEADING"),
                   help="start pose: pelvis x, y (m) and heading (deg; 0 faces +y, counter-clockwise)")
    p.add_argument("--goal", nargs=2, type=float, metavar=("X", "Y"), help="walk goal on the floor (m)")
    p.add_argument("--task", metavar="ACTION:ID", help="pending task on an object instance, e.g. sit:3 or lie:6")
    p.add_argument("--instruction", metavar="TEXT", help="instruction text (parsed by synthesis)")
    p.add_argument("--maps", default="", metavar="MODE[,...]",
                   help="map panel modes: one of rgb, depth, semantic for all, or six comma-separated "
                        "(order: neg_x, pos_x, neg_y, pos_y, down, up)")
    p.add_argument("--size", default="1600x1000", metavar="WxH", help="window size in pixels (default 1600x1000)")
    p.set_defaults(func=run)


def _task(text: str | None) -> tuple[str, int] | None:
    if text is None:
        return None
    action, _, instance = text.partition(":")
    if action not in ("sit", "lie", "walk") or not instance.strip().isdigit():
        raise ValueRangeError(f"--task: expected ACTION:ID with ACTION sit, lie or walk, e.g. lie:6; got {text!r}")
    return action, int(instance)


def _maps(text: str) -> tuple[str, ...]:
    modes = tuple(m.strip() for m in text.split(",") if m.strip())
    if len(modes) not in (0, 1, 6) or any(m not in ("rgb", "depth", "semantic") for m in modes):
        raise ValueRangeError(f"--maps: expected one mode or six comma-separated modes of rgb, depth, semantic; got {text!r}")
    return modes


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
    for path, what in ((args.scene, "scene"), (args.motion, "motion"), (args.second, "motion"), (args.checkpoint, "checkpoint")):
        if path is not None and not path.exists():
            raise InputFileError(path, f"no such {what} file")
    if args.frame is not None and args.motion is None:
        raise ValueRangeError(f"--frame {args.frame}: needs --motion")
    if args.frame is not None and args.frame < 1:
        raise ValueRangeError(f"--frame: expected a frame number from 1 (the first frame), got {args.frame}")
    task, maps = _task(args.task), _maps(args.maps)
    try:
        from viewer.app import ViewOptions, run_view
    except ImportError as e:
        raise SSOMotionError(f"the viewer needs pyvistaqt and PySide6 ({e}); pip install -e '.[viewer]'") from None
    return run_view(ViewOptions(
        scene=args.scene, motion=args.motion, second=args.second, frame=args.frame, tab=args.tab,
        checkpoint=args.checkpoint, screenshot=args.screenshot,
        start=tuple(args.start) if args.start else None, goal=tuple(args.goal) if args.goal else None,
        task=task, instruction=args.instruction, maps=maps, size=size,
    ))  # fmt: skip
