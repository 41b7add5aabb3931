"""Mission files: the catalog loads, and bad files fail with errors naming key, value and file."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from uasnav.errors import ConfigError
from uasnav.missions.spec import catalog_names, load_mission, mission_from_mapping, resolve_mission


def test_catalog_has_the_paper_mission_and_variants() -> None:
    names = catalog_names()
    assert "residential-block" in names
    for season in ("spring", "summer", "autumn", "winter-snow"):
        for time_of_day in ("morning", "noon", "evening"):
            assert f"residential-block-{season}-{time_of_day}" in names
    for name in names:
        spec = resolve_mission(name)
        assert spec.name == name


def test_the_catalog_has_missions_whose_map_is_older_and_another_season() -> None:
    """Issue 19: the summer orthophoto (``reference``) against flights of another season, years on."""
    from uasnav.perturbation import split_epoch

    older = [n for n in catalog_names() if n.endswith(("-2y", "-6y"))]
    assert len(older) >= 4, older
    for name in older:
        spec = resolve_mission(name)
        assert spec.reference_condition == "reference"
        base, years = split_epoch(spec.flight_condition.name)
        assert years >= 2 and not base.startswith("summer"), name
        assert spec.flight_condition.ground.season != "summer"


def test_residential_block_is_the_paper_setup() -> None:
    spec = resolve_mission("residential-block")
    assert (spec.start, spec.goal) == ("r9c0", "r0c9")
    assert spec.altitude_m == 60.0 and spec.success_radius_m == 3.0
    assert spec.flight_condition.name == "summer-noon-clear"


def test_missions_default_to_the_dense_preset_with_fused_decisions() -> None:
    # The default chosen by measurement (docs/vision-benchmark.md, docs/sweep-results.md): every
    # catalog mission flies it, and fusion can be turned off to compare with per-frame decisions.
    for name in catalog_names():
        vision = resolve_mission(name).vision
        assert (vision.preset, vision.fusion) == ("dense", True), name
    assert mission_from_mapping(yaml.safe_load(BASE)).vision.preset == "dense"
    assert resolve_mission("residential-block", ["vision.fusion=false"]).vision.fusion is False
    with pytest.raises(ConfigError, match="fusion"):
        resolve_mission("residential-block", ["vision.fusion=sometimes"])


def test_overrides_are_validated() -> None:
    spec = resolve_mission(
        "residential-block", ["altitude_m=50", "condition=autumn-evening-haze", "lost.max_relocalisations=1"]
    )
    assert (
        spec.altitude_m == 50.0
        and spec.condition == "autumn-evening-haze"
        and spec.lost.max_relocalisations == 1
    )
    with pytest.raises(ConfigError, match="altitude_m"):
        resolve_mission("residential-block", ["altitude_m=-3"])


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "bad.yaml"
    path.write_text(text, encoding="utf-8")
    return path


BASE = "name: m\nworld: residential-block\nstart: r9c0\ngoal: r0c9\n"


@pytest.mark.parametrize(
    ("text", "fragments"),
    [
        (BASE + "altitud_m: 60\n", ["unknown key", "altitud_m"]),
        (BASE + "altitude_m: high\n", ["altitude_m", "'high'"]),
        (BASE.replace("r0c9", "corner"), ["goal", "'corner'", "r<row>c<col>"]),
        (BASE + "condition: summer-midnight\n", ["condition", "summer-midnight", "known"]),
        (BASE + "failsafe: explode\n", ["failsafe", "'explode'"]),
        (BASE.replace("goal: r0c9", "goal: r9c0"), ["same landmark"]),
        (BASE + "cruise_speed_m_s: 15\n", ["cruise_speed_m_s", "max_speed_m_s"]),
        (BASE + "lost: {climb_factor: 0.5}\n", ["lost.climb_factor", "0.5", "greater than or equal to 1"]),
        ("name: m\nworld: residential-block\nstart: r9c0\n", ["missing required key", "goal"]),
        ("- just\n- a list\n", ["mapping"]),
        ("name: [unclosed\n", ["not valid YAML"]),
    ],
)
def test_bad_mission_files_name_key_value_and_file(tmp_path: Path, text: str, fragments: list[str]) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_mission(path)
    message = str(info.value)
    assert str(path) in message
    for fragment in fragments:
        assert fragment in message


def test_unknown_mission_lists_the_catalog() -> None:
    with pytest.raises(ConfigError, match="residential-block"):
        resolve_mission("no-such-mission")


def test_cli_reports_a_bad_mission_file_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from uasnav.cli import main

    path = _write(tmp_path, BASE + "altitud_m: 60\n")
    code = main(["mission", "run", str(path), "--mode", "lockstep", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "altitud_m" in err and str(path) in err


def test_vision_backend_is_read_as_vision_preset_with_a_deprecation_warning(caplog) -> None:
    import logging

    with caplog.at_level(logging.WARNING, logger="uasnav.missions.spec"):
        spec = resolve_mission("residential-block", ["vision.backend=orb"])
    assert spec.vision.preset == "orb"
    assert "vision.backend is deprecated" in caplog.text
    # A file that names both is ambiguous.
    data = yaml.safe_load(_catalog_text())
    data["vision"]["backend"] = "orb"
    with pytest.raises(ConfigError, match=r"vision\.preset only"):
        mission_from_mapping(data)
    data["vision"].pop("preset")
    assert mission_from_mapping(data).vision.preset == "orb"


def _catalog_text() -> str:
    from importlib import resources

    return (resources.files("uasnav.missions") / "catalog" / "residential-block.yaml").read_text()


def test_the_removed_sim_port_keys_say_what_to_do_instead() -> None:
    with pytest.raises(ConfigError, match=r"sim\.mavlink_port no longer exist.*--api-port"):
        resolve_mission("residential-block", ["sim.mavlink_port=14540"])


def test_the_relocalisation_climb_reaches_the_navigator() -> None:
    from uasnav.missions.agent_setup import navigator_config

    assert navigator_config(resolve_mission("residential-block", [])).relocalise_climb_factor == 1.6
    spec = resolve_mission("residential-block", ["lost.climb_factor=1"])
    assert navigator_config(spec).relocalise_climb_factor == 1.0
