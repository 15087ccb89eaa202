"""Triangle meshes: static obstacles read from STL/OBJ files through trimesh (or given inline, as plan files do)."""

from __future__ import annotations

import builtins
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, ClassVar

import numpy as np
import trimesh
from pydantic import Field

from slrs.geometry.fcl_objects import mesh_model
from slrs.geometry.shapes.base import (
    Shape,
    ShapeError,
    ShapeParams,
    register_shape,
    validate_params,
)

MAX_FACES = 50_000  # triangles per mesh: keeps fcl's BVH build and the plan file small
MAX_FILE_BYTES = 20_000_000
MAX_EXTENT = 10.0  # m: a larger mesh is almost certainly in the wrong units
SUFFIXES = (".stl", ".obj")


class MeshParams(ShapeParams):
    file: str | None = None  # STL or OBJ, relative to the file that names it
    scale: Annotated[float, Field(gt=0, le=1000.0)] = 1.0
    vertices: list[Annotated[list[float], Field(min_length=3, max_length=3)]] | None = None
    faces: list[Annotated[list[int], Field(min_length=3, max_length=3)]] | None = None


@register_shape
@dataclass(frozen=True, eq=False)
class Mesh(Shape):
    """A triangle mesh in the shape frame. Compared by identity (two loads of one file are two shapes)."""

    vertices: np.ndarray
    faces: np.ndarray
    source: str = field(default="", compare=False)

    type: ClassVar[str] = "mesh"
    Params: ClassVar[builtins.type[ShapeParams]] = MeshParams

    @classmethod
    def from_params(cls, params: dict[str, Any], where: str, field: str = "", base_dir: Path | None = None) -> Mesh:
        p = validate_params(MeshParams, params, where, field)
        at = f"{where}: field {field or 'mesh'}"
        if (p.file is None) == (p.vertices is None):
            raise ShapeError(f"{at}: a mesh needs either 'file' or 'vertices' and 'faces'")
        if p.file is not None:
            return load_mesh(Path(p.file) if base_dir is None else base_dir / p.file, at, p.scale)
        if p.faces is None:
            raise ShapeError(f"{at}: inline meshes need 'faces' besides 'vertices'")
        return mesh_from_arrays(np.array(p.vertices, float) * p.scale, np.array(p.faces), at)

    def params(self) -> dict[str, Any]:
        return {"vertices": self.vertices.tolist(), "faces": self.faces.tolist()}

    def fcl_geometry(self) -> Any:
        return mesh_model(self.vertices, self.faces)

    def local_box(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        lo, hi = self.vertices.min(axis=0), self.vertices.max(axis=0)
        return (lo + hi) / 2.0, np.eye(3), (hi - lo) / 2.0

    def mesh(self) -> trimesh.Trimesh:
        return trimesh.Trimesh(self.vertices, self.faces, process=False)

    @property
    def height(self) -> float:
        return float(np.ptp(self.vertices[:, 2]))

    def describe(self) -> str:
        return f"mesh {self.source or 'inline'} ({len(self.faces)} triangles)"


def mesh_from_arrays(vertices: np.ndarray, faces: np.ndarray, where: str, source: str = "") -> Mesh:
    """Check a mesh's size and indices; every problem is reported after `where` (file and field)."""
    if vertices.ndim != 2 or vertices.shape[1] != 3 or len(vertices) < 3:
        raise ShapeError(f"{where}: a mesh needs at least 3 vertices of 3 coordinates")
    if not np.all(np.isfinite(vertices)):
        raise ShapeError(f"{where}: the mesh has non-finite vertex coordinates")
    if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0:
        raise ShapeError(f"{where}: a mesh needs at least one triangle")
    if len(faces) > MAX_FACES:
        raise ShapeError(f"{where}: the mesh has {len(faces)} triangles, more than the {MAX_FACES} allowed "
                         "(simplify it)")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise ShapeError(f"{where}: a triangle refers to vertex {int(faces.max())}, but the mesh has "
                         f"{len(vertices)} vertices")
    extent = float(np.max(np.ptp(vertices, axis=0)))
    if extent > MAX_EXTENT:
        raise ShapeError(f"{where}: the mesh is {extent:.1f} m across, more than {MAX_EXTENT} m "
                         "(wrong units? set 'scale')")
    return Mesh(np.ascontiguousarray(vertices, float), np.ascontiguousarray(faces, np.int64), source)


def load_mesh(path: Path, where: str, scale: float = 1.0) -> Mesh:
    """Read an STL or OBJ file with trimesh, scaled; size limits as in `mesh_from_arrays`.

    `where` names the file and field that refer to the mesh ("scene.toml: field obstacles.0").
    """
    if path.suffix.lower() not in SUFFIXES:
        raise ShapeError(f"{where}: {str(path)!r} is not an STL or OBJ file")
    if not path.is_file():
        raise ShapeError(f"{where}: mesh file not found (value {str(path)!r})")
    if path.stat().st_size > MAX_FILE_BYTES:
        raise ShapeError(f"{where}: {str(path)!r} is larger than {MAX_FILE_BYTES // 1_000_000} MB")
    try:
        m = trimesh.load(str(path), force="mesh", process=False)
    except Exception as e:  # noqa: BLE001 -- trimesh raises many types for malformed files
        raise ShapeError(f"{where}: cannot read {str(path)!r} as a mesh ({type(e).__name__}: {e})") from None
    if not isinstance(m, trimesh.Trimesh) or len(m.faces) == 0:
        raise ShapeError(f"{where}: {str(path)!r} holds no triangles")
    return mesh_from_arrays(np.asarray(m.vertices, float) * scale, np.asarray(m.faces), where, path.name)
