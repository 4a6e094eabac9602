"""Text encoders, label embedding tables and the ``ssomotion semantics`` command."""

from __future__ import annotations

import gc

import numpy as np
import pytest

from ssomotion.cli import main
from ssomotion.errors import InputFileError, SSOMotionError, ValueRangeError
from ssomotion.semantics import GLOBAL, NYU40, REPLICA
from ssomotion.semantics.encoders import (
    CLIP_WEIGHTS_ENV,
    MiniLMEncoder,
    OpenCLIPEncoder,
    get_encoder,
    prepare_name,
    unwrap_state_dict,
)
from ssomotion.semantics.table import (
    LabelTable,
    build_table,
    default_table,
    label_index_map,
    load_table,
    save_table,
    table_paths,
)


def _assert_unit_rows(emb: np.ndarray) -> None:
    np.testing.assert_allclose(np.linalg.norm(emb, axis=1), 1.0, atol=1e-5)


def _assert_table_rows(table: LabelTable) -> None:
    assert table.embeddings.dtype == np.float32
    assert table.embeddings.shape == (len(table.names), table.dim)
    assert table.names[0] == "void" and not table.embeddings[0].any()
    _assert_unit_rows(table.embeddings[1:])


@pytest.fixture(scope="module")
def minilm() -> MiniLMEncoder:
    return MiniLMEncoder()


# ---------------------------------------------------------------------------- encoders


def test_prepare_name_replaces_separators():
    assert prepare_name("other_furniture") == "other furniture"
    assert prepare_name("tv-stand") == "tv stand"
    assert prepare_name(" set-of-clothing ") == "set of clothing"


@pytest.mark.slow
def test_minilm_encodes_real_text(minilm):
    emb = minilm.encode(["sofa", "couch", "ceiling"])
    assert emb.shape == (3, 384) and emb.dtype == np.float32
    _assert_unit_rows(emb)
    cos = emb @ emb.T
    assert cos[0, 1] > cos[0, 2] + 0.2


def test_minilm_separators_are_spaces(minilm):
    a, b = minilm.encode(["shower_curtain", "shower curtain"])
    np.testing.assert_allclose(a, b, atol=1e-6)


def test_encode_edge_cases(minilm):
    assert minilm.encode([]).shape == (0, 384)
    with pytest.raises(ValueRangeError):
        minilm.encode("sofa")
    with pytest.raises(ValueRangeError):
        minilm.encode(["_"])


def test_get_encoder_names():
    assert isinstance(get_encoder("minilm"), MiniLMEncoder)
    with pytest.raises(ValueRangeError, match="unknown text encoder"):
        get_encoder("bert")


def test_unwrap_state_dict():
    raw = {"a": 1, "b": 2}
    assert unwrap_state_dict(raw) == raw
    assert unwrap_state_dict({"state_dict": raw, "epoch": 3}) == raw
    assert unwrap_state_dict({"state_dict": {"module.a": 1, "module.b": 2}}) == raw
    with pytest.raises(ValueError):
        unwrap_state_dict([1, 2])


# ---------------------------------------------------------------------------- tables


def test_build_table_rows(minilm):
    table = build_table(NYU40, minilm)
    assert (table.encoder, table.dim, table.vocabulary) == ("minilm", 384, "nyu40")
    assert table.vocabulary_hash == NYU40.hash and table.names == NYU40.names
    _assert_table_rows(table)
    assert not table.embeddings.flags.writeable


def test_shipped_table_matches_fresh_build(minilm):
    shipped = default_table()
    assert shipped.embeddings.shape == (137, 384)
    assert shipped.vocabulary == "global" and shipped.vocabulary_hash == GLOBAL.hash
    assert shipped.names == GLOBAL.names
    _assert_table_rows(shipped)
    fresh = build_table(GLOBAL, minilm)
    np.testing.assert_allclose(shipped.embeddings, fresh.embeddings, atol=1e-5)


def test_save_load_round_trip(tmp_path, minilm):
    table = build_table(REPLICA, minilm)
    npy, meta = save_table(table, tmp_path / "sub" / "replica_minilm")
    assert (npy.name, meta.name) == ("replica_minilm.npy", "replica_minilm.json")
    assert table_paths(npy) == table_paths(meta) == (npy, meta)
    back = load_table(npy, REPLICA)
    assert back.names == table.names and back.encoder_info == table.encoder_info
    np.testing.assert_array_equal(back.embeddings, table.embeddings)


def test_load_table_vocabulary_mismatch(tmp_path, minilm):
    save_table(build_table(NYU40, minilm), tmp_path / "t")
    with pytest.raises(SSOMotionError, match="built for vocabulary 'nyu40'") as e:
        load_table(tmp_path / "t", GLOBAL)
    assert "\n" not in str(e.value) and "--vocab global" in str(e.value)


