"""Scene recipes: TOML distributions of road scenes, validated into frozen dataclasses.

A recipe file has one table per aspect of the scene (``[road]``, ``[buildings]``, ...). A key that
describes a distribution takes either a number or a ``[low, high]`` pair (a uniform range); a
seed draws one concrete scene from it (:func:`rsd.scene.build_scene`). Every key has an allowed
range; an unknown key, a wrong type or a value out of range is an :class:`RsdInputError` naming
the file, the key and the allowed range. ``docs/scenes-rendering.md`` lists every key.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, get_type_hints

from rsd._registry import unknown_name_message
from rsd._validate import RsdInputError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "RECIPE_DIR",
    "BuildingSpec",
    "DriveSpec",
    "FenceSpec",
    "PoleSpec",
    "Recipe",
    "RoadSpec",
    "SkySpec",
    "TerrainSpec",
    "VegetationSpec",
    "VehicleSpec",
    "list_recipes",
    "load_recipe",
    "recipe_from_dict",
    "resolve_recipe_path",
]

#: The folder of the recipes shipped with rsd (package data ``rsd/data/recipes/``).
RECIPE_DIR = (
    Path(__file__).resolve().parents[1] / "data" / "recipes"
)  # package data: found in a wheel too

#: A uniform range ``(low, high)``; a TOML number ``x`` means ``(x, x)``.
Span = tuple[float, float]
IntSpan = tuple[int, int]


def _limits(low: float, high: float, doc: str) -> dict[str, Any]:
    return {"low": low, "high": high, "doc": doc}


@dataclass(frozen=True)
class RoadSpec:
    """Road cross-section and markings."""

    lanes: IntSpan = field(
        default=(2, 2), metadata=_limits(1, 8, "number of lanes (both directions together)")
    )
    lane_width: Span = field(default=(3.2, 3.6), metadata=_limits(2.5, 4.5, "lane width, m"))
    shoulder: Span = field(
        default=(0.0, 0.5), metadata=_limits(0.0, 4.0, "paved shoulder beyond the edge line, m")
    )
    curb_height: Span = field(
        default=(0.12, 0.16), metadata=_limits(0.0, 0.3, "curb height, m (0 = no curb)")
    )
    sidewalk_width: Span = field(
        default=(2.0, 3.5), metadata=_limits(0.0, 8.0, "sidewalk width each side, m (0 = none)")
    )
    marking_width: Span = field(
        default=(0.12, 0.15), metadata=_limits(0.08, 0.3, "lane-marking line width, m")
    )
    dash_length: Span = field(
        default=(3.0, 3.0), metadata=_limits(1.0, 10.0, "dash length of lane dividers, m")
    )
    dash_gap: Span = field(default=(6.0, 9.0), metadata=_limits(1.0, 20.0, "gap between dashes, m"))
    median: Span = field(
        default=(0.0, 0.0),
        metadata=_limits(0.0, 10.0, "width of a grass median between directions, m"),
    )
    wear: Span = field(
        default=(0.2, 0.5), metadata=_limits(0.0, 1.0, "asphalt wear (texture contrast), 0..1")
    )


@dataclass(frozen=True)
class BuildingSpec:
    """Buildings along both sides, with glass windows on the road-facing facades."""

    probability: Span = field(
        default=(0.8, 0.8), metadata=_limits(0.0, 1.0, "probability that a lot holds a building")
    )
    setback: Span = field(
        default=(0.0, 2.0),
        metadata=_limits(0.0, 60.0, "distance from the sidewalk's outer edge, m"),
    )
    width: Span = field(
        default=(10.0, 25.0), metadata=_limits(4.0, 80.0, "facade length along the road, m")
    )
    depth: Span = field(default=(10.0, 16.0), metadata=_limits(4.0, 60.0, "building depth, m"))
    gap: Span = field(
        default=(0.0, 3.0), metadata=_limits(0.0, 40.0, "gap between neighbouring buildings, m")
    )
    floors: IntSpan = field(default=(2, 8), metadata=_limits(1, 40, "number of floors"))
    floor_height: Span = field(default=(3.0, 3.6), metadata=_limits(2.4, 5.0, "floor height, m"))
    window_width: Span = field(default=(1.0, 1.6), metadata=_limits(0.4, 4.0, "window width, m"))
    window_spacing: Span = field(
        default=(2.5, 3.5), metadata=_limits(0.8, 8.0, "window pitch along the facade, m")
    )
    roof: Span = field(
        default=(0.0, 0.0), metadata=_limits(0.0, 1.0, "probability of a pitched roof")
    )


@dataclass(frozen=True)
class VehicleSpec:
    """Parked and moving vehicles (cars and vans with wheels and glass)."""

    parked_per_100m: Span = field(
        default=(4.0, 10.0), metadata=_limits(0.0, 30.0, "parked vehicles per 100 m per side")
    )
    moving_per_100m: Span = field(
        default=(1.0, 3.0), metadata=_limits(0.0, 20.0, "moving vehicles per 100 m per lane")
    )
    speed: Span = field(
        default=(8.0, 14.0), metadata=_limits(0.0, 40.0, "speed of moving vehicles, m/s")
    )
    van_probability: Span = field(
        default=(0.15, 0.15), metadata=_limits(0.0, 1.0, "probability that a vehicle is a van")
    )


@dataclass(frozen=True)
class VegetationSpec:
    """Trees (trunks and icosphere canopies) and hedges."""

    trees_per_100m: Span = field(
        default=(2.0, 6.0), metadata=_limits(0.0, 40.0, "trees per 100 m per side")
    )
    trunk_height: Span = field(default=(2.0, 3.5), metadata=_limits(0.5, 10.0, "trunk height, m"))
    canopy_radius: Span = field(default=(1.5, 3.0), metadata=_limits(0.5, 8.0, "canopy radius, m"))
    offset: Span = field(
        default=(0.5, 1.5),
        metadata=_limits(0.0, 40.0, "distance beyond the curb (or road edge), m"),
    )
    hedge_probability: Span = field(
        default=(0.0, 0.0), metadata=_limits(0.0, 1.0, "probability of a hedge in front of a lot")
    )


@dataclass(frozen=True)
class PoleSpec:
    """Street lights, sign posts and their signs."""

    spacing: Span = field(
        default=(25.0, 40.0), metadata=_limits(5.0, 200.0, "street-light spacing along the road, m")
    )
    height: Span = field(default=(6.0, 9.0), metadata=_limits(2.0, 15.0, "street-light height, m"))
    signs_per_100m: Span = field(
        default=(1.0, 3.0), metadata=_limits(0.0, 20.0, "sign posts per 100 m (both sides)")
    )


@dataclass(frozen=True)
class FenceSpec:
    """Fences along lots and guard rails along the road."""

    fence_probability: Span = field(
        default=(0.0, 0.0), metadata=_limits(0.0, 1.0, "probability of a fence in front of a lot")
    )
    fence_height: Span = field(default=(0.9, 1.4), metadata=_limits(0.5, 3.0, "fence height, m"))
    guard_rail: Span = field(
        default=(0.0, 0.0), metadata=_limits(0.0, 1.0, "probability of guard rails along the road")
    )


@dataclass(frozen=True)
class TerrainSpec:
    """Ground beyond the built-up strip: a height field with hills toward the horizon."""

    width: Span = field(
        default=(40.0, 60.0), metadata=_limits(10.0, 400.0, "terrain extent beyond the roadside, m")
    )
    hill_height: Span = field(
        default=(0.0, 3.0), metadata=_limits(0.0, 60.0, "amplitude of far hills, m")
    )
    roughness: Span = field(
        default=(0.02, 0.08), metadata=_limits(0.0, 0.5, "small-scale height noise, m")
    )


@dataclass(frozen=True)
class SkySpec:
    """Sun and sky (Mitsuba ``sunsky``): time of day and haze."""

    hour: Span = field(
        default=(9.0, 16.0),
        metadata=_limits(5.0, 19.0, "local solar time, h (sets the sun's elevation)"),
    )
    sun_azimuth: Span = field(
        default=(0.0, 360.0),
        metadata=_limits(0.0, 360.0, "sun azimuth from the road's direction, deg"),
    )
    turbidity: Span = field(
        default=(2.0, 4.0), metadata=_limits(1.0, 10.0, "atmospheric turbidity")
    )
    exposure: Span = field(
        default=(1.0, 1.0), metadata=_limits(0.01, 100.0, "linear exposure before the sRGB curve")
    )


@dataclass(frozen=True)
class DriveSpec:
    """The ego drive: speed and frame rate."""

    speed: Span = field(default=(8.0, 12.0), metadata=_limits(0.0, 45.0, "ego speed, m/s"))
    fps: Span = field(
        default=(10.0, 10.0), metadata=_limits(1.0, 100.0, "frame rate, Hz (10 as KITTI)")
    )
    ahead: Span = field(
        default=(120.0, 120.0),
        metadata=_limits(40.0, 400.0, "road built ahead of the last frame, m"),
    )


_SECTIONS: dict[str, type] = {
    "road": RoadSpec,
    "buildings": BuildingSpec,
    "vehicles": VehicleSpec,
    "vegetation": VegetationSpec,
    "poles": PoleSpec,
    "fences": FenceSpec,
    "terrain": TerrainSpec,
    "sky": SkySpec,
    "drive": DriveSpec,
}


@dataclass(frozen=True)
class Recipe:
    """A validated scene recipe (a distribution over road scenes)."""

    name: str
    description: str = ""
    road: RoadSpec = field(default_factory=RoadSpec)
    buildings: BuildingSpec = field(default_factory=BuildingSpec)
    vehicles: VehicleSpec = field(default_factory=VehicleSpec)
    vegetation: VegetationSpec = field(default_factory=VegetationSpec)
    poles: PoleSpec = field(default_factory=PoleSpec)
    fences: FenceSpec = field(default_factory=FenceSpec)
    terrain: TerrainSpec = field(default_factory=TerrainSpec)
    sky: SkySpec = field(default_factory=SkySpec)
    drive: DriveSpec = field(default_factory=DriveSpec)
    source: str = field(default="", compare=False)

    def to_dict(self) -> dict[str, Any]:
        """The resolved recipe (every key, ranges as ``[low, high]``), JSON/TOML-ready."""
        out: dict[str, Any] = {"name": self.name, "description": self.description}
        for section in _SECTIONS:
            spec = getattr(self, section)
            out[section] = {f.name: list(getattr(spec, f.name)) for f in fields(spec)}
        return out


def _parse_span(
    value: Any, *, integer: bool, low: float, high: float, where: str
) -> tuple[Any, Any]:
    want = "an integer" if integer else "a number"
    if isinstance(value, list):
        if len(value) != 2:
            raise RsdInputError(
                f"{where}: expected {want} or a [low, high] pair, got a list of {len(value)}"
            )
        items = value
    else:
        items = [value, value]
    parsed = []
    for item in items:
        ok = isinstance(item, int) if integer else isinstance(item, (int, float))
        if isinstance(item, bool) or not ok:
            raise RsdInputError(
                f"{where}: expected {want} or a [low, high] pair of them, got {type(item).__name__} {item!r}"
            )
        if not (isinstance(item, int) or math.isfinite(item)) or not (low <= item <= high):
            raise RsdInputError(
                f"{where}: {item!r} is outside the allowed range [{low:g}, {high:g}]"
            )
        parsed.append(int(item) if integer else float(item))
    if parsed[0] > parsed[1]:
        raise RsdInputError(f"{where}: range [{parsed[0]}, {parsed[1]}] has low > high")
    return parsed[0], parsed[1]


def _parse_section(cls: type, data: Any, *, source: str, section: str) -> Any:
    if not isinstance(data, dict):
        raise RsdInputError(f"{source}: [{section}] must be a table, got {type(data).__name__}")
    hints = get_type_hints(cls)
    known = {f.name: f for f in fields(cls)}
    values: dict[str, Any] = {}
    for key, value in data.items():
        if key not in known:
            raise RsdInputError(
                f"{source}: unknown key {section}.{key!r}; known keys in [{section}]: {', '.join(known)}"
            )
        meta = known[key].metadata
        integer = hints[key] == IntSpan
        values[key] = _parse_span(
            value,
            integer=integer,
            low=meta["low"],
            high=meta["high"],
            where=f"{source}: {section}.{key}",
        )
    return cls(**values)


def recipe_from_dict(
    data: dict[str, Any], *, source: str = "<recipe>", name: str | None = None
) -> Recipe:
    """Validate a parsed recipe (TOML table or :meth:`Recipe.to_dict` output) into a :class:`Recipe`."""
    if not isinstance(data, dict):
        raise RsdInputError(f"{source}: a recipe must be a table, got {type(data).__name__}")
    top = {"name", "description", *_SECTIONS}
    for key in data:
        if key not in top:
            raise RsdInputError(
                f"{source}: unknown key {key!r}; known top-level keys: {', '.join(sorted(top))}"
            )
    if not any(key in data for key in _SECTIONS):
        # An empty (or name-only) file would silently render the built-in defaults.
        raise RsdInputError(
            f"{source}: the recipe has no section; expected at least one of {', '.join(_SECTIONS)}"
        )
    for key in ("name", "description"):
        if key in data and not isinstance(data[key], str):
            raise RsdInputError(
                f"{source}: {key}: expected a string, got {type(data[key]).__name__}"
            )
    recipe_name = data.get("name", name)
    if not recipe_name:
        raise RsdInputError(f"{source}: missing key 'name'")
    sections = {
        key: _parse_section(cls, data.get(key, {}), source=source, section=key)
        for key, cls in _SECTIONS.items()
    }
    return Recipe(
        name=recipe_name, description=data.get("description", ""), source=source, **sections
    )


def list_recipes() -> list[str]:
    """Names of the recipes shipped in ``rsd/data/recipes/`` (the registry)."""
    return sorted(p.stem for p in RECIPE_DIR.glob("*.toml"))


def resolve_recipe_path(name_or_path: str | Path) -> Path:
    """A recipe name from the registry (``"urban"``) or a path to a TOML file → its path."""
    text = str(name_or_path)
    path = Path(text)
    if path.suffix == ".toml" or path.exists() or "/" in text:
        if not path.is_file():
            raise RsdInputError(f"recipe: no such file {text!r}")
        return path
    candidate = RECIPE_DIR / f"{text}.toml"
    if not candidate.is_file():
        raise RsdInputError(
            f"recipe: {unknown_name_message('name', text, list_recipes())} (or a .toml path)"
        )
    return candidate


def load_recipe(name_or_path: str | Path) -> Recipe:
    """Load and validate a recipe by registry name or path.

    Raises
    ------
    RsdInputError
        Unknown recipe, bad TOML, unknown key, wrong type or out-of-range value; the message names
        the file, the key and the allowed range.
    """
    path = resolve_recipe_path(name_or_path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise RsdInputError(f"{path}: invalid TOML: {exc}") from exc
    return recipe_from_dict(data, source=str(path), name=path.stem)
