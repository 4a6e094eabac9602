"""Named label vocabularies and the global vocabulary they merge into.

The official SSOMotion code merges NYU40 (ScanNet, ids 0-40), mpcat40 (PROX-E/PSI, DIMOS,
ids 0-41) and Replica (ids 0-101) *by name* into one global table of 136 classes (ids
0-135, void = 0). ssomotion keeps those 136 ids unchanged and appends one more class,
``unknown`` (id 136): a surface whose class nobody told us. It is non-zero on purpose, so
an unlabelled mesh still occupies space in the SSO (void voxels are dropped).
"""

from __future__ import annotations

import hashlib
import logging
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ssomotion.errors import ValueRangeError
from ssomotion.semantics import _class_lists

log = logging.getLogger(__name__)

VOID = "void"
UNKNOWN = "unknown"


@dataclass(frozen=True)
class Vocabulary:
    """An ordered list of class names; the index of a name is its label id.

    Attributes:
        name: short identifier (``nyu40``, ``mpcat40``, ``replica``, ``global``).
        names: class names, index = id; ``names[0]`` is ``void``.
    """

    name: str
    names: tuple[str, ...]
    _reported: set = field(default_factory=set, compare=False, repr=False)

    def __len__(self) -> int:
        return len(self.names)

    @cached_property
    def index(self) -> dict[str, int]:
        return {n: i for i, n in enumerate(self.names)}

    @property
    def unknown_id(self) -> int:
        """Id of ``unknown`` if the vocabulary has it, else of ``void``."""
        return self.index.get(UNKNOWN, 0)

    def id_of(self, name: str) -> int:
        """Id of ``name`` (case/space/hyphen-insensitive); unknown names give ``unknown_id``.

        Each unknown name is reported once (a warning), not once per vertex.
        """
        key = normalise_name(name)
        i = self._normalised.get(key)
        if i is not None:
            return i
        if key not in self._reported:
            self._reported.add(key)
            log.warning("label %r is not in the %s vocabulary; using %r", name, self.name, self.names[self.unknown_id])
        return self.unknown_id

    @cached_property
    def _normalised(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for i, n in enumerate(self.names):
            out.setdefault(normalise_name(n), i)
        return out

    @cached_property
    def hash(self) -> str:
        """Short stable hash of the ordered names (identifies embedding tables / checkpoints)."""
        return hashlib.sha256("\n".join(self.names).encode()).hexdigest()[:16]

    def check_ids(self, ids: np.ndarray, what: str) -> None:
        """Raise :class:`ValueRangeError` naming ``what`` if any id is outside ``[0, len)``."""
        ids = np.asarray(ids)
        if ids.size and (ids.min() < 0 or ids.max() >= len(self)):
            raise ValueRangeError(
                f"{what}: label ids must lie in [0, {len(self) - 1}] for the {self.name} vocabulary, "
                f"got range [{int(ids.min())}, {int(ids.max())}]"
            )


def normalise_name(name: str) -> str:
    return name.strip().lower().replace("-", "_").replace(" ", "_")


NYU40 = Vocabulary("nyu40", _class_lists.NYU40)
MPCAT40 = Vocabulary("mpcat40", _class_lists.MPCAT40)
REPLICA = Vocabulary("replica", _class_lists.REPLICA)


def _merge(*vocabs: Vocabulary) -> tuple[str, ...]:
    names: list[str] = []
    for v in vocabs:
        for n in v.names:
            if n not in names:
                names.append(n)
    return tuple(names)


#: The global vocabulary: the official 136 classes (NYU40, then new mpcat40 names, then new
#: Replica names; merged by exact name) plus ``unknown`` at id 136.
GLOBAL = Vocabulary("global", _merge(NYU40, MPCAT40, REPLICA) + (UNKNOWN,))

_BY_NAME = {v.name: v for v in (NYU40, MPCAT40, REPLICA, GLOBAL)}
# dataset aliases used by loaders
_BY_NAME.update({"scannet": NYU40, "matterport3d": MPCAT40, "prox": MPCAT40, "prox-e": MPCAT40})


def get_vocabulary(name: str) -> Vocabulary:
    try:
        return _BY_NAME[name.lower()]
    except KeyError:
        raise ValueRangeError(f"unknown vocabulary {name!r}; expected one of {sorted(_BY_NAME)}") from None


def to_global(vocab: Vocabulary) -> np.ndarray:
    """Lookup table ``(len(vocab),) int32`` mapping ``vocab`` ids to global ids (by exact name).

    Names the global table lacks map to ``unknown``; ``void`` stays 0.
    """
    lut = np.empty(len(vocab), dtype=np.int32)
    for i, n in enumerate(vocab.names):
        lut[i] = GLOBAL.index.get(n, GLOBAL.unknown_id)
    lut[0] = 0
    return lut
