"""Motions out of the project: AMASS-style SMPL-X ``.npz`` and BVH.

* :mod:`ssomotion.export.amass` -- ``poses (T, 165)``, ``trans (T, 3)``, ... as the AMASS
  SMPL-X G release writes them (Z up, metres), read by aitviewer, the SMPL-X Blender add-on
  and most training code; the exact inverse of :func:`ssomotion.data.readers.amass.read_amass`.
* :mod:`ssomotion.export.bvh` -- the 22-joint SMPL-X body skeleton, metres, Z up or Y up.

:func:`export_motion` picks the format by the output's suffix (:data:`SUFFIXES`). This
module imports nothing heavy; the writers load torch when called.
"""

from __future__ import annotations

from pathlib import Path

from ssomotion.errors import ValueRangeError

#: Output suffix -> format name.
SUFFIXES = {".npz": "amass", ".bvh": "bvh"}
#: ``--up`` choices: the world axis that points up in the written file (BVH only; AMASS is Z up).
UP_AXES = ("z", "y")


def export_format(path: str | Path, up: str = "z") -> str:
    """The format for output ``path`` (``"amass"`` or ``"bvh"``), checked against ``up``.
    Raises :class:`ValueRangeError` for an unknown suffix or ``--up y`` with an AMASS file."""
    path = Path(path)
    fmt = SUFFIXES.get(path.suffix.lower())
    if fmt is None:
        raise ValueRangeError(f"{path}: unknown output format {path.suffix or '(no suffix)'!r}; expected "
                              f"{' or '.join(SUFFIXES)} (AMASS-style SMPL-X .npz, or BVH)")  # fmt: skip
    if up not in UP_AXES:
        raise ValueRangeError(f"up axis must be one of {', '.join(UP_AXES)}, got {up!r}")
    if fmt == "amass" and up != "z":
        raise ValueRangeError(f"{path}: AMASS files are Z up; --up {up} applies to BVH output only")
    return fmt


def export_motion(motion, path: str | Path, body_model=None, up: str = "z") -> Path:
    """Write ``motion`` (a :class:`~ssomotion.body.motion.Motion`) to ``path`` (atomically),
    in the format its suffix names. ``body_model``: the :class:`~ssomotion.body.model.BodyModel`
    whose rest skeleton the BVH offsets and the AMASS ``gender`` / ``betas`` come from
    (None: the default model)."""
    fmt = export_format(path, up)
    if body_model is None:
        from ssomotion.body.model import default_body_model

        body_model = default_body_model()
    if fmt == "amass":
        from ssomotion.export.amass import write_amass

        return write_amass(motion, path, body_model)
    from ssomotion.export.bvh import write_bvh

    return write_bvh(motion, path, body_model, up=up)
