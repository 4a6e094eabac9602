"""Per-class label embedding tables, and the per-pixel index maps that read them.

A :class:`LabelTable` holds one embedding row per class of a vocabulary (row ``i`` = label
id ``i``). The model reduces the whole table once (``reduced = Linear(C_h -> 16)(table)``)
and then gathers ``reduced[index_map]`` per pixel, so the reduction runs once per class,
not once per pixel; :func:`label_index_map` produces that index map.

Row 0 (``void``) is all zeros: void pixels/voxels are dropped before they reach the model,
so the row is never used for learning, and a zero row is the neutral element (it adds
nothing to any sum or product and carries no class information). Every other row has
unit L2 norm.

On disk a table is a pair ``PATH.npy`` (the ``(N, D)`` float32 array) + ``PATH.json``
(metadata: encoder, vocabulary, its hash, the names, and a checksum of the array), each
written atomically. The shipped default is ``assets/label_tables/global_minilm``.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ssomotion.errors import InputFileError, ValueRangeError
from ssomotion.io import save_json, save_npy
from ssomotion.paths import asset_path
from ssomotion.semantics.encoders import TextEncoder, prepare_name
from ssomotion.semantics.vocab import GLOBAL, VOID, Vocabulary

#: The shipped global-vocabulary MiniLM table (without suffix), found by
#: :func:`ssomotion.paths.asset_path` ($SSOMOTION_ASSETS, the package data, the checkout).
DEFAULT_TABLE = asset_path("label_tables/global_minilm")

_FORMAT = "ssomotion.label_table/1"


@dataclass(frozen=True, eq=False)
class LabelTable:
    """One embedding row per class of a vocabulary.

    Attributes:
        encoder: encoder key (``minilm``, ``clip``; see :func:`~ssomotion.semantics.encoders.get_encoder`).
        dim: embedding width ``D`` (``C_h``).
        vocabulary: vocabulary name (``global``, ``nyu40``, ...).
        vocabulary_hash: :attr:`Vocabulary.hash` of the ordered names.
        names: class names, index = label id.
        embeddings: ``(N, D)`` float32, read-only; row of ``void`` zero, others unit norm.
        encoder_info: JSON-ready description of the encoder's model (versions, weights).
    """

    encoder: str
    dim: int
    vocabulary: str
    vocabulary_hash: str
    names: tuple[str, ...]
    embeddings: np.ndarray
    encoder_info: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        emb = np.array(self.embeddings, dtype=np.float32, order="C", copy=True)
        emb.setflags(write=False)
        object.__setattr__(self, "embeddings", emb)
        object.__setattr__(self, "names", tuple(self.names))
        if emb.shape != (len(self.names), self.dim):
            raise ValueRangeError(f"label table: embeddings have shape {emb.shape}, expected {(len(self.names), self.dim)}")

    def __len__(self) -> int:
        return len(self.names)

    def check_vocabulary(self, vocab: Vocabulary, where: str | Path = "label table") -> None:
        """Raise :class:`InputFileError` (one line, naming ``where``) unless built for ``vocab``."""
        if self.vocabulary_hash != vocab.hash:
            raise InputFileError(
                where,
                f"label table was built for vocabulary {self.vocabulary!r} (hash {self.vocabulary_hash}), "
                f"expected {vocab.name!r} (hash {vocab.hash}); rebuild it with `ssomotion semantics table --vocab {vocab.name}`",
            )


def build_table(vocab: Vocabulary, encoder: TextEncoder) -> LabelTable:
    """Embed every class of ``vocab`` with ``encoder``; the ``void`` row is set to zero.

    Returns:
        a :class:`LabelTable` with ``embeddings`` ``(len(vocab), encoder.dim)`` float32.
    """
    emb = encoder.encode(vocab.names)
    emb[[i for i, n in enumerate(vocab.names) if n == VOID]] = 0.0
    return LabelTable(
        encoder=encoder.name,
        dim=encoder.dim,
        vocabulary=vocab.name,
        vocabulary_hash=vocab.hash,
        names=vocab.names,
        embeddings=emb,
        encoder_info=encoder.info(),
    )


def table_paths(path: str | Path) -> tuple[Path, Path]:
    """``(PATH.npy, PATH.json)`` for a table path given with or without either suffix."""
    path = Path(path)
    if path.suffix in (".npy", ".json"):
        path = path.with_suffix("")
    return path.with_name(path.name + ".npy"), path.with_name(path.name + ".json")


def _checksum(emb: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(emb, dtype=np.float32).tobytes()).hexdigest()


def save_table(table: LabelTable, path: str | Path) -> tuple[Path, Path]:
    """Write ``table`` as ``PATH.npy`` + ``PATH.json`` (each atomically); return both paths."""
    npy, meta = table_paths(path)
    save_npy(npy, table.embeddings)
    save_json(
        meta,
        {
            "format": _FORMAT,
            "encoder": table.encoder,
            "dim": table.dim,
            "vocabulary": table.vocabulary,
            "vocabulary_hash": table.vocabulary_hash,
            "num_classes": len(table),
            "text": "bare class name, '_' and '-' replaced by spaces, no prompt template",
            "void_row": "zero",
            "dtype": "float32",
            "embeddings_sha256": _checksum(table.embeddings),
            "encoder_info": dict(table.encoder_info),
            "names": list(table.names),
            "encoded_texts": [prepare_name(n) for n in table.names],
        },
    )
    return npy, meta


def load_table(path: str | Path, vocab: Vocabulary | None = None) -> LabelTable:
    """Read a table written by :func:`save_table` and check it is intact.

    Args:
        path: table path, with or without ``.npy``/``.json``.
        vocab: if given, the table must have been built for it (same :attr:`Vocabulary.hash`).

    Raises:
        InputFileError: a file is missing/unreadable, the pair is inconsistent, or the
            vocabulary hash differs from ``vocab``'s.
    """
    npy, meta_path = table_paths(path)
    for p in (npy, meta_path):
        if not p.is_file():
            raise InputFileError(p, "label table file is missing (tables are written by `ssomotion semantics table`)")
    try:
        meta = json.loads(meta_path.read_text())
        emb = np.load(npy, allow_pickle=False)
        names = tuple(meta["names"])
        table = LabelTable(
            encoder=meta["encoder"],
            dim=int(meta["dim"]),
            vocabulary=meta["vocabulary"],
            vocabulary_hash=meta["vocabulary_hash"],
            names=names,
            embeddings=emb,
            encoder_info=meta.get("encoder_info", {}),
        )
    except InputFileError:
        raise
    except (OSError, EOFError, ValueError, KeyError, TypeError, AttributeError) as e:
        raise InputFileError(npy.with_suffix(""), f"not a valid label table ({type(e).__name__}: {e})") from None
    if meta.get("format") != _FORMAT:
        raise InputFileError(meta_path, f"unknown label table format {meta.get('format')!r}, expected {_FORMAT!r}")
    if emb.dtype != np.float32 or _checksum(emb) != meta.get("embeddings_sha256"):
        raise InputFileError(npy, f"embeddings do not match the checksum in {meta_path.name} (stale or mixed-up pair)")
    if Vocabulary(table.vocabulary, names).hash != table.vocabulary_hash:
        raise InputFileError(meta_path, "class names do not match the recorded vocabulary hash")
    if vocab is not None:
        table.check_vocabulary(vocab, npy.with_suffix(""))
    return table


@lru_cache(maxsize=1)
def default_table() -> LabelTable:
    """The shipped global-vocabulary MiniLM table ``(137, 384)`` (cached; read-only)."""
    return load_table(DEFAULT_TABLE, GLOBAL)


def label_index_map(label_map: np.ndarray, vocab: Vocabulary = GLOBAL) -> np.ndarray:
    """Row indices into a ``vocab`` label table for every pixel.

    Args:
        label_map: ``(H, W)`` integer label ids of ``vocab`` (any shape is accepted).

    Returns:
        ``(H, W)`` int64, the same ids, after checking they lie in ``[0, len(vocab))``.

    Raises:
        ValueRangeError: non-integer dtype or an id outside the vocabulary.
    """
    label_map = np.asarray(label_map)
    if not np.issubdtype(label_map.dtype, np.integer):
        raise ValueRangeError(f"label map: expected integer label ids, got dtype {label_map.dtype}")
    vocab.check_ids(label_map, "label map")
    return label_map.astype(np.int64, copy=False)
