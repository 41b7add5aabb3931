"""Bad input to any ``uasnav`` subcommand: exit 2, one line on stderr, no traceback (issue 11, #7).

Property-style: every file input (mission, sweep and world spec YAML, mosaics, signing keys) and
``--set`` value is fed random bytes, truncated YAML and wrong types, and the CLI must answer
with one clear line and exit code 2, quickly and without a memory blow-up. The commands that
would fly or build are replaced by a tripwire, so an input that happens to be valid is seen
(and allowed) instead of starting a flight. Most cases run in-process (fast); a few run the
installed command as a subprocess under a memory limit.
"""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import time
import tracemalloc
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from uasnav.cli import EXIT_USER_ERROR, main

CATALOG = Path(__file__).parents[1] / "src" / "uasnav" / "missions" / "catalog" / "residential-block.yaml"
SWEEP = Path(__file__).parents[1] / "docs" / "sweeps" / "conditions-small-lockstep.yaml"
# Required keys last: every strict prefix of these documents lacks one (or cuts its value short).
MISSION_DOC = {
    **{k: v for k, v in yaml.safe_load(CATALOG.read_text()).items() if k not in ("start", "goal", "name")},
    "name": "fuzz",
    "start": "r9c0",
    "goal": "r0c9",
}
SWEEP_DOC = {**{k: v for k, v in yaml.safe_load(SWEEP.read_text()).items() if k != "mission"}}
WORLD_DOC = {"name": "fuzz", "seed": 3, "grid": {"rows": 2, "cols": 2}, "area_width_m": 80.0}
PER_CASE_S = 10.0  # generous: a refusal takes milliseconds; the old 50 MB mission took 120 s
PER_CASE_BYTES = 200 << 20  # Python allocations of one case (the alias bomb once reached 7.8 GB)


class ReachedTheRunnerError(Exception):
    """The input was valid: the command got as far as flying or building."""


def _real_build_world() -> Any:
    from uasnav.world.builder import build_world

    return build_world


REAL_BUILD_WORLD = _real_build_world()


@pytest.fixture(autouse=True)
def tripwires(monkeypatch: pytest.MonkeyPatch) -> None:
    def trip(*args: Any, **kwargs: Any) -> Any:
        raise ReachedTheRunnerError

    import uasnav.missions.fly
    import uasnav.missions.runner
    import uasnav.missions.sweep
    import uasnav.world.builder

    monkeypatch.setattr(uasnav.missions.runner, "run_mission", trip)
    monkeypatch.setattr(uasnav.missions.sweep, "run_sweep", trip)
    monkeypatch.setattr(uasnav.missions.fly, "fly", trip)
    monkeypatch.setattr(uasnav.world.builder, "build_world", trip)


def run_cli(argv: list[str], capsys: pytest.CaptureFixture[str], *, valid_allowed: bool = True) -> str:
    """Run ``uasnav argv`` in-process; assert the one-line exit-2 contract; the error line."""
    capsys.readouterr()  # what an earlier case left
    started = time.monotonic()
    tracemalloc.start()
    try:
        code = main(argv)
    except ReachedTheRunnerError:
        assert valid_allowed, f"accepted as valid: {argv}"
        return ""
    except SystemExit as exit_:  # argparse's own errors (usage + one line)
        code = int(exit_.code or 0)
    finally:
        peak_bytes = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    elapsed = time.monotonic() - started
    err = capsys.readouterr().err
    assert code == EXIT_USER_ERROR, f"exit {code} for {argv}: {err}"
    assert "Traceback" not in err
    # argparse prints its usage block (first line "usage:", then indented lines) before the error.
    lines = [line for line in err.splitlines() if line.strip() and not line.startswith(("usage:", " "))]
    assert len(lines) == 1 and lines[0].startswith("uasnav"), err
    assert elapsed < PER_CASE_S, f"{elapsed:.1f} s for {argv}"
    assert peak_bytes < PER_CASE_BYTES, f"{peak_bytes / 1e6:.0f} MB allocated for {argv}"
    return lines[0]


def _dump(data: Any) -> str:
    return yaml.safe_dump(data, sort_keys=False)


