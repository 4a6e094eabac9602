"""The prediction benchmark's built-in corpus: built once into the cache, then reused.

Without ``--corpus``, ``ssomotion evaluate`` predicts the held-out windows of a small build
of the default corpus (:data:`BUILD`: the shipped capture data of ``../shared/data/mocap``
and :data:`BUILD` ``["paired"]`` scene-paired windows: 20-40 s on a busy 2-core machine,
where ``ssomotion data build`` takes 90 s to 8 min). Its test split is the first
``round(paired * test_fraction)`` = 20 windows of the default build's test split (200):
the held-out rooms are visited in the same seed order with the same per-room generators,
and synthetic clips never feed the scene-paired windows (checked once: every array of the
20 windows equals the default build's first 20, bit for bit, but the clip index).

The folder is ``<cache>/builtin-<key>``, where ``<cache>`` is ``--cache-dir``, else
``$SSOMOTION_CACHE/corpus``, else ``~/.cache/ssomotion/corpus``, and ``<key>`` hashes
the build settings and the capture files read, so changed inputs give a new folder. A
build goes to a temporary sibling and is renamed into place when complete, so an
interrupted build leaves nothing that looks finished.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
from pathlib import Path

from ssomotion.paths import cache_dir

log = logging.getLogger(__name__)

#: Build settings of the built-in corpus (BuildConfig fields); 2 synthetic clips keep a
#: build possible when no capture data is present.
BUILD = {"synthetic": 2, "paired": 200, "seed": 0, "test_fraction": 0.1}
#: Bump when the corpus builder changes what it writes for the same inputs.
VERSION = 1


def default_cache_dir() -> Path:
    """``$SSOMOTION_CACHE/corpus``, else ``~/.cache/ssomotion/corpus``."""
    return cache_dir("corpus")


def _sources() -> list[tuple[str, int]]:
    """(name, size) of every capture file a default build reads."""
    from ssomotion.data.corpus import BuildConfig

    cfg = BuildConfig(out=Path("."), **BUILD).resolved()
    files = list(cfg.bvh)
    if cfg.deepmimic is not None:
        files += sorted(p for p in Path(cfg.deepmimic).rglob("*") if p.is_file())
    return [(f.name, f.stat().st_size) for f in files]


def corpus_key() -> str:
    """16 hex digits naming the inputs of the built-in corpus (settings, capture files, body)."""
    from ssomotion.data.corpus import FORMAT

    what = {"version": VERSION, "format": FORMAT, "build": BUILD, "sources": _sources(),
            "smplx": os.environ.get("SSOMOTION_SMPLX_DIR", "")}
    return hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()[:16]


def builtin_corpus_dir(cache: Path | None = None) -> Path:
    """Where the built-in corpus lives (built or not) under ``cache`` (default :func:`default_cache_dir`)."""
    return Path(cache if cache is not None else default_cache_dir()).expanduser() / f"builtin-{corpus_key()}"


def ensure_builtin_corpus(cache: Path | None = None, progress: bool = True) -> Path:
    """The built-in corpus folder, built first (with progress bars) if the cache lacks it."""
    from ssomotion.data.corpus import MANIFEST, BuildConfig, build_corpus

    target = builtin_corpus_dir(cache)
    if (target / MANIFEST).is_file():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.parent / f".{target.name}.tmp-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    log.info("building the prediction benchmark's corpus (once, 20-40 s) into %s", target)
    try:
        result = build_corpus(BuildConfig(out=tmp, progress=progress, **BUILD))
        try:
            tmp.rename(target)
        except OSError:  # another process finished first: keep its build
            if not (target / MANIFEST).is_file():
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    log.info("corpus built in %.1f s: %s", result.seconds, target)
    return target
