"""Corpus build (shards, manifest, counts, hashes, bad inputs) and the MotionCorpus dataset
contract the model is built against."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ssomotion.data.corpus import BuildConfig, build_corpus, summary_table
from ssomotion.data.dataset import ITEM_KEYS, MotionCorpus, open_corpus, plane_shape
from ssomotion.data.pairing import TEST_SEED_START, cached_room_occupancy
from ssomotion.errors import InputFileError
from ssomotion.occupancy import triplane_fast
from ssomotion.occupancy.triplane import MODEL_PLANES
from test_data_bvh import standing_frames, write_cmu_bvh

ACTIONS = ("walk", "sit", "stand_up", "lie")


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    root = tmp_path_factory.mktemp("corpus")
    src = tmp_path_factory.mktemp("src")
    write_cmu_bvh(src / "stand.bvh", standing_frames(600))
    (src / "broken.bvh").write_text("HIERARCHY\nROOT Hips\n{\n")
    np.savez(src / "h_poses.npz", poses=np.zeros((40, 156)), trans=np.zeros((40, 3)), mocap_framerate=np.array(60.0))
    cfg = BuildConfig(out=root / "c", bvh=[src / "stand.bvh", src / "broken.bvh"], amass=src, use_shipped=False,
                      synthetic=12, paired=120, progress=False)  # fmt: skip
    result = build_corpus(cfg)
    return root / "c", result


@pytest.mark.slow
def test_manifest_counts_sources_and_hashes(corpus):
    root, result = corpus
    m = json.loads((root / "manifest.json").read_text())
    assert m == json.loads(json.dumps(result.manifest))
    assert set(m["counts"]) >= {"base", "paired"} and set(m["counts"]["base"]) == set(ACTIONS)
    assert sum(m["counts"]["paired"].values()) == 120
    for name in ("base", "paired"):
        n = 0
        for split, files in m["shards"][name].items():
            for f in files:
                with np.load(root / name / f) as z:
                    n += len(z["action"])
                    assert z["motion"].dtype == np.float32 and z["motion"].shape[1:] == (30, 69)
                    assert z["joints"].shape[1:] == (30, 22, 3) and z["action"].dtype == np.int8
                    assert z["source"].dtype == np.int8 and z["dir_hint"].shape[1:] == (66,)
                assert m["hashes"]["shards"][f"{name}/{f}"]
        assert n == sum(m["counts"][name].values())
    assert m["sources"] == ["amass", "humanise", "cmu_bvh", "deepmimic", "synthetic"]
    assert len(m["hashes"]["corpus"]) == 64
    assert m["rooms"]["train"] and min(m["rooms"]["test"]) >= TEST_SEED_START > max(m["rooms"]["train"])
    assert "walk" in summary_table(m) and "cmu_bvh" in summary_table(m)


def test_bad_inputs_are_reported_and_the_build_goes_on(corpus):
    _, result = corpus
    text = "\n".join(result.manifest["bad_inputs"])
    assert "broken.bvh: not a BVH file" in text
    assert "SMPL-H" in text and "h_poses.npz" in text
    assert any(c["source"] == "cmu_bvh" for c in result.manifest["clips"])


def test_build_is_deterministic(tmp_path):
    def build(out):
        return build_corpus(BuildConfig(out=out, use_shipped=False, synthetic=4, paired=0, progress=False)).manifest
    a, b = build(tmp_path / "a"), build(tmp_path / "b")
    assert a["hashes"]["corpus"] == b["hashes"]["corpus"]


def test_items_follow_the_contract(corpus):
    root, _ = corpus
    ds = MotionCorpus(root, split="train")
    assert ds.kind == "mixed" and len(ds) == 8 * -(-ds.n_paired // 7)
    seen = set()
    for i in range(16):
        item = ds[i]
        assert set(item) == set(ITEM_KEYS)
        assert item["motion"].shape == (30, 69) and item["motion"].dtype == np.float32
        assert item["joints"].shape == (30, 22, 3) and item["joints"].dtype == np.float32
        assert item["action"].dtype == np.int64 and 0 <= item["action"] < 4
        assert item["scene_valid"].dtype == np.float32 and item["dir_hint"].shape == (66,) and item["goal"].shape == (3,)
        for p in MODEL_PLANES:
            h, w = plane_shape(p)
            assert item[f"{p}_depth"].shape == (h, w) and item[f"{p}_depth"].dtype == np.float32
            assert item[f"{p}_rgb"].shape == (h, w, 3) and item[f"{p}_rgb"].dtype == np.uint8
            assert item[f"{p}_label"].shape == (h, w) and item[f"{p}_label"].dtype == np.int64
        seen.add(float(item["scene_valid"]))
        if item["scene_valid"] == 0:
            assert i % 8 == 7 and all(not item[f"{p}_depth"].any() for p in MODEL_PLANES)
        else:
            assert item["down_label"].max() > 0  # the room is seen
        # canonical at the first frame
        x = item["joints"][0, 2] - item["joints"][0, 1]
        assert np.abs(item["joints"][0, 0, :2]).max() < 1e-4 and abs(x[1]) < 1e-4 and x[0] > 0
    assert seen == {0.0, 1.0}


def test_maps_are_the_rooms_at_the_anchor(corpus):
    root, _ = corpus
    ds = MotionCorpus(root, split="test")
    assert ds.kind == "paired" and len(ds) == ds.n_paired > 0
    row = 0
    seed = int(ds.paired["room_seed"][row])
    assert seed >= TEST_SEED_START
    expect = triplane_fast(cached_room_occupancy(str(ds.room_file(seed))), ds.anchor(row)).to_arrays()
    item = ds[row]
    for p in MODEL_PLANES:
        np.testing.assert_array_equal(item[f"{p}_depth"], expect[f"{p}_depth"])
        np.testing.assert_array_equal(item[f"{p}_label"], expect[f"{p}_label"])


def test_stages_and_errors(corpus, tmp_path):
    root, _ = corpus
    base = open_corpus(root, stage="base")
    assert base.kind == "base" and base[0]["scene_valid"] == 0 and len(base) == base.n_base
    assert open_corpus(root, stage="control").kind == "mixed"
    assert MotionCorpus(root).manifest["format"].startswith("ssomotion.corpus")
    with pytest.raises(InputFileError, match="no corpus manifest"):
        MotionCorpus(tmp_path)


def test_amass_with_babel_labels_and_humanise_enter_the_base_corpus(tmp_path):
    from test_data_amass import write as write_amass
    from test_data_babel import RECORD
    from test_data_humanise import anno, motion_tuple, write_dataset

    amass = tmp_path / "amass" / "CMU" / "07"
    amass.mkdir(parents=True)
    write_amass(amass / "07_01_stageii.npz", fps=60.0, **_long_amass(361))
    (tmp_path / "babel.json").write_text(json.dumps({"7": RECORD}))
    write_dataset(tmp_path / "humanise", [anno("sit", "000123")], {"000123": motion_tuple(60)})
    cfg = BuildConfig(out=tmp_path / "c", amass=tmp_path / "amass", babel=[tmp_path / "babel.json"],
                      humanise=tmp_path / "humanise", use_shipped=False, synthetic=0, paired=0, progress=False)  # fmt: skip
    m = build_corpus(cfg).manifest
    ids = [c["id"] for c in m["clips"]]
    assert "amass/07/07_01#0" in ids and any(i.startswith("humanise/sit/000123") for i in ids)
    assert m["clip_counts"]["amass"]["walk"] == 1 and m["clip_counts"]["amass"]["sit"] == 1
    assert m["clip_counts"]["humanise"]["sit"] == 1
    assert m["counts"]["base"]["walk"] > 0 and m["counts"]["base"]["sit"] > 0


def _long_amass(n: int) -> dict:
    from test_data_amass import smplx_arrays

    return {k: v for k, v in smplx_arrays(n).items() if k in ("poses", "trans")}