def test_load_table_detects_broken_pairs(tmp_path, minilm):
    table = build_table(NYU40, minilm)
    npy, _ = save_table(table, tmp_path / "t")
    np.save(npy, table.embeddings[::-1].copy())
    with pytest.raises(InputFileError, match="checksum"):
        load_table(tmp_path / "t")
    npy.unlink()
    with pytest.raises(InputFileError, match="missing"):
        load_table(tmp_path / "t")


def test_label_index_map():
    labels = np.array([[0, 5], [136, 7]], dtype=np.uint8)
    idx = label_index_map(labels)
    assert idx.dtype == np.int64 and idx.shape == (2, 2)
    np.testing.assert_array_equal(idx, labels)
    reduced = np.arange(len(GLOBAL))[:, None] * np.ones((1, 16))  # stands in for Linear(table)
    assert reduced[idx].shape == (2, 2, 16)
    with pytest.raises(ValueRangeError, match="label map"):
        label_index_map(np.array([[137]]))
    with pytest.raises(ValueRangeError, match="label map"):
        label_index_map(np.array([[-1]]), NYU40)
    with pytest.raises(ValueRangeError, match="integer"):
        label_index_map(np.zeros((2, 2), dtype=np.float32))


# ---------------------------------------------------------------------------- open_clip


@pytest.fixture(scope="module")
def clip_weights(tmp_path_factory):
    """A randomly initialised open_clip ViT-B-32, saved as a raw state dict (one instance)."""
    import open_clip
    import torch

    torch.manual_seed(0)
    model = open_clip.create_model("ViT-B-32", pretrained=None)
    path = tmp_path_factory.mktemp("clip") / "vit_b_32_random.pt"
    torch.save(model.state_dict(), path)
    del model
    gc.collect()
    return path


@pytest.mark.slow
def test_clip_encoder_loads_local_weights(clip_weights, monkeypatch):
    names = ["sofa", "other_furniture", "tv-stand"]
    first = OpenCLIPEncoder(weights=clip_weights).encode(names)
    assert first.shape == (3, 512) and first.dtype == np.float32
    _assert_unit_rows(first)
    assert not np.allclose(first[0], first[1])
    gc.collect()
    monkeypatch.setenv(CLIP_WEIGHTS_ENV, str(clip_weights))
    encoder = get_encoder("clip")  # second, independent load, via the environment variable
    np.testing.assert_allclose(encoder.encode(names), first, atol=1e-6)
    table = build_table(NYU40, encoder)
    assert (table.encoder, table.dim) == ("clip", 512)
    _assert_table_rows(table)
    assert table.encoder_info["quick_gelu"] is False
    assert table.encoder_info["weights_sha256"] == encoder.weights_sha256


def test_clip_missing_weights_error(tmp_path, monkeypatch):
    monkeypatch.delenv(CLIP_WEIGHTS_ENV, raising=False)
    for kw in ({}, {"weights": tmp_path / "nope.pt"}):
        with pytest.raises(InputFileError, match="CLIP weights file is missing") as e:
            OpenCLIPEncoder(**kw)
        assert "--clip-weights" in str(e.value) and CLIP_WEIGHTS_ENV in str(e.value)


def test_clip_wrong_file_error(tmp_path):
    import torch

    path = tmp_path / "other.pt"
    torch.save({"state_dict": {"weight": torch.zeros(2)}}, path)
    with pytest.raises(InputFileError, match="not an open_clip ViT-B-32 state dict"):
        OpenCLIPEncoder(weights=path).encode(["sofa"])
    path.write_bytes(b"not a checkpoint")
    with pytest.raises(InputFileError, match="cannot read CLIP weights"):
        OpenCLIPEncoder(weights=path).encode(["sofa"])


# ---------------------------------------------------------------------------- CLI


def test_cli_table_writes_files(tmp_path, capsys):
    out = tmp_path / "nyu40_minilm"
    assert main(["semantics", "table", "--vocab", "nyu40", "--encoder", "minilm", "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert str(out) + ".npy" in printed and str(out) + ".json" in printed
    _assert_table_rows(load_table(out, NYU40))


def test_cli_table_clip_without_weights(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv(CLIP_WEIGHTS_ENV, raising=False)
    assert main(["semantics", "table", "--encoder", "clip", "-o", str(tmp_path / "t")]) == 2
    assert "CLIP weights file is missing" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_cli_nearest(capsys):
    assert main(["semantics", "nearest", "couch", "--k", "3"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 4 and "sofa" in lines[1]
