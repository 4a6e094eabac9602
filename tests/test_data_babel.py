"""BABEL labels: per-frame actions folded onto walk / sit / stand_up / lie, clips cut at
frames without a kept label, the split-file and single-record layouts, bad files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ssomotion.body.motion import Motion
from ssomotion.data.clips import Clip, split_by_actions
from ssomotion.data.readers.babel import parse_babel_record, read_babel
from ssomotion.errors import InputFileError

RECORD = {
    "feat_p": "CMU/CMU/07/07_01_poses.npz",
    "dur": 6.0,
    "seq_ann": {"labels": [{"act_cat": ["walk"], "proc_label": "walk"}]},
    "frame_ann": {"labels": [
        {"act_cat": ["walk"], "start_t": 0.0, "end_t": 2.0},
        {"act_cat": ["turn"], "start_t": 2.0, "end_t": 2.5},
        {"act_cat": ["wave", "gesture"], "start_t": 2.5, "end_t": 3.5},
        {"act_cat": ["sit"], "start_t": 3.5, "end_t": 5.0},
        {"act_cat": ["walk", "stand up"], "start_t": 5.0, "end_t": 6.0},
    ]},
}  # fmt: skip


def test_frame_actions_fold_and_cut():
    seq = parse_babel_record(RECORD)
    acts = seq.frame_actions(181, 30.0)
    assert acts[0] == acts[59] == "walk"
    assert acts[70] == "walk"  # turn folds into walk
    assert acts[90] == ""  # waving is none of the four
    assert acts[120] == "sit"
    assert acts[170] == "stand_up"  # a transition wins over walking on the same frames
    clip = Clip("amass/07/07_01", "amass", Motion(np.zeros((181, 69)), actions=acts))
    pieces = split_by_actions(clip)
    assert [p.id for p in pieces] == ["amass/07/07_01#0", "amass/07/07_01#1"]
    assert len(pieces[0].motion) == 76 and set(pieces[1].motion.actions) == {"sit", "stand_up"}


def test_sequence_labels_used_without_frame_labels():
    rec = {**RECORD, "frame_ann": None}
    seq = parse_babel_record(rec)
    assert set(seq.frame_actions(10, 30.0)) == {"walk"}


def test_split_file_and_single_record(tmp_path):
    p = tmp_path / "train.json"
    p.write_text(json.dumps({"7": RECORD, "8": {**RECORD, "feat_p": "x/08/08_02_poses.npz"}}))
    seqs = read_babel(p)
    assert [s.sid for s in seqs] == ["7", "8"] and seqs[1].feat_p.endswith("08_02_poses.npz")
    q = tmp_path / "one.json"
    q.write_text(json.dumps(RECORD))
    assert len(read_babel(q)) == 1


@pytest.mark.parametrize(
    "content, message",
    [
        ("{oops", "not a readable BABEL JSON"),
        ("[]", "expected an object of sequence records"),
        (json.dumps({"1": {"frame_ann": {"labels": "walk"}}}), "must be an object with a 'labels' list"),
        (json.dumps({"1": {"frame_ann": {"labels": [{"act_cat": ["walk"], "start_t": 2, "end_t": 1}]}}}), "bad times"),
        (json.dumps({"1": {"feat_p": "x"}}), "expected 'frame_ann' or 'seq_ann'"),
    ],
)
def test_bad_babel_files(tmp_path, content, message):
    p = tmp_path / "b.json"
    p.write_text(content)
    with pytest.raises(InputFileError, match=message):
        read_babel(p)