def _wrong_typed(doc: dict[str, Any]) -> st.SearchStrategy[str]:
    wrong = st.one_of(
        st.text(max_size=20),
        st.lists(st.integers(), max_size=3),
        st.dictionaries(st.text(max_size=5), st.integers(), max_size=2),
        st.floats(allow_nan=True, allow_infinity=True),
        st.integers(min_value=-(10**30), max_value=10**30),
        st.none(),
    )
    return st.tuples(st.sampled_from(sorted(doc)), wrong).map(lambda kv: _dump({**doc, kv[0]: kv[1]}))


def _truncated(text: str) -> st.SearchStrategy[str]:
    return st.integers(min_value=0, max_value=len(text.rstrip()) - 2).map(lambda cut: text[:cut])


def _file_inputs(doc: dict[str, Any]) -> st.SearchStrategy[bytes]:
    text = _dump(doc)
    return st.one_of(
        st.binary(max_size=400),
        _truncated(text).map(str.encode),
        _wrong_typed(doc).map(str.encode),
        st.text(max_size=200).map(str.encode),
    )


@pytest.fixture
def case_dir(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    yield tmp_path_factory.mktemp("cli-fuzz")


FUZZ = settings(
    max_examples=40,
    deadline=None,
    derandomize=True,  # the same cases every run: a failure reproduces
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


@FUZZ
@given(content=_file_inputs(MISSION_DOC))
def test_mission_run_file_inputs(content: bytes, case_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = case_dir / "mission.yaml"
    path.write_bytes(content)
    run_cli(["mission", "run", str(path), "--out", str(case_dir / "out"), "--mode", "lockstep"], capsys)


@FUZZ
@given(content=_file_inputs(SWEEP_DOC | {"mission": "residential-block"}))
def test_sweep_file_inputs(content: bytes, case_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = case_dir / "sweep.yaml"
    path.write_bytes(content)
    run_cli(["sweep", str(path), "--out", str(case_dir / "out")], capsys)


@FUZZ
@given(content=_file_inputs(WORLD_DOC | {"gsd_m": 0.2}))
def test_world_build_spec_inputs(content: bytes, case_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = case_dir / "world.yaml"
    path.write_bytes(content)
    run_cli(["world", "build", "--spec", str(path), "--out", str(case_dir / "world")], capsys)


@FUZZ
@given(content=_file_inputs(MISSION_DOC))
def test_fly_mission_inputs(content: bytes, case_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = case_dir / "fly.yaml"
    path.write_bytes(content)
    argv = ["fly", "--mission", str(path), "--connect", "udpin://127.0.0.1:9", "--camera", "0", "--dry-run"]
    run_cli(argv, capsys)


_SET_VALUES = st.one_of(
    st.text(max_size=30),
    st.sampled_from(
        ["[1,", "{a: 1", "'x", '"x', "*nope", "&a [*a]", "!!python/object:os.system", "\x00", "{x: 1, x: 2}"]
    ),
)
_SET_KEYS = st.one_of(
    st.sampled_from(
        ["altitude_m", "policy.kind", "world_overrides.grid.rows", "sim.params", "vision", "x..y"]
    ),
    st.text(max_size=12),
)


@FUZZ
@given(key=_SET_KEYS, value=_SET_VALUES)
def test_set_inputs_of_every_command(
    key: str, value: str, case_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    override = f"{key}={value}"
    out = str(case_dir / "out")
    run_cli(["mission", "run", "residential-block", "--set", override, "--out", out], capsys)
    run_cli(["demo", "--set", override, "--out", out], capsys)
    run_cli(["world", "build", "--set", override, "--out", out], capsys)


@FUZZ
@given(content=st.binary(min_size=1, max_size=600))
def test_mosaic_and_key_files_of_random_bytes(
    content: bytes, case_dir: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import uasnav.world.builder

    # The real builder: the mosaic is read (and refused) before anything is written.
    monkeypatch.setattr(uasnav.world.builder, "build_world", REAL_BUILD_WORLD)
    for name in ("area.tif", "area.png"):
        path = case_dir / name
        path.write_bytes(content)
        if name.endswith(".png"):
            (case_dir / "area.json").write_bytes(content[::-1])
        run_cli(["world", "build", "--mosaic", str(path), "--out", str(case_dir / "w"), "--force"], capsys)
    if len(content) not in (32, 64):  # 32 raw bytes (or 64 hex) would be a valid key
        key = case_dir / "key.bin"
        key.write_bytes(content)
        run_cli(
            ["sim", "--signing-key", str(key), "--no-camera", "--duration", "0"], capsys, valid_allowed=False
        )


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["sim", "--camera-rate", "0"], "uasnav sim: --camera-rate: Input should be greater than 0 (got 0.0)"),
        (["sweep", str(SWEEP), "--out", "x", "--workers", "-3"], "--workers: Input should be greater than or equal to 1"),
        (["mission", "run", "residential-block", "--set", "altitude_m=[1,", "--out", "x"], "not valid YAML"),
        (["mission", "run", "residential-block", "--set", "altitude_m=2", "--out", "x"], "altitude_m: Input should be greater than 5"),
    ],
)  # fmt: skip
def test_named_cases_of_the_issue(argv: list[str], expected: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert expected in run_cli(argv, capsys, valid_allowed=False)


def _limited_memory() -> None:  # pragma: no cover - runs in the child
    limit = 4 << 30  # the alias bomb used to reach 7.8 GB
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))


def _uasnav(argv: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "uasnav.cli", *argv],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=120,
        preexec_fn=_limited_memory,
    )


@pytest.mark.parametrize("kind", ["alias-bomb", "huge", "garbage", "duplicate"])
def test_installed_command_refuses_hostile_files_quickly(kind: str, tmp_path: Path) -> None:
    from test_config_yaml import billion_laughs

    path = tmp_path / "mission.yaml"
    if kind == "alias-bomb":
        path.write_text(
            billion_laughs() + "name: x\nworld: residential-block\nstart: r0c0\ngoal: r0c1\n"
            "world_overrides: {x: *a8}\n"
        )
    elif kind == "huge":
        with path.open("w") as handle:
            handle.write("name: x\ndescription: >\n")
            for _ in range(60_000):
                handle.write("  " + "lorem ipsum " * 8 + "\n")
    elif kind == "garbage":
        path.write_bytes(bytes(range(256)) * 8)
    else:
        path.write_text("name: a\nname: b\n")
    started = time.monotonic()
    result = _uasnav(
        ["mission", "run", str(path), "--mode", "lockstep", "--out", str(tmp_path / "out")], tmp_path
    )
    elapsed = time.monotonic() - started
    assert result.returncode == EXIT_USER_ERROR, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("uasnav: error: ") and str(path) in lines[0], result.stderr
    assert elapsed < 60.0  # generous (interpreter start included); the bomb used to run for minutes
    sweep = _uasnav(["sweep", str(path), "--out", str(tmp_path / "sweep")], tmp_path)
    assert sweep.returncode == EXIT_USER_ERROR and len(sweep.stderr.strip().splitlines()) == 1


@pytest.fixture
def earlier_run(tmp_path: Path) -> Path:
    from uasnav.missions.results_folder import write_run_marker

    folder = tmp_path / "earlier"
    folder.mkdir()
    (folder / "result.json").write_text("{}")
    (folder / "camera.mp4").write_bytes(b"old")
    write_run_marker(folder, finished=True)
    return folder


@pytest.fixture
def a_file(tmp_path: Path) -> Path:
    path = tmp_path / "a-file"
    path.write_text("not a folder")
    return path


_RUN = ["mission", "run", "residential-block", "--mode", "lockstep"]
_FLY = ["fly", "--mission", "residential-block", "--connect", "udpin://127.0.0.1:9", "--camera", "0"]


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        # 8: values that were accepted without a word
        ([*_RUN, "--set", "policy.kind=dcqn", "--set", "policy.checkpoint=/nonexistent", "--out", "OUT"], "policy.checkpoint '/nonexistent' does not exist"),
        ([*_FLY, "--min-battery", "-5"], "--min-battery: must be a charge fraction in 0..1"),
        ([*_FLY, "--min-battery", "1.5", "--dry-run"], "--min-battery: must be a charge fraction in 0..1"),
        (["sim", "--no-camera", "--start", "1e9,1e9"], "--start '1e9,1e9' must be finite and within 50 km"),
        (["sim", "--no-camera", "--start", "nan,0"], "must be finite"),
        (["sim", "--no-camera", "--duration", "-5"], "--duration must be simulated seconds >= 0"),
        (["sim", "--no-camera", "--condition", "nope"], "--condition 'nope' needs --world"),
        (["sim", "--world", "residential-block", "--condition", "nope"], "unknown condition 'nope'"),
        (["sim", "--world", "residential-block", "--condition", "summer-noon-clear+99y"], "epoch_years must be a whole number from 0 to"),
        ([*_FLY, "--min-battery", "nan"], "--min-battery: must be a charge fraction in 0..1"),
        ([*_FLY, "--dry-run", "--duration", "0"], "--duration: --duration must be a number of seconds > 0, got '0'"),
        (["sim", "--no-camera", "--speed", "-1"], "--speed must be a number > 0"),
        (["sim", "--no-camera", "--duration", "nan"], "--duration must be simulated seconds >= 0"),
        (["sim", "--no-camera", "--param", "NAV_DLL_ACT=9"], "NAV_DLL_ACT=9 out of range"),
        # 9: load-time errors (exit 2, not a failed run)
        ([*_RUN, "--set", "start=r99c99", "--out", "OUT"], "start: landmark 'r99c99' is outside the 10 x 10 grid"),
        ([*_RUN, "--set", "goal=r0c10", "--out", "OUT"], "goal: landmark 'r0c10' is outside"),
        ([*_RUN, "--set", "sim.params={NOPE_PARAM: 1}", "--out", "OUT"], "unknown PX4 parameter 'NOPE_PARAM'"),
        ([*_RUN, "--set", "sim.params={COM_DL_LOSS_T: 1}", "--out", "OUT"], "COM_DL_LOSS_T=1 out of range [5, 300]"),
        ([*_RUN, "--set", "world=/no/such/world", "--out", "OUT"], "world '/no/such/world' is neither a world folder"),
        # 5: world_overrides validated against the world spec at load time
        ([*_RUN, "--set", "world_overrides={grid: {rows: 0}}", "--out", "OUT"], "grid.rows"),
        ([*_RUN, "--set", "world_overrides={no_such_key: 1}", "--out", "OUT"], "no_such_key"),
        # 6 and 7: --out
        ([*_RUN, "--out", "A_FILE"], "is a file, not a folder"),
        ([*_RUN, "--out", "/proc/uasnav-results"], "is under /proc, a system file system"),
        ([*_RUN, "--out", "/sys/x"], "is under /sys"),
        ([*_RUN, "--out", "A_FILE/below"], "is a file, so no folder can be made there"),
        ([*_RUN, "--out", "EARLIER"], "holds an earlier run (result.json); choose another folder, or pass --force"),
        (["demo", "--out", "A_FILE"], "is a file"),
        (["sweep", str(SWEEP), "--out", "A_FILE"], "is a file"),
        (["sweep", str(SWEEP), "--out", "/proc/x"], "under /proc"),
        ([*_FLY, "--out", "EARLIER"], "holds an earlier run"),
    ],
)  # fmt: skip
def test_load_time_refusals(
    argv: list[str],
    expected: str,
    tmp_path: Path,
    earlier_run: Path,
    a_file: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    """Issue 11 #5, #6, #8, #9: one line, exit 2, before anything is built or flown (quickly)."""
    places = {"OUT": str(tmp_path / "out"), "A_FILE": str(a_file), "EARLIER": str(earlier_run)}
    argv = [places.get(arg, arg).replace("A_FILE", str(a_file)) for arg in argv]
    started = time.monotonic()
    line = run_cli(argv, capsys, valid_allowed=False)
    assert expected in line
    assert time.monotonic() - started < 5.0, "refused at load time (well under a second when idle)"
    assert (earlier_run / "camera.mp4").read_bytes() == b"old", "an earlier run is never touched"


# --- issue 18: never lose a user's files; bounded memory on every input -------------------------------
#
# Each case runs the installed command as a child (``run_measured``): exit 2, one line, no
# traceback, a bounded peak RSS (the child's own, from ``wait4``), every user file intact.

#: the peak RSS a refused input may take: the interpreter with numpy, OpenCV, pydantic and
#: rasterio loaded (about 150-250 MB here); the decode bombs took 5.6 and 11.3 GB
REFUSAL_RSS_MB = 600.0


def _refused(result: Any, *expected: str) -> str:
    """The one-line exit-2 contract of a child run; its line."""
    assert result.code == EXIT_USER_ERROR, f"exit {result.code}: {result.stderr[-2000:]}"
    assert "Traceback" not in result.stderr and "Warning" not in result.stderr, result.stderr
    lines = result.error_lines
    assert len(lines) == 1 and lines[0].startswith("uasnav"), result.stderr
    for text in expected:
        assert text in lines[0], lines[0]
    assert result.peak_rss_mb < REFUSAL_RSS_MB, f"{result.peak_rss_mb:.0f} MB for {lines[0]}"
    return str(lines[0])


def test_force_never_deletes_a_users_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Issue 18 #1: ``--out P --force`` where P holds the user's project and mission file."""
    from data_safety_helpers import checksums, run_measured

    project = tmp_path / "P"
    (project / "src").mkdir(parents=True)
    (project / "mission.yaml").write_text(CATALOG.read_text())
    (project / "precious.txt").write_text("x\n")
    (project / "src" / "main.py").write_text("y\n")
    before = checksums(project)
    argv = ["mission", "run", str(project / "mission.yaml"), "--mode", "lockstep", "--out", str(project)]
    # With --force as the installed command; without it in-process (the same refusal, a child cheaper).
    for line in (
        _refused(
            run_measured([*argv, "--force"], tmp_path), "not a uasnav run's", "precious.txt", "src/main.py"
        ),
        run_cli(argv, capsys, valid_allowed=False),
    ):
        assert "not a uasnav run's" in line and "precious.txt" in line and "src/main.py" in line
        assert "mission.yaml" in line and "pass --force" not in line
    assert checksums(project) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["P"], "no staging folder beside it"


def test_a_sweep_never_writes_into_a_users_folder(tmp_path: Path) -> None:
    """A sweep's ``--out`` holding the user's ``sweep.csv``, ``heatmap.png`` and ``summary.json``:
    once overwritten; now refused naming them, and the folder is as it was."""
    import os

    from data_safety_helpers import checksums, run_measured

    out = tmp_path / "analysis"
    out.mkdir()
    for name in ("sweep.csv", "heatmap.png", "summary.json", "notes.txt"):
        (out / name).write_text(f"the user's own {name}\n")
    spec = tmp_path / "sweep.yaml"
    spec.write_text(
        yaml.safe_dump(
            {
                "mission": "residential-block",
                "conditions": ["summer-noon-clear"],
                "seeds": [0],
                "run_function": "sweep_helpers:deterministic_run",  # cheap, should the sweep start
            }
        )
    )
    helpers = str(Path(__file__).parent / "missions")
    env = {"PYTHONPATH": os.pathsep.join([helpers, os.environ.get("PYTHONPATH", "")])}
    before = checksums(out)
    _refused(
        run_measured(["sweep", str(spec), "--out", str(out)], tmp_path, env=env),
        "not a uasnav sweep's",
        "heatmap.png, notes.txt, summary.json, sweep.csv",
    )
    assert checksums(out) == before


def test_world_build_never_deletes_files_it_did_not_write(tmp_path: Path) -> None:
    """Issue 18 #2: a folder holding ``tiles/holiday.jpg`` and ``cache/mosaics/keep.txt``, no manifest."""
    from data_safety_helpers import checksums, run_measured

    out = tmp_path / "album"
    (out / "tiles").mkdir(parents=True)
    (out / "cache" / "mosaics").mkdir(parents=True)
    (out / "tiles" / "holiday.jpg").write_bytes(b"\xff\xd8\xff\xe0 a holiday")
    (out / "cache" / "mosaics" / "keep.txt").write_text("keep me")
    before = checksums(out)
    for force in ([], ["--force"]):
        argv = ["world", "build", "--set", "grid.rows=2", "--set", "grid.cols=2", "--out", str(out), *force]
        _refused(
            run_measured(argv, tmp_path),
            "no world build wrote",
            "tiles/holiday.jpg",
            "cache/mosaics/keep.txt",
        )
    assert checksums(out) == before


def _geotiff_declaring(path: Path, size_px: int) -> None:
    """An empty tiled GeoTIFF (no tile written: a few hundred KB) that declares ``size_px`` square."""
    import rasterio
    from rasterio.transform import from_origin

    with rasterio.open(
        path,
        "w",
        driver="GTiff",
        width=size_px,
        height=size_px,
        count=3,
        dtype="uint8",
        tiled=True,
        blockxsize=256,
        blockysize=256,
        sparse_ok=True,
        crs="EPSG:32614",
        transform=from_origin(500000.0, 5200000.0, 1.0, 1.0),
    ):
        pass


@pytest.mark.parametrize(
    "case",
    ["gsd-override", "tile-size", "png-header-100000", "geotiff-60000-empty", "png-25000-real", "npy-header"],
)
def test_memory_bombs_are_refused_before_allocating(case: str, tmp_path: Path) -> None:
    """Issue 18 #4: one line and exit 2 before anything of that size is allocated."""
    from data_safety_helpers import png_declaring, run_measured, zero_png

    sidecar = json.dumps({"gsd_m": 0.1, "origin_latitude_deg": 40.0, "origin_longitude_deg": -83.0})
    out = str(tmp_path / "out")
    if case == "gsd-override":
        argv = [*_RUN, "--set", "world_overrides.gsd_m=0.0001", "--out", out]
        expected = ["5200000 x 4200000 px", "decode limit", "larger gsd_m"]
    elif case == "tile-size":
        argv = ["world", "build", "--set", "tiles.raw_size_px=[100000,100000]", "--out", out]
        expected = ["raw_size_px", "8192 px"]
    elif case == "npy-header":
        import numpy as np

        path = tmp_path / "area.npy"
        np.lib.format.open_memmap(path, mode="w+", dtype=np.uint8, shape=(30000, 30000, 3)).flush()  # sparse
        (tmp_path / "area.json").write_text(sidecar)
        argv, expected = (
            ["world", "build", "--mosaic", str(path), "--out", out],
            ["30000 x 30000 px", "decode limit"],
        )
    else:
        name = {
            "png-header-100000": "area.png",
            "geotiff-60000-empty": "area.tif",
            "png-25000-real": "big.png",
        }[case]
        path = tmp_path / name
        if case == "png-header-100000":
            path.write_bytes(png_declaring(100_000, 100_000))
            expected = ["100000 x 100000 px", "decode limit"]
        elif case == "png-25000-real":
            path.write_bytes(zero_png(25_000, 25_000))
            assert 1.5e6 < path.stat().st_size < 2.5e6  # the issue's 1.8 MB file, accepted then at 5.6 GB
            expected = ["25000 x 25000 px", "decode limit"]
        else:
            _geotiff_declaring(path, 60_000)
            assert path.stat().st_size < 2e6
            expected = ["60000 x 60000 px", "decode limit"]
        if path.suffix == ".png":
            path.with_suffix(".json").write_text(sidecar)
        argv = ["world", "build", "--mosaic", str(path), "--out", out]
    _refused(run_measured(argv, tmp_path), *expected)
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_the_decode_cap_is_configurable(tmp_path: Path) -> None:
    """``UASNAV_MAX_IMAGE_PIXELS`` lowers (or raises) the one cap; a bad value is one line."""
    from data_safety_helpers import run_measured, zero_png

    (tmp_path / "area.png").write_bytes(zero_png(400, 300))
    (tmp_path / "area.json").write_text(
        json.dumps({"gsd_m": 1.0, "origin_latitude_deg": 40.0, "origin_longitude_deg": -83.0})
    )
    argv = ["world", "build", "--mosaic", str(tmp_path / "area.png"), "--out", str(tmp_path / "out")]
    _refused(
        run_measured(argv, tmp_path, env={"UASNAV_MAX_IMAGE_PIXELS": "100000"}), "400 x 300 px", "0.1 MP"
    )
    _refused(run_measured(argv, tmp_path, env={"UASNAV_MAX_IMAGE_PIXELS": "lots"}), "UASNAV_MAX_IMAGE_PIXELS")


@pytest.mark.parametrize(
    ("key", "value", "expected"),
    [
        ("origin_pixel", [1e308, 0.0], "origin_pixel"),
        ("gsd_m", 1e300, "gsd_m"),
        ("gsd_m", float("inf"), "gsd_m"),
        ("origin_altitude_m", -1e9, "origin_altitude_m"),
    ],
)
def test_sidecar_numbers_are_range_checked_before_the_geodesy(
    key: str, value: Any, expected: str, tmp_path: Path
) -> None:
    """Issue 18 #6: one line, and no RuntimeWarning from pymap3d before it."""
    import cv2
    import numpy as np

    from data_safety_helpers import run_measured

    cv2.imwrite(str(tmp_path / "area.png"), np.zeros((64, 64, 3), np.uint8))
    data = {"gsd_m": 0.1, "origin_latitude_deg": 40.0, "origin_longitude_deg": -83.0, key: value}
    (tmp_path / "area.json").write_text(json.dumps(data))
    argv = ["world", "build", "--mosaic", str(tmp_path / "area.png"), "--out", str(tmp_path / "out")]
    _refused(run_measured(argv, tmp_path), "area.json", expected)


@pytest.mark.parametrize(
    ("scale", "expected"),
    [((1.0, -1.0, 0.0), "ModelPixelScaleTag (33550) holds [1, -1, 0]"), ((1e300, 1e300, 0.0), "1e+300 m")],
    ids=["negative-scale", "scale-1e300"],
)
def test_geotiff_georeferencing_is_range_checked_before_the_geodesy(
    scale: tuple[float, ...], expected: str, tmp_path: Path
) -> None:
    """A GeoTIFF's pixel scale as the sidecar's numbers: one line (a negative scale gave GDAL's
    warning line first, and 1e300 a PROJ error that named no number)."""
    import numpy as np
    import tifffile

    from data_safety_helpers import run_measured

    keys = (1, 1, 0, 3, 1024, 0, 1, 1, 1025, 0, 1, 1, 3072, 0, 1, 32614)  # projected, EPSG:32614
    tags = [(33550, 12, 3, scale, False), (33922, 12, 6, (0.0, 0.0, 0.0, 5e5, 5.2e6, 0.0), False)]
    path = tmp_path / "area.tif"
    tifffile.imwrite(path, np.zeros((256, 256, 3), np.uint8), extratags=[*tags, (34735, 3, 16, keys, False)])
    argv = ["world", "build", "--mosaic", str(path), "--out", str(tmp_path / "out")]
    _refused(run_measured(argv, tmp_path), "GeoTIFF", "area.tif", expected)


def test_a_huge_sweep_is_counted_and_capped_before_anything_is_expanded(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Issue 18 #10: 24 conditions x 20 000 seeds (a 109 KB file) gave no output for 120 s."""
    from uasnav.perturbation import CONDITIONS

    path = tmp_path / "huge.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "mission": "residential-block",
                "conditions": sorted(CONDITIONS)[:24],
                "seeds": list(range(20_000)),
            }
        )
    )
    assert path.stat().st_size > 100_000
    line = run_cli(["sweep", str(path), "--out", str(tmp_path / "out")], capsys, valid_allowed=False)
    assert "480000 runs" in line and "--max-runs 480000" in line
    assert not (tmp_path / "out").exists(), "nothing written"
    line = run_cli(
        ["sweep", str(path), "--out", str(tmp_path / "out"), "--max-runs", "0"], capsys, valid_allowed=False
    )
    assert "--max-runs must be at least 1" in line


