import pytest

from uasnav.errors import ConfigError
from uasnav.world.grid import ALL_DIRECTIONS, Direction, LandmarkGrid


def test_paper_grid_geometry() -> None:
    grid = LandmarkGrid()
    assert grid.size == 100 and grid.extent_m == (400.0, 300.0)
    first, last = grid.landmark(0), grid.landmark(99)
    assert (first.id, first.center_enu_m) == ("r0c0", (-180.0, 135.0))
    assert (last.id, last.center_enu_m) == ("r9c9", (180.0, -135.0))
    assert grid.landmark("r3c7").index == 37


def test_neighbours_and_edges() -> None:
    grid = LandmarkGrid()
    assert grid.neighbour("r0c0", Direction.NORTH) is None
    assert grid.neighbour("r0c0", Direction.EAST).id == "r0c1"
    assert grid.neighbour("r0c0", Direction.SOUTH_EAST).id == "r1c1"
    assert len(grid.neighbours("r5c5", ALL_DIRECTIONS)) == 8
    assert len(grid.neighbours("r0c0")) == 2
    assert grid.step_length_m(Direction.NORTH_EAST) == pytest.approx(50.0)


def test_nearest_is_inverse_of_centres() -> None:
    grid = LandmarkGrid(rows=3, cols=4, spacing_east_m=10, spacing_north_m=20)
    for lm in grid.landmarks:
        assert grid.nearest(lm.center_east_m + 4.0, lm.center_north_m - 9.0) == lm


@pytest.mark.parametrize("key", ["r10c0", "x1", 100, -1])
def test_bad_landmark_keys(key: object) -> None:
    with pytest.raises(ConfigError):
        LandmarkGrid().landmark(key)  # type: ignore[arg-type]


def test_bad_grid() -> None:
    with pytest.raises(ConfigError, match="rows"):
        LandmarkGrid(rows=0)
    with pytest.raises(ConfigError, match="spacing_east_m"):
        LandmarkGrid(spacing_east_m=-1.0)
