"""The model's per-frame action labels (no torch: instructions are checked against them
before the model loads)."""

from ssomotion.conventions import ACTIONS  # noqa: F401 - the per-frame action labels ("" = unlabelled)
