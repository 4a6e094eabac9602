"""Corpus shards on disk, shared by the base corpus (:mod:`ssomotion.data.corpus`) and the
scene-paired one (:mod:`ssomotion.data.pairing`): the shard writer and the build's
progress bars."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from ssomotion.io import file_sha256, save_npz


def progress_bar(iterable, progress: bool, **kw):
    """A tqdm bar over ``iterable`` (hidden unless ``progress``)."""
    from tqdm.auto import tqdm

    return tqdm(iterable, disable=not progress, dynamic_ncols=True, **kw)


class ShardWriter:
    """Accumulates window arrays and writes ``<dir>/<split>_NNN.npz`` shards of at most
    ``size`` windows (atomic writes); remembers each shard's SHA-256."""

    def __init__(self, folder: Path, split: str, size: int):
        self.folder, self.split, self.size = Path(folder), split, size
        self.parts: dict[str, list[np.ndarray]] = defaultdict(list)
        self.pending = 0
        self.files: list[str] = []
        self.hashes: dict[str, str] = {}
        self.count = 0

    def add(self, **arrays: np.ndarray) -> None:
        n = len(next(iter(arrays.values())))
        for k, v in arrays.items():
            self.parts[k].append(np.asarray(v))
        self.pending += n
        self.count += n
        while self.pending >= self.size:
            self._flush(self.size)

    def _flush(self, n: int) -> None:
        cat = {k: np.concatenate(v) for k, v in self.parts.items()}
        head = {k: v[:n] for k, v in cat.items()}
        rest = {k: v[n:] for k, v in cat.items()}
        name = f"{self.split}_{len(self.files):03d}.npz"
        path = save_npz(self.folder / name, compressed=False, **head)
        self.files.append(name)
        self.hashes[name] = file_sha256(path)
        self.parts = defaultdict(list, {k: [v] for k, v in rest.items()})
        self.pending = len(next(iter(rest.values()))) if rest else 0

    def close(self) -> None:
        if self.pending:
            self._flush(self.pending)
