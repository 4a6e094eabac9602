"""Opening a training corpus for a stage.

``synthetic`` or ``synthetic:N`` gives :class:`~ssomotion.train.synthetic.SyntheticCorpus`
(N clips, for smoke runs); any other value is a corpus folder read by
:mod:`ssomotion.data.dataset` (the stage picks motion-only clips for ``base`` and the
scene-paired x7 + motion-only x1 mix for ``control``; the dataset does the mixing).
"""

from __future__ import annotations

from pathlib import Path

from torch.utils.data import Dataset

from ssomotion.errors import InputFileError, ValueRangeError

SYNTHETIC = "synthetic"


def open_corpus(corpus: str | Path, stage: str, seed: int = 0, body=None) -> Dataset:
    """The dataset of ``corpus`` for ``stage`` (``base`` | ``control``)."""
    text = str(corpus)
    if text == SYNTHETIC or text.startswith(SYNTHETIC + ":"):
        from ssomotion.train.synthetic import SyntheticCorpus

        count = text.split(":", 1)[1] if ":" in text else "256"
        if not count.isdigit() or int(count) < 1:
            raise ValueRangeError(f"--corpus synthetic:N needs a positive number of clips, got {count!r}")
        n = int(count)
        return SyntheticCorpus(n, seed=seed, body=body, motion_only_every=1 if stage == "base" else 8)
    path = Path(corpus)
    if not path.is_dir():
        raise InputFileError(path, "no such corpus folder (build one with `ssomotion data ...`, or use --corpus synthetic:N)")
    from ssomotion.data.dataset import open_corpus as open_built_corpus

    return open_built_corpus(path, stage=stage)
