"""HUMANISE: motion.pkl / anno.pkl fixtures in the real layout, the scene alignment
(rotation about the pelvis, the anchor frame), safe unpickling and bad files."""

from __future__ import annotations

import os
import pickle

import numpy as np
import pytest

from ssomotion.body.model import default_body_model
from ssomotion.body.motion import Motion
from ssomotion.data.clips import Issues
from ssomotion.data.readers.humanise import (
    aligned_motion,
    load_pickle,
    read_humanise,
    read_humanise_annotations,
    read_humanise_motion,
)
from ssomotion.data.rotations import from_rotvec, rot_z
from ssomotion.errors import InputFileError


def motion_tuple(n: int = 40, seed: int = 0):
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 1, n)[:, None]
    orient = np.repeat([[np.pi / 2, 0.0, 0.0]], n, 0)
    body = 0.2 * np.sin(2 * np.pi * t + rng.uniform(0, 6, 63))
    trans = np.concatenate([0.5 * t, 1.2 * t, np.full((n, 1), 0.55)], axis=1)
    joints = np.zeros((n, 127, 3))
    return ("male", trans, orient, np.zeros(16), body, np.zeros((n, 90)), np.zeros((n, 3)), np.zeros((n, 6)), joints)


def anno(action="sit", motion="000123", rotation=0.7, translation=(1.0, -2.0, 0.0)):
    return {"action": action, "motion": motion, "scene": "scene0001_00", "scene_translation": np.array([0.1, 0.2, 0.0]),
            "translation": np.array(translation), "rotation": rotation, "utterance": "sit on the chair",
            "object_id": 7, "object_label": "chair", "object_semantic_label": 5}  # fmt: skip


def write_dataset(root, annos, motions):
    (root / "align_data_release" / "sit").mkdir(parents=True)
    with open(root / "align_data_release" / "sit" / "anno.pkl", "wb") as f:
        pickle.dump(annos, f)
    for mid, tup in motions.items():
        d = root / "pure_motion" / "sit" / mid
        d.mkdir(parents=True)
        with open(d / "motion.pkl", "wb") as f:
            pickle.dump(tup, f)


def test_read_motion_and_annotations(tmp_path):
    write_dataset(tmp_path, [anno(), anno("stand up", "000124"), anno("jump", "000125")], {"000123": motion_tuple()})
    hm = read_humanise_motion(tmp_path / "pure_motion" / "sit" / "000123" / "motion.pkl")
    assert hm.params.shape == (40, 69) and hm.gender == "male" and hm.joints.shape == (40, 127, 3)
    annos = read_humanise_annotations(tmp_path / "align_data_release" / "sit" / "anno.pkl")
    assert [a.action for a in annos] == ["sit", "stand_up", ""]
    assert annos[0].anchor_last and not annos[1].anchor_last


@pytest.mark.parametrize("action, anchor", [("sit", -1), ("walk", -1), ("lie", -1), ("stand up", 0)])
def test_alignment_rotates_about_the_pelvis_and_moves_the_anchor(tmp_path, action, anchor):
    bm = default_body_model()
    write_dataset(tmp_path, [anno(action)], {"000123": motion_tuple()})
    a = read_humanise_annotations(tmp_path / "align_data_release" / "sit" / "anno.pkl")[0]
    hm = read_humanise_motion(tmp_path / "pure_motion" / "sit" / "000123" / "motion.pkl")
    raw = Motion(hm.params)
    m = aligned_motion(hm, a, bm)
    j0, j1 = raw.joints(bm).astype(np.float64), m.joints(bm).astype(np.float64)
    # the anchor frame's pelvis lands on `translation` (xy), height kept
    np.testing.assert_allclose(j1[anchor, 0, :2], [1.0, -2.0], atol=1e-4)
    # every joint moved rigidly: T = Translate(t) Rz(r) Translate(-pelvis_xy(anchor))
    r = rot_z(0.7)
    c = np.array([j0[anchor, 0, 0], j0[anchor, 0, 1], 0.0])
    np.testing.assert_allclose(j1, (j0 - c) @ r.T + np.array([1.0, -2.0, 0.0]), atol=1e-4)
    np.testing.assert_allclose(from_rotvec(m.params[:, :3]), r @ from_rotvec(hm.params[:, :3]), atol=1e-5)
    assert set(m.actions) == {a.action}


def test_read_dataset_skips_and_reports(tmp_path):
    bm = default_body_model()
    bad = list(motion_tuple())
    bad[1] = bad[1].copy()
    bad[1][3, 0] = np.nan
    write_dataset(tmp_path, [anno(), anno("sit", "000200"), anno("sit", "000999"), anno("jump", "000123")],
                  {"000123": motion_tuple(), "000200": tuple(bad)})  # fmt: skip
    issues = Issues()
    out = read_humanise(tmp_path, bm, issues)
    assert len(out) == 1 and out[0][1].motion == "000123"
    text = "\n".join(issues)
    assert "clip humanise/000200: 1 frame(s) with NaN" in text
    assert "motion '000999' has no motion.pkl" in text


def test_unreadable_and_unsafe_pickles(tmp_path):
    p = tmp_path / "motion.pkl"
    p.write_bytes(b"\x80\x04not a pickle")
    with pytest.raises(InputFileError, match="unreadable pickle"):
        read_humanise_motion(p)

    class Evil:
        def __reduce__(self):
            return (os.system, ("echo owned",))

    q = tmp_path / "anno.pkl"
    q.write_bytes(pickle.dumps([Evil()]))
    with pytest.raises(InputFileError, match="refusing to load"):
        load_pickle(q)
    r = tmp_path / "short.pkl"
    r.write_bytes(pickle.dumps(("male", np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(16), np.zeros((0, 63)))))
    with pytest.raises(InputFileError, match="zero-length"):
        read_humanise_motion(r)
