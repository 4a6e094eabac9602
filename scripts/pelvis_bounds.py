"""Pelvis speed and acceleration of the training clips (synthetic + the shipped CMU /
DeepMimic capture), to choose the whole-motion gate's acceleration bound.

    .venv/bin/python scripts/pelvis_bounds.py [--synthetic 200]

Prints per source the max and the 99.9th / 99th percentile over frames of the pelvis speed
(m/s, forward differences) and acceleration (m/s^2, second differences), at 30 fps, and the
most the trunk leans back in the walk and sit frames (degrees; the lean gate's bound).
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from ssomotion.body.model import default_body_model
from ssomotion.data.clips import Issues
from ssomotion.data.corpus import BuildConfig, read_bvh_clips, read_deepmimic_clips, synthetic_clips
from ssomotion.evaluation.whole_motion import lean_back, pelvis_acceleration, pelvis_speed
from ssomotion.model.config import FPS


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--synthetic", type=int, default=200)
    args = ap.parse_args()
    torch.set_num_threads(1)
    body = default_body_model()
    cfg = BuildConfig(out=None).resolved()  # type: ignore[arg-type]
    issues = Issues()
    sources = {"synthetic": synthetic_clips(args.synthetic, 0, body)}
    if cfg.bvh:
        sources["cmu_bvh"] = read_bvh_clips(cfg.bvh, body, issues)
    if cfg.deepmimic is not None:
        sources["deepmimic"] = read_deepmimic_clips(cfg.deepmimic, body, issues)
    for name, clips in sources.items():
        v, a, lean = [], [], {}
        for c in clips:
            with torch.no_grad():
                joints = body.joints(torch.as_tensor(c.motion.params, dtype=torch.float32)).numpy()
            pelvis = joints[:, 0]
            if len(pelvis) >= 3:
                v.append(pelvis_speed(pelvis, FPS))
                a.append(pelvis_acceleration(pelvis, FPS))
            acts = np.asarray(c.motion.actions) if c.motion.actions else np.full(len(joints), "?")
            for act in ("walk", "sit"):
                if (acts == act).any():
                    lean.setdefault(act, []).append(lean_back(joints[acts == act]))
        v, a = np.concatenate(v), np.concatenate(a)
        leans = "  ".join(f"{act} lean back max {np.concatenate(x).max():5.1f} deg" for act, x in lean.items())
        print(f"{name:10s} clips {len(clips):4d}  speed max {v.max():6.2f} p99.9 {np.quantile(v, 0.999):5.2f}  "
              f"acc max {a.max():7.1f} p99.9 {np.quantile(a, 0.999):6.1f} p99 {np.quantile(a, 0.99):5.1f}  {leans}")


if __name__ == "__main__":
    main()
