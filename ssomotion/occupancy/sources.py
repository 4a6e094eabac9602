"""Turn any scene-like path into an occupancy: SSO files directly, scene files voxelised."""

from __future__ import annotations

from pathlib import Path

from ssomotion.errors import InputFileError
from ssomotion.formats import SCENE_FORMATS
from ssomotion.occupancy.config import DEFAULT_VOXEL
from ssomotion.occupancy.files import load_occupancy
from ssomotion.occupancy.sso import SceneOccupancy
from ssomotion.occupancy.voxelizer import voxelize



def is_sso_path(path: Path) -> bool:
    """True for our ``.npz`` SSO files and official ``compact_occ.npy`` files / folders."""
    return path.suffix in (".npz", ".npy") or (path.is_dir() and (path / "compact_occ.npy").is_file())


def occupancy_from_path(path: str | Path, format: str = "auto", vocabulary: str = "mpcat40",
                        voxel: float = DEFAULT_VOXEL.voxel, progress: bool = False) -> SceneOccupancy:
    """SSO of ``path``: read if it is an SSO file, else load the scene and voxelise it.

    ``vocabulary`` is the label set of official ``compact_occ.npy`` files; ``format`` is
    one of :data:`SCENE_FORMATS`.
    """
    path = Path(path)
    if format not in SCENE_FORMATS:
        raise InputFileError(path, f"unknown format {format!r}; expected one of {', '.join(SCENE_FORMATS)}")
    if not path.exists():
        raise InputFileError(path, "no such file")
    if format == "sso" or (format == "auto" and is_sso_path(path)):
        return load_occupancy(path, vocabulary)
    from ssomotion.scene import load_scene

    return voxelize(load_scene(path, format=format), voxel=voxel, progress=progress)
