"""The model's per-frame action labels (no torch: instructions are checked against them
before the model loads)."""

#: Per-frame action labels of the model ("" = unlabelled).
ACTIONS = ("walk", "sit", "stand_up", "lie")
