"""Probe sits and lie-downs the way issue 14 scores them, per case and seed (a dev tool).

Runs the synthesis API (:class:`ssomotion.synthesis.api.Synthesizer`) on a few fixed cases
and prints one row per rollout:

- ``timeout``: a task hit its round cap;
- ``face``: final facing error, degrees -- for a sit the body's forward (z x (right hip -
  left hip)) against the seat's ``front``; for a lie the pelvis -> neck direction against
  the bed's ``head``;
- ``over``: the final pelvis is over the seat / bed polygon (xy); ``dz``: pelvis height
  above the surface, m (gate 0.05-0.25 for sits);
- ``floor``: the lowest body vertex relative to the floor over ALL frames, m (worst frame;
  negative = under the floor; gate >= -0.05);
- ``v``: the largest pelvis speed between frames, m/s (gate <= 3);
- ``furn``: the worst vertex depth into furniture (every 4th mesh vertex in
  :func:`ssomotion.synthesis.solid.furniture_sdf`: the scene's voxel SDF without its floor
  classes, trilinear, 4 cm voxels), m (gate <= 0.10 sit, 0.15 lie);
- ``[a/b/c]``: the action of the worst floor / speed / furniture frame.

Vertices are the body model's full mesh (:class:`ssomotion.body.model.BodyModel`).

    .venv/bin/python scripts/probe_interactions.py [--cases flagship,lie,clutter,behind] [--seeds 0-9]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np
import torch

torch.set_num_threads(1)

from ssomotion.model.sdf import SceneSDF  # noqa: E402
from ssomotion.synthesis.api import Synthesizer, scene_context  # noqa: E402
from ssomotion.synthesis.rollout import RolloutConfig  # noqa: E402
from ssomotion.synthesis.solid import furniture_sdf  # noqa: E402
from ssomotion.synthesis.surfaces import inside_polygon  # noqa: E402

#: Cluttered-room seed for the unseen-room sit (the gate rooms are 80_000 + k, disjoint
#: from the training corpus).
CLUTTER_SEED = 80_003


def vertices(body, params: np.ndarray, chunk: int = 64) -> np.ndarray:
    """``(T, V, 3)`` posed mesh vertices of ``params (T, 69)``."""
    out = []
    with torch.no_grad():
        for i in range(0, len(params), chunk):
            out.append(body(torch.as_tensor(params[i:i + chunk], dtype=torch.float32)).vertices.numpy())
    return np.concatenate(out)


def measure(body, params: np.ndarray, actions, plan, ctx, fsdf: SceneSDF) -> dict:
    """The row of one sample (see the module docstring)."""
    verts = vertices(body, params)
    with torch.no_grad():
        joints = body.joints(torch.as_tensor(params, dtype=torch.float32)).numpy()
    pelvis = joints[:, 0]
    speed = np.linalg.norm(np.diff(pelvis, axis=0), axis=1) * 30.0
    floor = verts[..., 2].min(1) - ctx.floor_z  # (T,)
    depth = -fsdf.query_np(verts[:, ::4]).min(1)  # (T,) every 4th vertex, m inside
    last = plan[-1]
    row = {"frames": len(params), "floor": float(floor.min()), "floor_t": int(floor.argmin()),
           "v": float(speed.max()), "v_t": int(speed.argmax()) + 1,
           "furn": float(depth.max()), "furn_t": int(depth.argmax()),
           "furn_walk": float(depth[np.asarray(actions) == "walk"].max(initial=0.0))}
    acts = np.asarray(actions)
    row["where"] = f"{acts[row['floor_t']]}/{acts[row['v_t']]}/{acts[row['furn_t']]}"
    if last.target is not None:
        surf = last.target.surface
        j = joints[-1]
        if last.action == "sit":
            x = j[2] - j[1]
            fwd = np.cross([0, 0, 1.0], [x[0], x[1], 0.0])[:2]
            ref = np.asarray(surf["front"], float)
        else:
            fwd = (j[12] - j[0])[:2]
            ref = np.asarray(surf.get("head", [0, 1]), float)
        cos = float(np.dot(fwd, ref) / (np.linalg.norm(fwd) * np.linalg.norm(ref) + 1e-12))
        row["face"] = math.degrees(math.acos(max(-1.0, min(1.0, cos))))
        row["over"] = bool(inside_polygon(pelvis[-1, :2], np.asarray(surf["polygon"], float)))
        row["dz"] = float(pelvis[-1, 2] - float(surf["height"]))
    return row


def cases(names: list[str], seeds: list[int]):
    """``(case, scene_factory_or_None, instruction, start, seed)`` per rollout."""
    for name in names:
        if name == "flagship":
            for s in seeds:
                yield name, None, "walk to the sofa, then sit on it", None, s
        elif name == "lie":
            for s in seeds[:2]:
                yield name, None, "lie down on the bed", None, s
        elif name == "clutter":
            for s in seeds[:2]:
                yield name, ("cluttered", CLUTTER_SEED), "sit on the chair", None, s
        elif name == "behind":
            # demo chair #9 at (1.15, -0.64) faces the table (-y); start behind it, north
            for s in seeds[:2]:
                yield name, None, "sit on the chair", (1.15, 0.35, 0.0), s
        else:
            raise SystemExit(f"unknown case {name!r}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default="flagship,lie,clutter,behind")
    ap.add_argument("--seeds", default="0-9", help="e.g. 0-9 or 0,3,5")
    ap.add_argument("--no-refine", action="store_true", help="RolloutConfig(refine=False) where it exists")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="another RolloutConfig field, e.g. --set foot_lock=False (repeatable)")
    ap.add_argument("--json", help="also write the rows to this file")
    ap.add_argument("--save", help="pickle each rollout (params, actions, tasks, plan) into this folder")
    args = ap.parse_args(argv)
    if "-" in args.seeds:
        a, b = args.seeds.split("-")
        seeds = list(range(int(a), int(b) + 1))
    else:
        seeds = [int(s) for s in args.seeds.split(",")]
    synth = Synthesizer()
    contexts: dict = {}
    rows = []
    for case, scene_key, text, start, seed in cases(args.cases.split(","), seeds):
        if scene_key not in contexts:
            if scene_key is None:
                ctx = synth.prepare(None)
            else:
                from ssomotion.occupancy import voxelize
                from ssomotion.scene.rooms import cluttered_room

                scene = cluttered_room(scene_key[1])
                ctx = scene_context(scene, voxelize(scene), synth.body)
            contexts[scene_key] = (ctx, furniture_sdf(ctx.occ))
        ctx, fsdf = contexts[scene_key]
        kw = {"seed": seed}
        if args.no_refine and "refine" in RolloutConfig.__dataclass_fields__:
            kw["refine"] = False
        for item in args.set:
            k, v = item.split("=", 1)
            kw[k] = json.loads(v.lower()) if v.lower() in ("true", "false") else type(getattr(RolloutConfig(), k))(v)
        cfg = RolloutConfig(**kw)
        t0 = time.perf_counter()
        try:
            ro, plan = synth.rollout(ctx, text, start, cfg)
            res = ro.run()
        except Exception as e:  # a planning error is a result too
            print(f"{case:9s} seed {seed}: ERROR {type(e).__name__}: {e}", flush=True)
            rows.append({"case": case, "seed": seed, "error": str(e)})
            continue
        row = {"case": case, "seed": seed, "timeout": bool(res.timeouts), "secs": round(time.perf_counter() - t0, 1),
               **measure(synth.body, res.sample(0), res.actions[: res.lengths[0]], plan, ctx, fsdf)}
        rows.append(row)
        if args.save:
            import pickle
            from pathlib import Path

            Path(args.save).mkdir(parents=True, exist_ok=True)
            with open(Path(args.save) / f"{case}_{seed}.pkl", "wb") as f:
                pickle.dump({"params": res.sample(0), "actions": res.actions[: res.lengths[0]], "tasks": res.tasks[: res.lengths[0]],
                             "plan": plan, "scene": scene_key, "row": row}, f)
        print(f"{case:9s} seed {seed}: timeout={int(row['timeout'])} face={row.get('face', float('nan')):6.1f} "
              f"over={int(row.get('over', 0))} dz={row.get('dz', float('nan')):+.2f} floor={row['floor']:+.3f}@{row['floor_t']} "
              f"v={row['v']:5.2f}@{row['v_t']} furn={row['furn']:.3f}@{row['furn_t']} (walk {row['furn_walk']:.3f}) "
              f"T={row['frames']} [{row['where']}] {row['secs']}s", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)
    ok = [r for r in rows if "error" not in r]
    if ok:
        def frac(pred):
            return f"{sum(1 for r in ok if pred(r))}/{len(ok)}"
        print(f"summary: no timeout {frac(lambda r: not r['timeout'])}, face<=20 {frac(lambda r: r.get('face', 0) <= 20)}, "
              f"over {frac(lambda r: r.get('over', True))}, floor>=-0.05 {frac(lambda r: r['floor'] >= -0.05)}, "
              f"v<=3 {frac(lambda r: r['v'] <= 3)}, furn<=0.10 {frac(lambda r: r['furn'] <= 0.10)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
