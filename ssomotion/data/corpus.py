"""Building the training corpora: read every source, cut windows, pair with rooms, write shards.

Layout of a corpus folder::

    manifest.json                 counts, sources, clips, rooms, shard hashes, corpus hash
    base/{train,test}_NNN.npz     motion-only windows (stride 15, + mirrored copies)
    paired/{train,test}_NNN.npz   scene-paired windows (stride 5)
    paired/rooms/room_SSSSS.npz   the SSO of every room used (rooms regenerate from the seed)

Base shard arrays (N windows): ``motion (N, 30, 69) float32`` and ``joints (N, 30, 22, 3)
float32`` canonical at the first frame, ``action (N,) int8`` (0 walk, 1 sit, 2 stand_up,
3 lie), ``source (N,) int8`` (index into ``manifest["sources"]``), ``clip (N,) int32``
(index into ``manifest["clips"]``), ``start (N,) int32``, ``mirrored (N,) bool``, ``goal
(N, 3) float32`` and ``dir_hint (N, 66) float32`` (from the window itself, see
:func:`ssomotion.data.windows.window_goals`). Paired shards add ``room_seed (N,) int32``,
``anchor_pelvis (N, 3) float32`` and ``anchor_heading (N,) float32`` (the world frame of
the first frame), ``goal_joints (N, 22, 3) float32`` and ``target (N,) int16`` (supporting
object instance, -1 for none); ``clip`` indexes ``manifest["paired_clips"]``.

Bad input files never stop a build: each is reported once (one line naming the file) in
``manifest["bad_inputs"]`` and at the end of the build.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import time
import zlib
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Iterable

import numpy as np

from ssomotion.body.motion import ACTIONS
from ssomotion.data.clips import SOURCES, Clip, Issues, split_by_actions
from ssomotion.data.labels import ACTION_ID, locomotion_labels
from ssomotion.data.windows import BASE_STRIDE, PAIRED_STRIDE, WINDOW, Windows, cut_windows, window_goals
from ssomotion.errors import InputFileError, SSOMotionError
from ssomotion.data.shards import ShardWriter, progress_bar
from ssomotion.io import save_json

log = logging.getLogger(__name__)

FORMAT = "ssomotion.corpus/1"
MANIFEST = "manifest.json"
SHARD_SIZE = 4096
MIN_CLIP_FRAMES = WINDOW
ENV_SHARED = "SSOMOTION_SHARED"


def shared_dir() -> Path:
    """``$SSOMOTION_SHARED``, else ``shared/`` beside the repository (``<repo>/../shared``)."""
    import ssomotion

    env = os.environ.get(ENV_SHARED)
    return Path(env) if env else Path(ssomotion.__file__).resolve().parents[2] / "shared"


def default_mocap() -> Path:
    """The capture data shipped with the project: ``<shared>/data/mocap``."""
    return shared_dir() / "data" / "mocap"


@dataclass
class BuildConfig:
    """What to build. Paths left None are not read; ``bvh`` / ``deepmimic`` default to the
    shipped capture data (``use_shipped``)."""

    out: Path
    amass: Path | None = None
    babel: list[Path] = field(default_factory=list)
    humanise: Path | None = None
    bvh: list[Path] | None = None
    deepmimic: Path | None = None
    synthetic: int = 200
    paired: int = 2000
    seed: int = 0
    use_shipped: bool = True
    test_fraction: float = 0.1
    shard_size: int = SHARD_SIZE
    progress: bool = True

    def resolved(self) -> "BuildConfig":
        mocap = default_mocap()
        bvh = self.bvh
        if bvh is None:
            bvh = sorted((mocap / "cmu").glob("*.bvh")) if self.use_shipped and (mocap / "cmu").is_dir() else []
        dm = self.deepmimic
        if dm is None and self.use_shipped and (mocap / "deepmimic").is_dir():
            dm = mocap / "deepmimic"
        return BuildConfig(**{**asdict(self), "bvh": [Path(p) for p in bvh], "deepmimic": dm})

    def to_json(self) -> dict:
        d = asdict(self)
        return {k: (str(v) if isinstance(v, Path) else [str(x) for x in v] if isinstance(v, list) else v) for k, v in d.items()
                if k not in ("out", "progress")}  # fmt: skip


# ============================================================================ sources
def read_bvh_clips(paths: Iterable[Path], body_model, issues: Issues, progress: bool = False) -> list[Clip]:
    """CMU BVH files, retargeted; each cut into its walking runs."""
    from ssomotion.data.readers.bvh import read_bvh_motion

    out = []
    for p in progress_bar(list(paths), progress, desc="bvh", unit="file"):
        m = issues.guard(lambda: read_bvh_motion(p, body_model, actions=lambda m: locomotion_labels(m.joints(body_model))))
        if m is not None:
            out += split_by_actions(Clip(f"cmu_bvh/{Path(p).stem}", "cmu_bvh", m, {"file": str(p)}), MIN_CLIP_FRAMES)
    return out


def read_deepmimic_clips(root: Path, body_model, issues: Issues, progress: bool = False) -> list[Clip]:
    """The DeepMimic clips of :data:`~ssomotion.data.readers.deepmimic.CORPUS_CLIPS` under
    ``root`` (walks and turns unrolled, get-ups also played backwards for lying down)."""
    from ssomotion.data.readers.deepmimic import CORPUS_CLIPS, deepmimic_retargeter, read_deepmimic_motions

    root = Path(root)
    retargeter = deepmimic_retargeter(body_model)
    out = []
    for name, (action, cycles, rev) in progress_bar(list(CORPUS_CLIPS.items()), progress, desc="deepmimic", unit="file"):
        path = root / name
        if not path.is_file():
            issues.add(f"{path}: no such DeepMimic file (skipped)")
            continue
        motions = issues.guard(lambda: read_deepmimic_motions(path, body_model, action, cycles, rev, retargeter), [])
        for k, m in enumerate(motions):
            tag = "" if k == 0 else "_reversed"
            out.append(Clip(f"deepmimic/{Path(name).stem}{tag}", "deepmimic", m, {"file": str(path), "reversed": bool(k)}))
    return out


def read_amass_clips(root: Path, babel: list[Path], body_model, issues: Issues, progress: bool = False) -> list[Clip]:
    """AMASS SMPL-X sequences under ``root`` labelled by BABEL (sequences without BABEL
    labels of the four actions are skipped and counted)."""
    from ssomotion.data.readers.amass import amass_key, load_amass_arrays, read_amass
    from ssomotion.data.readers.babel import read_babel

    labels = {}
    for b in babel:
        for seq in issues.guard(lambda: read_babel(b), []):
            if seq.feat_p:
                labels[amass_key(seq.feat_p)] = seq
            elif len(babel) == 1 and seq.sid == "":
                labels["*"] = seq  # a bare record labels a single sequence
    files = sorted(Path(root).rglob("*.npz")) if Path(root).is_dir() else [Path(root)]
    if not files:
        issues.add(f"{root}: no AMASS .npz files found")
    out, unlabelled = [], 0
    for f in progress_bar(files, progress, desc="amass", unit="file"):
        if issues.guard(lambda: load_amass_arrays(f)) is None:  # checked even when unlabelled (SMPL-H, ...)
            continue
        seq = labels.get(amass_key(f)) or (labels.get("*") if len(files) == 1 else None)
        if seq is None:
            unlabelled += 1
            continue
        m = issues.guard(lambda: read_amass(f, body_model))
        if m is None:
            continue
        m = m.replace(actions=seq.frame_actions(len(m), m.fps))
        out += split_by_actions(Clip(f"amass/{amass_key(f)}", "amass", m, {"file": str(f), "babel": seq.sid}), MIN_CLIP_FRAMES)
    if unlabelled:
        issues.add(f"{root}: {unlabelled} AMASS sequence(s) without BABEL labels of walk/sit/stand up/lie skipped")
    return out


def read_humanise_clips(root: Path, body_model, issues: Issues) -> list[Clip]:
    """HUMANISE annotated motions (aligned into their ScanNet scene frames)."""
    from ssomotion.data.readers.humanise import read_humanise

    out = []
    for k, (m, anno) in enumerate(read_humanise(root, body_model, issues)):
        meta = {"scene": anno.scene, "motion": anno.motion, "utterance": anno.utterance, "object_id": anno.object_id}
        out.append(Clip(f"humanise/{anno.action}/{anno.motion}#{k}", "humanise", m, meta))
    return out


def synthetic_clips(n: int, seed: int, body_model, progress: bool = False, issues: Issues | None = None) -> list[Clip]:
    """``n`` procedural clips: half walks, then sit, stand up, lie and get up in turn. A
    share (:data:`~ssomotion.data.synthetic.APPROACH_SHARE`) of the sits and stand-ups step
    to the seat from a random approach (:class:`~ssomotion.data.synthetic.SitApproach`).
    Each clip passes the whole-motion checks (:func:`ssomotion.data.synthetic.checked`):
    a draw that fails is drawn again (noted in ``issues``), up to 5 times, else left out."""
    from ssomotion.data import synthetic as syn
    from ssomotion.data.posing import BodyGeometry

    geom = BodyGeometry.of(body_model)
    seqs = np.random.SeedSequence([seed, 7]).spawn(n)
    kinds = ("walk", "sit", "walk", "stand_up", "walk", "lie", "walk", "get_up")
    out = []
    for k in progress_bar(range(n), progress, desc="synthetic", unit="clip"):
        rng = np.random.default_rng(seqs[k])
        kind = kinds[k % len(kinds)]

        def make():
            """One draw: the motion and its clip meta."""
            if kind == "walk":
                return syn.walk(rng, geom), {}
            if kind in ("sit", "stand_up"):
                h = float(rng.uniform(0.35, 0.65))
                approach = syn.SitApproach.sample(rng) if rng.random() < syn.APPROACH_SHARE else None
                m, info = (syn.sit_down if kind == "sit" else syn.stand_up)(rng, geom, h, approach=approach)
                meta = {"seat_height": h, "contact": info.contact}
                if approach is not None:
                    meta["approach"] = {"distance": approach.distance, "lateral": approach.lateral, "turn_deg": float(np.degrees(approach.turn))}
                return m, meta
            h = float(rng.uniform(0.40, 0.60))
            m, info = (syn.lie_down if kind == "lie" else syn.get_up)(rng, geom, h)
            return m, {"surface_height": h, "contact": info.contact}

        clip_id = f"synthetic/{kind}_{k:05d}"
        m, meta, faults = syn.checked(make, body_model)
        if issues is not None:
            for i, why in enumerate(faults):
                issues.add(f"{clip_id}: draw {i + 1} failed the clip checks ({why}); " + ("drawn again" if m is not None else "left out"))
        if m is not None:
            out.append(Clip(clip_id, "synthetic", m, {"seed": [seed, k], "kind": kind, **meta}))
    return out


def clip_split(clip: Clip, fraction: float, counts: Counter) -> str:
    """``test`` for about ``fraction`` of the clips of sources with at least 10 clips (by a
    hash of the clip id, stable across builds), else ``train``."""
    if counts[clip.source] < 10 or fraction <= 0:
        return "train"
    base = clip.id.split("#")[0]
    return "test" if (zlib.crc32(base.encode()) % 1000) < fraction * 1000 else "train"


# ============================================================================ build
@dataclass
class BuildResult:
    manifest: dict
    issues: Issues
    seconds: float


def build_corpus(config: BuildConfig, body_model=None) -> BuildResult:
    """Build the base and scene-paired corpora into ``config.out`` (see the module docstring)."""
    from ssomotion.threads import torch_threads

    with torch_threads(1):  # many small forward passes: threads only contend (10x slower on a busy 2-core box)
        return _build(config, body_model)


def _build(config: BuildConfig, body_model) -> BuildResult:
    from ssomotion.body.model import default_body_model

    t0 = time.perf_counter()
    cfg = config.resolved()
    body_model = body_model or default_body_model()
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    issues = Issues()
    for what, p in (("--amass", cfg.amass), ("--humanise", cfg.humanise), ("--deepmimic", cfg.deepmimic)):
        if p is not None and not Path(p).exists():
            raise InputFileError(p, f"no such file or folder (given as {what})")
    clips: list[Clip] = []
    clips += read_bvh_clips(cfg.bvh, body_model, issues, cfg.progress)
    if cfg.deepmimic is not None:
        clips += read_deepmimic_clips(cfg.deepmimic, body_model, issues, cfg.progress)
    if cfg.amass is not None:
        clips += read_amass_clips(cfg.amass, cfg.babel, body_model, issues, cfg.progress)
    elif cfg.babel:
        issues.add("--babel given without --amass: BABEL labels need the AMASS sequences they label (ignored)")
    if cfg.humanise is not None:
        clips += read_humanise_clips(cfg.humanise, body_model, issues)
    if cfg.synthetic > 0:
        clips += synthetic_clips(cfg.synthetic, cfg.seed, body_model, cfg.progress, issues)
    for c in clips:
        if len(c.motion) < WINDOW and c.source != "synthetic":
            issues.add(f"clip {c.id}: {len(c.motion)} frames, shorter than one {WINDOW}-frame window (skipped)")
    clips = [c for c in clips if len(c.motion) >= WINDOW]
    if not clips:
        raise SSOMotionError("no usable motion clips: every source was empty or unreadable" + (f" ({len(issues)} problem(s): {issues.lines[0]} ...)" if issues.lines else ""))
    base = build_base(clips, out / "base", body_model, cfg, issues)
    paired = {"counts": {}, "shards": {}, "hashes": {}, "clips": [], "rooms": {}}
    if cfg.paired > 0:
        from ssomotion.data.pairing import build_paired

        paired = build_paired(out / "paired", body_model, cfg, base["walk_windows"], issues)
    manifest = _manifest(cfg, body_model, clips, base, paired, issues, time.perf_counter() - t0)
    save_json(out / MANIFEST, manifest)
    return BuildResult(manifest, issues, time.perf_counter() - t0)


def build_base(clips: list[Clip], folder: Path, body_model, cfg: BuildConfig, issues: Issues) -> dict:
    """Windows (stride 15) and their mirror images of every clip, by split."""
    counts_by_source = Counter(c.source for c in clips)
    writers = {s: ShardWriter(folder, s, cfg.shard_size) for s in ("train", "test")}
    per_action = {s: Counter() for s in ("train", "test")}
    clip_rows, walk_windows = [], []
    for ci, clip in enumerate(progress_bar(clips, cfg.progress, desc="base windows", unit="clip")):
        split = clip_split(clip, cfg.test_fraction, counts_by_source)
        n_win = 0
        for mirrored, motion in ((False, clip.motion), (True, clip.motion.mirror(body_model))):
            w = cut_windows(motion, body_model, stride=BASE_STRIDE)
            keep = w.action >= 0
            if not keep.any():
                continue
            w = Windows(*(a[keep] for a in (w.motion, w.joints, w.action, w.start, w.anchor_pelvis, w.anchor_heading)))
            names = [ACTIONS[a] for a in w.action]
            goal, hint = window_goals(w, names)
            n = len(w)
            writers[split].add(
                motion=w.motion, joints=w.joints, action=w.action.astype(np.int8),
                source=np.full(n, SOURCES.index(clip.source), np.int8), clip=np.full(n, ci, np.int32),
                start=w.start.astype(np.int32), mirrored=np.full(n, mirrored), goal=goal, dir_hint=hint,
            )  # fmt: skip
            per_action[split].update(names)
            n_win += n
            if split == "train" and clip.source != "synthetic":
                walk = w.action == ACTION_ID["walk"]
                if walk.any():
                    walk_windows.append((clip.source, clip.id, Windows(*(a[walk] for a in (w.motion, w.joints, w.action, w.start, w.anchor_pelvis, w.anchor_heading)))))
        acts = Counter(a for a in clip.motion.actions if a)
        clip_rows.append({"id": clip.id, "source": clip.source, "split": split, "frames": len(clip.motion),
                          "action": acts.most_common(1)[0][0] if acts else "", "windows": n_win, "meta": clip.meta})  # fmt: skip
    for w in writers.values():
        w.close()
    return {
        "clips": clip_rows,
        "counts": {s: {a: per_action[s].get(a, 0) for a in ACTIONS} for s in per_action},
        "shards": {s: writers[s].files for s in writers},
        "hashes": {f"base/{k}": v for w in writers.values() for k, v in w.hashes.items()},
        "walk_windows": walk_windows,
    }


def _manifest(cfg: BuildConfig, body_model, clips: list[Clip], base: dict, paired: dict, issues: Issues, seconds: float) -> dict:
    counts = {
        "base": {a: base["counts"]["train"][a] + base["counts"]["test"][a] for a in ACTIONS},
        "paired": {a: sum(paired["counts"].get(s, {}).get(a, 0) for s in ("train", "test")) for a in ACTIONS},
    }
    clip_table: dict[str, dict[str, int]] = {s: {a: 0 for a in ACTIONS} for s in SOURCES}
    for row in base["clips"]:
        if row["action"]:
            clip_table[row["source"]][row["action"]] += 1
    hashes = {**base["hashes"], **paired.get("hashes", {})}
    corpus_hash = hashlib.sha256(json.dumps({"format": FORMAT, "shards": sorted(hashes.items()), "config": cfg.to_json()},
                                            sort_keys=True).encode()).hexdigest()  # fmt: skip
    return {
        "format": FORMAT,
        "fps": 30,
        "window": WINDOW,
        "stride": {"base": BASE_STRIDE, "paired": PAIRED_STRIDE},
        "actions": list(ACTIONS),
        "sources": list(SOURCES),
        "body_model": body_model.describe(),
        "counts": counts,
        "split_counts": {"base": base["counts"], "paired": paired.get("counts", {})},
        "clip_counts": clip_table,
        "shards": {"base": base["shards"], "paired": paired.get("shards", {})},
        "clips": base["clips"],
        "paired_clips": paired.get("clips", []),
        "rooms": paired.get("rooms", {}),
        "hashes": {"corpus": corpus_hash, "shards": hashes},
        "goals": {
            "walk": "pelvis at the window's last frame (the waypoint reached at the end of the round); pelvis-only hint",
            "sit/lie": "the pose at the contact frame (pelvis on the seat / lying surface); per-joint hint",
            "stand_up": "the pose at the clip's last frame; per-joint hint",
            "base": "the window's own last frame",
        },
        "config": cfg.to_json(),
        "bad_inputs": list(issues),
        "build_seconds": round(seconds, 1),
    }


def summary_table(manifest: dict) -> str:
    """Clips per action and source, then windows per corpus and action, as text."""
    acts = manifest["actions"]
    lines = ["clips      " + "".join(f"{a:>10}" for a in acts) + f"{'total':>10}"]
    for src, row in manifest["clip_counts"].items():
        total = sum(row.values())
        if total:
            lines.append(f"{src:<11}" + "".join(f"{row[a]:>10}" for a in acts) + f"{total:>10}")
    lines.append("windows    " + "".join(f"{a:>10}" for a in acts) + f"{'total':>10}")
    for name, row in manifest["counts"].items():
        lines.append(f"{name:<11}" + "".join(f"{row[a]:>10}" for a in acts) + f"{sum(row.values()):>10}")
    return "\n".join(lines)
