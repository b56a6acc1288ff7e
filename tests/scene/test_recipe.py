"""Recipe loading and validation: registry, every shipped recipe, and each kind of bad input."""

from __future__ import annotations

from pathlib import Path

import pytest

from rsd._validate import RsdInputError
from rsd.scene import list_recipes, load_recipe, recipe_from_dict


def test_registry_lists_the_three_recipes() -> None:
    assert {"urban", "residential", "highway"} <= set(list_recipes())


@pytest.mark.parametrize("name", ["urban", "residential", "highway"])
def test_shipped_recipes_load_and_round_trip(name: str) -> None:
    recipe = load_recipe(name)
    assert recipe.name == name
    again = recipe_from_dict(recipe.to_dict())
    assert again == recipe


def test_unknown_recipe_name_lists_known_ones() -> None:
    with pytest.raises(RsdInputError, match=r"known: .*urban"):
        load_recipe("no-such-recipe")


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "bad.toml"
    path.write_text('name = "bad"\n' + text)
    return path


def test_unknown_key_names_file_and_key(tmp_path: Path) -> None:
    path = _write(tmp_path, "[road]\nlane_count = 3\n")
    with pytest.raises(RsdInputError, match=r"bad\.toml.*road\.'lane_count'.*known keys.*lanes"):
        load_recipe(path)


def test_unknown_section(tmp_path: Path) -> None:
    with pytest.raises(RsdInputError, match=r"bad\.toml: unknown key 'weather'"):
        load_recipe(_write(tmp_path, "[weather]\nrain = 1\n"))


@pytest.mark.parametrize("value", ['"wide"', "true", "[1.0, 2.0, 3.0]"])
def test_wrong_type(tmp_path: Path, value: str) -> None:
    with pytest.raises(RsdInputError, match=r"bad\.toml: road\.lane_width"):
        load_recipe(_write(tmp_path, f"[road]\nlane_width = {value}\n"))


def test_float_for_integer_key(tmp_path: Path) -> None:
    with pytest.raises(RsdInputError, match=r"road\.lanes: expected an integer"):
        load_recipe(_write(tmp_path, "[road]\nlanes = 2.5\n"))


def test_out_of_range_gives_allowed_range(tmp_path: Path) -> None:
    with pytest.raises(
        RsdInputError,
        match=r"bad\.toml: road\.lane_width: 9\.0 is outside the allowed range \[2\.5, 4\.5\]",
    ):
        load_recipe(_write(tmp_path, "[road]\nlane_width = [3.0, 9.0]\n"))


def test_reversed_range(tmp_path: Path) -> None:
    with pytest.raises(RsdInputError, match="low > high"):
        load_recipe(_write(tmp_path, "[sky]\nhour = [15.0, 9.0]\n"))


def test_invalid_toml(tmp_path: Path) -> None:
    with pytest.raises(RsdInputError, match="invalid TOML"):
        load_recipe(_write(tmp_path, "[road\n"))


def test_scalar_means_fixed_value(tmp_path: Path) -> None:
    recipe = load_recipe(_write(tmp_path, "[road]\nlanes = 3\nlane_width = 3.25\n"))
    assert recipe.road.lanes == (3, 3)
    assert recipe.road.lane_width == (3.25, 3.25)


def test_user_docs_list_every_recipe_key() -> None:
    from dataclasses import fields

    from rsd.scene.recipe import _SECTIONS

    text = (Path(__file__).resolve().parents[2] / "docs" / "scenes-rendering.md").read_text()
    for section, cls in _SECTIONS.items():
        assert f"`[{section}]`" in text
        for f in fields(cls):
            row = f"| `{f.name}` |"
            assert row in text, f"{section}.{f.name} missing from docs/scenes-rendering.md"
            assert f"[{f.metadata['low']:g}, {f.metadata['high']:g}]" in text


def test_an_empty_recipe_is_refused(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from rsd._validate import RsdInputError
    from rsd.scene import load_recipe

    for text in ("", 'name = "x"\n'):
        path = tmp_path / "empty.toml"
        path.write_text(text)
        with pytest.raises(RsdInputError, match="no section"):
            load_recipe(path)
