"""Reading an SSO from either of its file formats: ours (``.npz``,
:meth:`~ssomotion.occupancy.sso.SceneOccupancy.save`) or the official ``compact_occ.npy``
(:mod:`ssomotion.occupancy.official`). Its own module so that neither format's module
imports the other."""

from __future__ import annotations

from pathlib import Path

from ssomotion.errors import InputFileError
from ssomotion.occupancy.official import read_compact_occ
from ssomotion.occupancy.sso import SceneOccupancy, load_npz
from ssomotion.semantics.vocab import Vocabulary, get_vocabulary


def load_occupancy(path: str | Path, vocabulary: str | Vocabulary = "mpcat40") -> SceneOccupancy:
    """Read an SSO: our ``.npz`` or an official ``compact_occ.npy`` (+ its info JSON beside it).

    ``vocabulary`` names the label set of official files (PROX/DIMOS: mpcat40, ScanNet /
    HUMANISE: nyu40, Replica: replica); our ``.npz`` files always hold global ids.
    """
    path = Path(path)
    if path.suffix == ".npz":
        return load_npz(path)
    if path.is_dir():
        path = path / "compact_occ.npy"
    if path.suffix == ".npy":
        vocab = vocabulary if isinstance(vocabulary, Vocabulary) else get_vocabulary(vocabulary)
        return read_compact_occ(path, vocab)
    raise InputFileError(path, "expected an SSO file: ssomotion .npz or official compact_occ.npy")