def test_bench_vision_names_the_valid_conditions(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    """Issue 18 #11: ``--conditions date-b`` over two dated mosaics was a KeyError traceback."""
    shared = Path(__file__).parents[1] / ".." / "shared" / "data" / "naip-two-dates"
    a, b = shared / "m_4709963_se_14_1_20160816.tif", shared / "m_4709963_se_14_1_20200831.tif"
    if not (a.is_file() and b.is_file()):
        pytest.skip("the shared NAIP imagery is not beside the checkout")
    argv = ["bench", "vision", "--mosaic-a", str(a), "--mosaic-b", str(b), "--conditions", "date-b"]
    line = run_cli([*argv, "--samples", "1", "--out", str(tmp_path / "bench")], capsys, valid_allowed=False)
    assert "unknown condition 'date-b'" in line and "same-date, 2020-08-31" in line


class _EndlessTiles:
    """An HTTP server on 127.0.0.1 whose tiles never end (at most ``max_bytes`` each, then it stops)."""

    def __init__(self, *, declare_length: bool, max_bytes: int = 1 << 30) -> None:
        import threading
        from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

        self.requests = 0
        owner = self

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self) -> None:
                owner.requests += 1
                self.send_response(200)
                self.send_header("Content-Type", "image/png")
                if declare_length:
                    self.send_header("Content-Length", str(max_bytes))
                self.end_headers()
                chunk = b"\x89PNG\r\n\x1a\n" + bytes(65528)
                sent = 0
                try:
                    while sent < max_bytes:  # bounded: the client stops reading long before
                        self.wfile.write(chunk)
                        sent += len(chunk)
                except OSError:
                    pass

            def log_message(self, *args: Any) -> None:
                pass

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.httpd.daemon_threads = True
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self.thread.start()

    @property
    def template(self) -> str:
        return f"http://127.0.0.1:{self.httpd.server_address[1]}/{{z}}/{{x}}/{{y}}.png"

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()


