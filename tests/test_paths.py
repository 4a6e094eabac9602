"""The one resolver of the shipped assets and of the cache (ssomotion.paths)."""

from __future__ import annotations

from pathlib import Path

from ssomotion import paths


def test_checkout_assets_are_used_when_nothing_else_is_set(monkeypatch):
    monkeypatch.delenv(paths.ENV_ASSETS, raising=False)
    assert paths.packaged_assets() is None  # the checkout's package carries no copy (git holds one)
    assert paths.assets_dir() == paths.CHECKOUT_ASSETS == Path(__file__).resolve().parents[1] / "assets"
    assert paths.asset_path("checkpoints/ssomotion_small_control.pt").is_file()
    assert paths.asset_path("label_tables/global_minilm.npy").is_file()


def test_a_user_assets_folder_wins(monkeypatch, tmp_path):
    monkeypatch.setenv(paths.ENV_ASSETS, str(tmp_path))
    assert paths.asset_path("label_tables/global_minilm") == tmp_path / "label_tables" / "global_minilm"


def test_cache_dir_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv(paths.ENV_CACHE, str(tmp_path))
    assert paths.cache_dir("corpus") == tmp_path / "corpus"
    monkeypatch.delenv(paths.ENV_CACHE)
    assert paths.cache_dir("body") == Path.home() / ".cache" / "ssomotion" / "body"
