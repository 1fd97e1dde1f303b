"""A luminaire catalogue: the products the optimiser may choose from, and the scene with N of one of them.

A catalogue is a folder of photometric files (every ``*.ies`` and ``*.ldt`` directly in it, by name), or a TOML
file that lists them (docs/optimize.md)::

    [[product]]
    file = "comet.ies"     # relative to the TOML file
    name = "Comet"         # optional; default: the file's stem
    watts = 314            # optional: rated input power [W], overrides the file's
    price = 120.0          # optional: price per luminaire (any currency)

Wattage comes from the files (IES input watts, the EULUMDAT lamp set's watts: ``evaluation.energy``) unless the
TOML gives it. :func:`with_product` replaces a scene's luminaires by N of one product on a regular grid at the
scene's mounting height, aimed as its first luminaire; :func:`lumen_method_counts` is the count range the
search starts from (the lumen method, N = Ē·A / (Φ·MF·UF)).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, replace
from os import PathLike
from pathlib import Path

import numpy as np

from kido_warp.errors import KidoError
from kido_warp.evaluation.energy import floor_area_m2, luminaire_watts
from kido_warp.evaluation.evaluation import surface_requirements
from kido_warp.evaluation.requirements import Requirement
from kido_warp.optimize.params import LayoutSpace, Limits
from kido_warp.photometry.ies import with_tilt
from kido_warp.photometry.io import load_photometry, luminaire_cct_K
from kido_warp.photometry.model import Photometry
from kido_warp.scene.kinds import kind_of
from kido_warp.scene.model import DEFAULT_CCT_K, Luminaire, Scene, tilt_from_nadir_deg
from kido_warp.tomlfile import read_toml

SUFFIXES = (".ies", ".ldt")
"""Photometric files a catalogue folder contributes (case-insensitive)."""
TOML_KEYS = ("file", "name", "watts", "price")
"""What a ``[[product]]`` entry may give."""
UF_HIGH = 1.0
"""Utilisation factor of the smallest count: every lumen on the task area, so no count below it can comply (the
lumen method's conservative end)."""
UF_LOW = 0.25
"""Utilisation factor of the default largest count (a quarter of the flux on the task area: a deep, dark or
patchy room)."""
MAX_COUNT = 100
"""Largest count the default range goes to (each count tried costs an inner optimisation)."""


@dataclass(frozen=True)
class Product:
    """One catalogue entry.

    Attributes:
        name: Its name (unique in the catalogue).
        file: The photometric file.
        photometry: Its distribution.
        watts: Rated input power per luminaire at full output [W]; None when neither file nor TOML states it.
        price: Price per luminaire (the TOML's currency); None when not given.
    """

    name: str
    file: Path
    photometry: Photometry
    watts: float | None
    price: float | None = None

    @property
    def flux_lm(self) -> float:
        """Luminous flux of one luminaire at full output [lm] (the table's integral)."""
        return float(self.photometry.flux_lm)


def load_catalogue(path: str | PathLike[str]) -> list[Product]:
    """The products of a catalogue folder or TOML file (module docstring), in order; a photometric file on its own
    is a catalogue of one.

    Raises:
        KidoError: No such file or folder, no photometric file in it, a malformed TOML entry, a repeated name,
            or a photometric file that cannot be read (``ParseError``).
    """
    path = Path(path)
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.is_file() and p.suffix.lower() in SUFFIXES)
        products = [_product(f, None, None, None) for f in files]
    elif path.is_file() and path.suffix.lower() in SUFFIXES:
        products = [_product(path, None, None, None)]
    elif path.is_file():
        products = [_product(*entry) for entry in _toml_entries(path)]
    else:
        raise KidoError(f"catalogue {path}: no such file or folder")
    if not products:
        raise KidoError(f"catalogue {path}: no photometric file (a folder of .ies/.ldt files or a TOML file with "
                        "[[product]] entries)")
    names = [p.name for p in products]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise KidoError(f"catalogue {path}: the name {repeated[0]!r} is given twice (names must be unique)")
    return products


def _toml_entries(path: Path) -> list[tuple[Path, str | None, float | None, float | None]]:
    """(file, name, watts, price) of every ``[[product]]`` entry of a TOML catalogue."""
    document, _ = read_toml(path, "catalogue")
    unknown = sorted(set(document) - {"product"})
    entries = document.get("product", [])
    if unknown or not isinstance(entries, list):
        raise KidoError(f"catalogue {path}: expected only [[product]] entries, found {', '.join(unknown) or 'product'}")
    out = []
    for k, entry in enumerate(entries, start=1):
        where = f"catalogue {path}: product {k}"
        extra = sorted(set(entry) - set(TOML_KEYS))
        if extra:
            raise KidoError(f"{where}: unknown key {extra[0]!r} (allowed: {', '.join(TOML_KEYS)})")
        if not isinstance(entry.get("file"), str) or not entry["file"]:
            raise KidoError(f"{where}: needs file = \"<photometric file>\"")
        name = entry.get("name")
        if name is not None and (not isinstance(name, str) or not name.strip()):
            raise KidoError(f"{where}: name must be a non-empty string")
        numbers = [_positive(entry.get(key), f"{where}: {key}") for key in ("watts", "price")]
        out.append((path.parent / entry["file"], name, *numbers))
    return out


