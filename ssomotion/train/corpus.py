"""Opening a training corpus for a stage.

``synthetic`` or ``synthetic:N`` gives :class:`~ssomotion.train.synthetic.SyntheticCorpus`
(N clips, for smoke runs); any other value is a corpus folder read by
:mod:`ssomotion.data.dataset` (the stage picks motion-only clips for ``base`` and the
scene-paired x7 + motion-only x1 mix for ``control``; the dataset does the mixing).
"""

from __future__ import annotations

from pathlib import Path

from torch.utils.data import Dataset

from ssomotion.errors import InputFileError, SSOMotionError

SYNTHETIC = "synthetic"


def open_corpus(corpus: str | Path, stage: str, seed: int = 0, body=None) -> Dataset:
    """The dataset of ``corpus`` for ``stage`` (``base`` | ``control``)."""
    text = str(corpus)
    if text == SYNTHETIC or text.startswith(SYNTHETIC + ":"):
        from ssomotion.train.synthetic import SyntheticCorpus

        n = int(text.split(":", 1)[1]) if ":" in text else 256
        return SyntheticCorpus(n, seed=seed, body=body, motion_only_every=1 if stage == "base" else 8)
    path = Path(corpus)
    if not path.is_dir():
        raise InputFileError(path, "no such corpus folder (build one with `ssomotion data ...`, or use --corpus synthetic:N)")
    try:
        from ssomotion.data import dataset as data
    except ModuleNotFoundError as e:
        raise SSOMotionError(f"{path}: this ssomotion has no corpus reader yet ({e.name} is missing)") from None
    opener = getattr(data, "open_corpus", None) or getattr(data, "open_dataset", None)
    if opener is None:
        raise SSOMotionError(f"{path}: ssomotion.data.dataset has no open_corpus(path, stage) function")
    return opener(path, stage=stage)
