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
from ssomotion.semantics.encoders import (
    ENCODER_NAMES,
    MiniLMEncoder,
    OpenCLIPEncoder,
    TextEncoder,
    get_encoder,
)
from ssomotion.semantics.table import (
    LabelTable,
    build_table,
    default_table,
    label_index_map,
    load_table,
    save_table,
)

__all__ = [
    "GLOBAL", "MPCAT40", "NYU40", "REPLICA", "UNKNOWN", "VOID", "Vocabulary", "get_vocabulary",
    "ENCODER_NAMES", "MiniLMEncoder", "OpenCLIPEncoder", "TextEncoder", "get_encoder",
    "LabelTable", "build_table", "default_table", "label_index_map", "load_table", "save_table",
]
