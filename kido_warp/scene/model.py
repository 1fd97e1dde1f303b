"""Host-side scene: triangles with reflectances, luminaires with pose and photometry, measuring surfaces.

Everything is in world space, SI units, glTF's frame (Y up, metres, right-handed). Pure NumPy: nothing
here knows about Warp or about files (loaders and the builder produce these objects).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kido_warp.photometry.model import Photometry

if TYPE_CHECKING:
    from kido_warp.scene.materials import Cutouts

LuminaireKind = Literal["photometric", "point", "spot", "directional"]
SurfaceShape = Literal["rect", "cyl"]
SurfaceType = Literal["workspace", "wall", "ceiling", "activity", "surrounding", "background"]

DEFAULT_CCT_K = 4000.0
"""CCT used when neither the scene nor the photometric file gives one [K] (docs/conventions.md)."""
DEFAULT_REFLECTANCE = 0.5
"""Reflectance of a mesh without material (deliberately not glTF's white, docs/conventions.md)."""


@dataclass(eq=False)
class Luminaire:
    """One light source in the scene.

    Attributes:
        name: glTF node name (unique within a scene).
        position: World position [m], shape [3].
        rotation: World orientation as a unit quaternion (x, y, z, w), glTF order; maps the luminaire
            frame (γ = 0 along local −Z) to world space.
        kind: "photometric" (``photometry`` gives the distribution), or a plain KHR_lights_punctual
            "point" (isotropic), "spot" (cone with KHR's smooth falloff) or "directional" light.
        photometry: Absolute candela distribution for kind "photometric", else None.
        intensity: For point and spot: intensity [cd]; for directional: illuminance on a surface facing
            it [lx]; for photometric: 1.0 (the table is absolute).
        inner_cone_rad: Spot inner cone angle [rad] (KHR default 0).
        outer_cone_rad: Spot outer cone angle [rad] (KHR default π/4).
        cct_K: Correlated colour temperature [K] used for the radiometric conversion.
        dimming: Dimming level in [0, 1], multiplies the intensity.
        maintenance_factor: Maintenance factor in (0, 1], multiplies the intensity (results are
            maintained illuminance).
        ies_path: The photometric file as the scene names it (relative to the scene file), for export.
        extras: The node's other ``extras``, kept for export.
    """

    name: str
    position: NDArray[np.float64]
    rotation: NDArray[np.float64]
    kind: LuminaireKind = "photometric"
    photometry: Photometry | None = None
    intensity: float = 1.0
    inner_cone_rad: float = 0.0
    outer_cone_rad: float = np.pi / 4
    cct_K: float = DEFAULT_CCT_K
    dimming: float = 1.0
    maintenance_factor: float = 1.0
    ies_path: str | None = None
    extras: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.position = np.asarray(self.position, dtype=np.float64).reshape(3)
        q = np.asarray(self.rotation, dtype=np.float64).reshape(4)
        self.rotation = q / np.linalg.norm(q)

    @property
    def scale(self) -> float:
        """Factor applied to the tabulated intensity: dimming × maintenance factor (× intensity)."""
        return float(self.intensity * self.dimming * self.maintenance_factor)

    @property
    def axis(self) -> NDArray[np.float64]:
        """World direction of γ = 0 (the node's local −Z), unit vector."""
        return -quat_to_matrix(self.rotation)[:, 2]


@dataclass(eq=False)
class MeasuringSurface:
    """A virtual measuring surface: a grid of points with normals (neither occludes nor reflects).

    Point (i, j) is row ``i * nv + j`` of ``points`` and ``normals`` (the row order of the CSV output). A surface
    that covers only part of its grid (a surrounding band around a task area) lists the grid cells it has in
    ``cells``; its rows are then those cells, in that order.

    Attributes:
        name: Node (or mesh) name, e.g. "kido_rect_workspace_desk1".
        shape: "rect" or "cyl" ("rectangle"/"cylinder" in names are normalised).
        type: "workspace", "wall", "ceiling", "activity", or a task area's "surrounding" or "background" band
            (EN 12464-1 §5.3; docs/surroundings.md).
        id: The ``<id>`` part of the name.
        resolution: (nu, nv) points along the first and second grid direction.
        points: World positions [m], shape [nu * nv, 3].
        normals: World unit normals, shape [nu * nv, 3].
        task: EN 12464-1 reference number of its requirement, None if none applies.
        frame: Defining geometry in world space: rect {"p00", "p10", "p01"}; cyl {"top", "bottom",
            "radius", "axis_x", "axis_z"} (top/bottom ring centres, local +X/+Z in world), arrays [m].
        extras: The node's other ``extras``, kept for export.
        cells: Flat grid index ``i * nv + j`` of each point, shape [point_count], ascending; None when the
            surface has every cell of its grid.
    """

    name: str
    shape: SurfaceShape
    type: SurfaceType
    id: str
    resolution: tuple[int, int]
    points: NDArray[np.float64]
    normals: NDArray[np.float64]
    task: str | None = None
    frame: dict[str, Any] = field(default_factory=dict)
    extras: dict[str, Any] = field(default_factory=dict)
    cells: NDArray[np.int64] | None = None

    @property
    def point_count(self) -> int:
        """Number of measuring points: nu × nv, or the number of ``cells``."""
        return int(self.resolution[0] * self.resolution[1]) if self.cells is None else int(len(self.cells))

    @property
    def grid_ij(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Grid indices (i, j) of every point, each shape [point_count]."""
        flat = np.arange(self.resolution[0] * self.resolution[1]) if self.cells is None else self.cells
        return np.divmod(np.asarray(flat, dtype=np.int64), self.resolution[1])

    def on_grid(self, values: ArrayLike) -> np.ma.MaskedArray:
        """Per-point ``values`` (shape [point_count, ...]) laid out on the grid, shape [nu, nv, ...]; cells the
        surface does not have are masked."""
        v = np.asarray(values)
        nu, nv = self.resolution
        # Zeros under the mask, not masked_all's uninitialised memory: a NaN there would make a norm warn.
        grid = np.ma.masked_array(np.zeros((nu * nv, *v.shape[1:]), dtype=v.dtype), mask=True)
        grid[np.arange(nu * nv) if self.cells is None else self.cells] = v
        return grid.reshape(nu, nv, *v.shape[1:])


@dataclass(eq=False)
class Observer:
    """A UGR observer: an eye and its line of sight (glTF camera convention: looking along local −Z, +Y up).

    Attributes:
        name: Node name (``kido_obs_<id>``), or ``kido_obs_auto_<k>`` for a standard position.
        position: Eye position [m], shape [3].
        direction: Unit line of sight, shape [3].
        up: Unit up vector of the view, orthogonal to ``direction``, shape [3].
        task: EN 12464-1 task whose UGR_L applies, None: the scene's.
    """

    name: str
    position: NDArray[np.float64]
    direction: NDArray[np.float64]
    up: NDArray[np.float64]
    task: str | None = None

    def __post_init__(self) -> None:
        self.position = np.asarray(self.position, dtype=np.float64).reshape(3)
        d = np.asarray(self.direction, dtype=np.float64).reshape(3)
        self.direction = d / np.linalg.norm(d)
        u = np.asarray(self.up, dtype=np.float64).reshape(3)
        u = u - (u @ self.direction) * self.direction
        self.up = u / np.linalg.norm(u)


@dataclass(eq=False)
class Scene:
    """A complete lighting scene in world space.

    Attributes:
        vertices: Triangle vertex positions [m], shape [vertex_count, 3] (measuring surfaces excluded).
        triangles: Vertex indices per triangle, shape [triangle_count, 3], int32.
        reflectance: Lambertian reflectance per triangle at 611, 549 and 464 nm, shape [triangle_count, 3],
            each in [0, 1].
        luminaires: Light sources.
        surfaces: Measuring surfaces.
        observers: UGR observers named in the scene (``kido_obs_<id>``); none: the standard positions apply.
        task: Scene-level EN 12464-1 task reference (root ``extras.task``), None if none.
        source: File the scene was read from, None for scenes built in memory.
        extras: Root ``extras`` and other scene-level metadata.
        triangle_node: Name of the node each triangle came from, shape [triangle_count] (for messages,
            export and viewers); may be empty for scenes made in code.
        cutouts: The triangles with alpha cut-outs (glTF alphaMode MASK/BLEND) and their masks, None if none.
    """

    vertices: NDArray[np.float64]
    triangles: NDArray[np.int32]
    reflectance: NDArray[np.float64]
    luminaires: list[Luminaire] = field(default_factory=list)
    surfaces: list[MeasuringSurface] = field(default_factory=list)
    observers: list[Observer] = field(default_factory=list)
    task: str | None = None
    source: str | None = None
    extras: dict[str, Any] = field(default_factory=dict)
    triangle_node: list[str] = field(default_factory=list)
    cutouts: Cutouts | None = None

    def __post_init__(self) -> None:
        self.vertices = np.asarray(self.vertices, dtype=np.float64).reshape(-1, 3)
        self.triangles = np.asarray(self.triangles, dtype=np.int32).reshape(-1, 3)
        self.reflectance = np.asarray(self.reflectance, dtype=np.float64).reshape(-1, 3)

    @property
    def point_count(self) -> int:
        """Total number of measuring points over all surfaces."""
        return sum(s.point_count for s in self.surfaces)

    def surface_offsets(self) -> NDArray[np.int64]:
        """Start row of each surface in the flat point array, plus the total, shape [surface_count + 1]."""
        return np.concatenate([[0], np.cumsum([s.point_count for s in self.surfaces])]).astype(np.int64)

    def points(self) -> NDArray[np.float64]:
        """All measuring points of all surfaces in one array [m], shape [point_count, 3]."""
        return _concat([s.points for s in self.surfaces])

    def normals(self) -> NDArray[np.float64]:
        """All measuring-point normals in one array, shape [point_count, 3]."""
        return _concat([s.normals for s in self.surfaces])

    def bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Axis-aligned bounding box (min, max) of the geometry [m] (the room, by docs/conventions.md)."""
        if len(self.vertices) == 0:
            raise ValueError("the scene has no geometry")
        return self.vertices.min(axis=0), self.vertices.max(axis=0)

    def surface(self, name: str) -> MeasuringSurface:
        """The measuring surface called ``name`` (case-insensitive)."""
        for s in self.surfaces:
            if s.name.lower() == name.lower():
                return s
        raise KeyError(name)


def metres(p: NDArray[np.float64]) -> str:
    """A position for messages: "(x, y, z) m" to the centimetre."""
    return "(" + ", ".join(f"{v:.2f}" for v in np.asarray(p, dtype=np.float64)) + ") m"


def _concat(arrays: list[NDArray[np.float64]]) -> NDArray[np.float64]:
    return np.concatenate(arrays, axis=0) if arrays else np.zeros((0, 3))


def quat_to_matrix(q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotation matrix (3×3, columns = local axes in world) of a unit quaternion (x, y, z, w)."""
    x, y, z, w = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def matrix_to_quat(r: NDArray[np.float64]) -> NDArray[np.float64]:
    """Unit quaternion (x, y, z, w), w ≥ 0, of a rotation matrix (3×3, columns = local axes in world).

    The dominant eigenvector of Bar-Itzhack's symmetric K (J. Guid. Control Dyn. 23(6), 2000): robust for
    every rotation angle and for slightly non-orthonormal input.
    """
    (xx, xy, xz), (yx, yy, yz), (zx, zy, zz) = np.asarray(r, dtype=np.float64)
    k = np.array([
        [xx - yy - zz, yx + xy, zx + xz, zy - yz],
        [yx + xy, yy - xx - zz, zy + yz, xz - zx],
        [zx + xz, zy + yz, zz - xx - yy, yx - xy],
        [zy - yz, xz - zx, yx - xy, xx + yy + zz],
    ]) / 3.0  # fmt: skip
    eigenvalues, eigenvectors = np.linalg.eigh(k)
    q = eigenvectors[:, np.argmax(eigenvalues)]
    return q if q[3] >= 0 else -q


def tilt_from_nadir_deg(rotation: NDArray[np.float64]) -> float:
    """Angle between a luminaire's γ = 0 axis (local −Z) and the world nadir (−Y) [deg]: the LM-63 TILT angle."""
    axis = -quat_to_matrix(rotation)[:, 2]
    return float(np.degrees(np.arccos(np.clip(-axis[1], -1.0, 1.0))))