def _positive(value: object, what: str) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not (math.isfinite(value) and value > 0):
        raise KidoError(f"{what} must be a number > 0, got {value!r}")
    return float(value)


def _product(file: Path, name: str | None, watts: float | None, price: float | None) -> Product:
    photometry = load_photometry(file)
    if not photometry.flux_lm > 0:
        raise KidoError(f"{file}: the distribution emits no light")
    probe = Luminaire("probe", np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), photometry=photometry)
    return Product(name or file.stem, file, photometry, watts if watts is not None else luminaire_watts(probe), price)


def template(scene: Scene) -> Luminaire:
    """The luminaire whose mounting height, orientation and maintenance factor a product's luminaires take: the
    scene's first positioned one.

    Raises:
        KidoError: The scene has no positioned luminaire.
    """
    for lum in scene.luminaires:
        if kind_of(lum).positioned:
            return lum
    raise KidoError(f"{scene.source or 'the scene'}: no luminaire to take the mounting height and orientation from")


def with_product(scene: Scene, product: Product, count: int, limits: Limits = Limits()) -> Scene:
    """``scene`` with its positioned luminaires replaced by ``count`` of ``product`` at full output, on a regular
    grid (``LayoutSpace.grid_layout``) at the first luminaire's height, with its orientation and maintenance
    factor (directional lights stay).

    Raises:
        KidoError: ``count`` < 1, no luminaire to copy the pose from, or no grid holds ``count`` of them apart.
    """
    fresh = with_copies(scene, product, count)
    return LayoutSpace(fresh, ("position",), limits).grid_layout().applied_to(fresh)


def with_copies(scene: Scene, product: Product, count: int) -> Scene:
    """``scene`` with its positioned luminaires replaced by ``count`` of ``product`` at full output, all at the
    first luminaire's pose (to be placed: :func:`with_product`, ``grids.grid_scene``), with its maintenance
    factor; directional lights stay.

    Raises:
        KidoError: ``count`` < 1, or no luminaire to copy the pose from.
    """
    if count < 1:
        raise KidoError(f"the luminaire count must be at least 1, got {count}")
    lum = template(scene)
    photometry = product.photometry
    if photometry.tilt is not None and "tilt_applied_deg" not in photometry.metadata:
        photometry = with_tilt(photometry, tilt_from_nadir_deg(lum.rotation))
    slug = re.sub(r"[^\w-]", "_", product.name).removeprefix("kido_")
    new = [Luminaire(f"{slug}_{k + 1}", lum.position.copy(), lum.rotation.copy(), photometry=photometry,
                     ies_path=product.file.name, cct_K=luminaire_cct_K(None, photometry, default_K=DEFAULT_CCT_K),
                     maintenance_factor=lum.maintenance_factor) for k in range(count)]
    kept = [x for x in scene.luminaires if not kind_of(x).positioned]
    return replace(scene, luminaires=new + kept)


def lumen_method_counts(scene: Scene, product: Product, task: str | None = None,
                        requirements: Mapping[str, Requirement] | None = None) -> tuple[int, int]:
    """(smallest, largest) count of the default search range: N = Ē·A / (Φ·MF·UF) rounded up, with Ē the largest
    Ē_m,r of the task areas [lx], A the floor area [m²] (the room's plan area without a floor), Φ the product's
    flux [lm], MF the scene's maintenance factor, UF ``UF_HIGH`` (smallest) and ``UF_LOW`` (largest, at most
    ``MAX_COUNT``, at least the smallest + 2).

    Raises:
        KidoError: No task area with an Ē_m,r.
    """
    targets = [r.E_m_r for s, r in zip(scene.surfaces, surface_requirements(scene, requirements, task=task),
                                       strict=True) if r is not None and s.type == "workspace" and r.E_m_r]
    if not targets:
        raise KidoError(f"{scene.source or 'the scene'}: no task area with a required average (Ē_m,r) to size the "
                        "luminaire count for")
    area = floor_area_m2(scene)
    if area is None:
        lo, hi = scene.bounds()
        area = float((hi[0] - lo[0]) * (hi[2] - lo[2]))
    lumens = max(targets) * area / (product.flux_lm * template(scene).maintenance_factor)
    smallest = max(1, math.ceil(lumens / UF_HIGH))
    return smallest, min(MAX_COUNT, max(math.ceil(lumens / UF_LOW), smallest + 2))
