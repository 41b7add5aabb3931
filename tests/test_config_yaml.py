"""YAML hardening of every config uasnav reads (issue 11, #5 and #8): size, aliases, duplicate
keys, binary garbage; each refused at once with one line that names the file (and line)."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from uasnav.config import MAX_YAML_BYTES, MAX_YAML_DEPTH, MAX_YAML_NODES, parse_override, read_yaml
from uasnav.errors import ConfigError
from uasnav.missions.spec import load_mission
from uasnav.missions.sweep import load_sweep
from uasnav.world.spec import load_spec_file, preset_names


def billion_laughs(levels: int = 9) -> str:
    """The classic alias bomb: ``levels`` lists of 9 aliases to the previous one (9**levels nodes)."""
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, levels):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]")
    return "\n".join(lines) + "\n"


def _write(tmp_path: Path, text: str | bytes, name: str = "config.yaml") -> Path:
    path = tmp_path / name
    path.write_bytes(text if isinstance(text, bytes) else text.encode("utf-8"))
    return path


def test_duplicate_keys_are_refused_naming_key_file_and_line(tmp_path: Path) -> None:
    path = _write(
        tmp_path, "name: a\nworld: residential-block\naltitude_m: 60\nstart: r0c0\naltitude_m: 50\n"
    )
    with pytest.raises(ConfigError) as error:
        read_yaml(path)
    message = str(error.value)
    assert str(path) in message and "line 5" in message and "'altitude_m'" in message
    assert "first at line 3" in message and "\n" not in message
    nested = _write(tmp_path, "sim:\n  params:\n    COM_OF_LOSS_T: 1\n    COM_OF_LOSS_T: 2\n", "nested.yaml")
    with pytest.raises(ConfigError, match=r"line 4.*duplicate key 'COM_OF_LOSS_T'"):
        read_yaml(nested)


def test_merge_keys_may_still_be_overridden() -> None:
    from uasnav.config import parse_yaml

    data = parse_yaml("base: &b {speed: 5, alt: 60}\nrun:\n  <<: *b\n  alt: 40\n", source="x")
    assert data["run"] == {"speed": 5, "alt": 40}


def test_billion_laughs_is_refused_within_a_second_in_a_file_and_in_world_overrides(tmp_path: Path) -> None:
    bomb = _write(tmp_path, billion_laughs())
    started = time.monotonic()
    with pytest.raises(ConfigError, match=rf"expands to more than {MAX_YAML_NODES} nodes"):
        read_yaml(bomb)
    # Inside a mission's world_overrides (an open dict[str, Any] that used to pass validation).
    mission = _write(
        tmp_path,
        billion_laughs()
        + "name: x\nworld: residential-block\nstart: r0c0\ngoal: r0c1\nworld_overrides: {x: *a8}\n",
        "mission.yaml",
    )
    with pytest.raises(ConfigError, match="alias bomb"):
        load_mission(mission)
    with pytest.raises(ConfigError, match="alias bomb"):
        parse_override("world_overrides=" + "{" + billion_laughs().replace("\n", ", ").rstrip(", ") + "}")
    assert time.monotonic() - started < 5.0  # generous; each refusal takes about a millisecond


def test_recursive_undefined_and_deep_documents_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="recursive alias"):
        read_yaml(_write(tmp_path, "a: &a [1, *a]\n"))
    with pytest.raises(ConfigError, match=r"alias \*nope is not defined"):
        read_yaml(_write(tmp_path, "a: *nope\n"))
    deep = "a: " + "[" * (MAX_YAML_DEPTH + 5) + "]" * (MAX_YAML_DEPTH + 5) + "\n"
    with pytest.raises(ConfigError, match=f"nesting deeper than {MAX_YAML_DEPTH}"):
        read_yaml(_write(tmp_path, deep))


def test_oversized_files_are_refused_before_parsing(tmp_path: Path) -> None:
    big = tmp_path / "big.yaml"
    with big.open("w") as handle:  # 5 MB of valid YAML (a 50 MB one took minutes to parse)
        handle.write("items:\n")
        for i in range(250_000):
            handle.write(f"  - {i:018d}\n")
    started = time.monotonic()
    with pytest.raises(ConfigError, match=rf"{big.stat().st_size} bytes, larger than the {MAX_YAML_BYTES}"):
        load_sweep(big)
    assert time.monotonic() - started < 5.0


@pytest.mark.parametrize(
    "content",
    [bytes(range(256)), b"\xff\xfe\x00garbage\x00", b"\x89PNG\r\n\x1a\n" + bytes(100), b"name: \xc3\x28\n"],
)
def test_binary_garbage_is_one_clear_line(tmp_path: Path, content: bytes) -> None:
    path = _write(tmp_path, content)
    for loader in (read_yaml, load_mission, load_sweep, load_spec_file):
        with pytest.raises(ConfigError) as error:
            loader(path)  # type: ignore[operator]
        message = str(error.value)
        assert str(path) in message and "\n" not in message
        assert "not a text file" in message or "unacceptable character" in message


def test_control_characters_and_folders_are_clear(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"character 6: unacceptable character U\+0000"):
        read_yaml(_write(tmp_path, "name: \x00x\n"))
    with pytest.raises(ConfigError, match="is not a regular file"):
        read_yaml(tmp_path)
    with pytest.raises(ConfigError, match="does not exist"):
        read_yaml(tmp_path / "missing.yaml")


@pytest.mark.parametrize(
    ("override", "expected"),
    [
        ("altitude_m=[1,", r"override 'altitude_m=\[1,': not valid YAML: .*quote the value"),
        ("altitude_m='unterminated", "not valid YAML"),
        ("a: b", "must look like key.path=value"),
        ("=5", "empty key"),
        ("policy..kind=x", "empty key"),
        ("a=b: c: d", "not valid YAML"),
        ("a={x: 1, x: 2}", "duplicate key 'x'"),
    ],
)
def test_set_values_are_parsed_strictly(override: str, expected: str) -> None:
    with pytest.raises(ConfigError, match=expected) as error:
        parse_override(override)
    assert "\n" not in str(error.value)


def test_shipped_configs_still_load() -> None:
    from uasnav.missions.spec import catalog_names, resolve_mission
    from uasnav.world.spec import load_preset

    for name in preset_names():
        load_preset(name)
    for name in catalog_names():
        resolve_mission(name)
    for sweep in sorted(Path(__file__).parents[1].joinpath("docs", "sweeps").glob("*.yaml")):
        load_sweep(sweep)
