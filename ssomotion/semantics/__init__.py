"""Label vocabularies, text encoders and per-class embedding tables."""

from ssomotion.semantics.vocab import (
    GLOBAL,
    MPCAT40,
    NYU40,
    REPLICA,
    UNKNOWN,
    VOID,
    Vocabulary,
    get_vocabulary,
)

__all__ = ["GLOBAL", "MPCAT40", "NYU40", "REPLICA", "UNKNOWN", "VOID", "Vocabulary", "get_vocabulary"]