#: a box that holds the default 10 x 10 grid with its margins (about 670 m x 680 m: 6 x 6 tiles at zoom 18)
_TILE_BOX = ["--bbox", "40.0,-83.024,40.006,-83.016", "--zoom", "18"]


@pytest.mark.parametrize("declare_length", [False, True], ids=["endless-body", "huge-content-length"])
def test_an_endless_tile_is_cut_at_the_byte_cap(declare_length: bool, tmp_path: Path) -> None:
    """Issue 18 #5: a body without end reached 3.4 GB and a MemoryError; now a streamed per-tile cap."""
    from data_safety_helpers import run_measured

    server = _EndlessTiles(declare_length=declare_length)
    try:
        argv = ["world", "build", "--tiles", server.template, *_TILE_BOX, "--out", str(tmp_path / "w")]
        result = run_measured(argv, tmp_path, timeout_s=120.0)
    finally:
        server.close()
    _refused(result, "max_tile_bytes")
    assert server.requests >= 1, "the tile was asked for"
    assert result.peak_rss_mb < REFUSAL_RSS_MB


@pytest.mark.parametrize(
    ("template", "expected"),
    [
        ("javascript:alert({z}/{x}/{y})", "http:// or https://"),
        ("ftp://127.0.0.1:9/{z}/{x}/{y}.png", "http:// or https://"),
        ("file:///dev/zero?{z}{x}{y}", "--mosaic FILE"),
        ("file:///etc/passwd#{z}{x}{y}", "--mosaic FILE"),
        ("http://127.0.0.1:9/{z}/{x}/{y}.png\r\nHost: evil", "control characters"),
        ("http:///{z}/{x}/{y}", "with a host"),
        ("https://127.0.0.1:9/{z}/{x}/{y}/{q}.png", "unknown placeholders"),
    ],
)
def test_tile_templates_are_checked_before_any_request(
    template: str, expected: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Issue 18 #5: other schemes were retried 5 times (16 s) and ``file:`` read local files."""
    import uasnav.world.builder

    uasnav.world.builder.build_world = REAL_BUILD_WORLD  # type: ignore[attr-defined]
    started = time.monotonic()
    argv = ["world", "build", "--tiles", template, *_TILE_BOX, "--out", str(tmp_path / "w")]
    line = run_cli(argv, capsys, valid_allowed=False)
    assert expected in line
    assert time.monotonic() - started < 5.0, "no retries, no request"
    assert not (tmp_path / "w").exists()


def test_a_tile_redirected_to_a_local_file_is_refused(tmp_path: Path) -> None:
    """Redirects are followed to http(s) only: a tile server cannot send uasnav to ``ftp:`` (or ``file:``)."""
    import threading
    from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

    from uasnav.errors import WorldError
    from uasnav.world.xyz_tiles import FetchSettings, TileFetcher, TileSource

    class Redirect(BaseHTTPRequestHandler):
        def do_GET(self) -> None:
            self.send_response(302)
            self.send_header("Location", "ftp://127.0.0.1:9/etc/passwd")
            self.end_headers()

        def log_message(self, *args: Any) -> None:
            pass

    httpd = ThreadingHTTPServer(("127.0.0.1", 0), Redirect)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    try:
        source = TileSource(url_template=f"http://127.0.0.1:{httpd.server_address[1]}/{{z}}/{{x}}/{{y}}.png")
        with pytest.raises(WorldError, match="not http"):
            TileFetcher(source, FetchSettings(max_retries=0)).tile_bytes(18, 0, 0)
    finally:
        httpd.shutdown()
        httpd.server_close()
