"""The landmark grid of the paper's UASNAV environment.

Conventions (stable, documented in docs/architecture.md):

* ``row`` 0 is the northernmost row, ``col`` 0 the westernmost column (as a north-up image).
* ``index = row * cols + col``; ``id = f"r{row}c{col}"``.
* Landmark centres are cell centres of a ``cols x rows`` grid with the given spacings, centred
  on ``center_enu_m`` (the world's ENU origin by default). The paper's default: 10 x 10, 40 m
  east-west and 30 m north-south spacing over a 400 m x 300 m block.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from enum import Enum

from uasnav.errors import ConfigError


class Direction(Enum):
    """Moves between neighbouring landmarks: (d_row, d_col). North is up (row - 1)."""

    NORTH = (-1, 0)
    SOUTH = (1, 0)
    EAST = (0, 1)
    WEST = (0, -1)
    NORTH_EAST = (-1, 1)
    NORTH_WEST = (-1, -1)
    SOUTH_EAST = (1, 1)
    SOUTH_WEST = (1, -1)

    @property
    def d_row(self) -> int:
        return self.value[0]

    @property
    def d_col(self) -> int:
        return self.value[1]


#: The paper's four actions for a north-oriented vehicle: forward, backward, right, left.
CARDINAL_DIRECTIONS: tuple[Direction, ...] = (
    Direction.NORTH,
    Direction.SOUTH,
    Direction.EAST,
    Direction.WEST,
)
#: Eight actions: the four above, then the diagonals.
ALL_DIRECTIONS: tuple[Direction, ...] = (
    *CARDINAL_DIRECTIONS,
    Direction.NORTH_EAST,
    Direction.NORTH_WEST,
    Direction.SOUTH_EAST,
    Direction.SOUTH_WEST,
)

#: The one landmark-id format, ``r<row>c<col>`` (mission files are checked against it too).
LANDMARK_ID_PATTERN = re.compile(r"^r(\d+)c(\d+)$")
LANDMARK_ID_FORM = "'r<row>c<col>'"


def landmark_id(row: int, col: int) -> str:
    """The id of the landmark at ``row``, ``col``: ``r3c7``."""
    return f"r{row}c{col}"


def parse_landmark_id(text: str) -> tuple[int, int] | None:
    """``(row, col)`` of a landmark id, or None when ``text`` is not of the form ``r<row>c<col>``."""
    match = LANDMARK_ID_PATTERN.match(text)
    return None if match is None else (int(match.group(1)), int(match.group(2)))


@dataclass(frozen=True)
class Landmark:
    index: int
    row: int
    col: int
    center_east_m: float
    center_north_m: float

    @property
    def id(self) -> str:
        return landmark_id(self.row, self.col)

    @property
    def center_enu_m(self) -> tuple[float, float]:
        return (self.center_east_m, self.center_north_m)


@dataclass(frozen=True)
class LandmarkGrid:
    rows: int = 10
    cols: int = 10
    spacing_east_m: float = 40.0
    spacing_north_m: float = 30.0
    center_east_m: float = 0.0
    center_north_m: float = 0.0

    def __post_init__(self) -> None:
        for name in ("rows", "cols"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ConfigError(f"grid {name} must be a positive integer, got {value!r}")
        for name in ("spacing_east_m", "spacing_north_m"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ConfigError(f"grid {name} must be a positive number of metres, got {value!r}")

    @property
    def size(self) -> int:
        return self.rows * self.cols

    @property
    def extent_m(self) -> tuple[float, float]:
        """(width east-west, height north-south) of the area the grid's cells cover."""
        return (self.cols * self.spacing_east_m, self.rows * self.spacing_north_m)

    def landmark(self, key: int | str) -> Landmark:
        """Landmark by index (int) or id (``"r3c7"``); a ConfigError names bad keys."""
        if isinstance(key, str):
            parsed = parse_landmark_id(key)
            if parsed is None:
                if key.isdigit():
                    return self.landmark(int(key))
                raise ConfigError(f"landmark id {key!r} is not of the form {LANDMARK_ID_FORM} (e.g. 'r0c0')")
            row, col = parsed
            if not (0 <= row < self.rows and 0 <= col < self.cols):
                raise ConfigError(
                    f"landmark {key!r} is outside the {self.rows} x {self.cols} grid "
                    f"(rows 0..{self.rows - 1}, cols 0..{self.cols - 1})"
                )
            return self._make(row, col)
        if isinstance(key, bool) or not isinstance(key, int) or not (0 <= key < self.size):
            raise ConfigError(f"landmark index {key!r} is outside 0..{self.size - 1}")
        return self._make(key // self.cols, key % self.cols)

    def _make(self, row: int, col: int) -> Landmark:
        east = self.center_east_m + (col - (self.cols - 1) / 2.0) * self.spacing_east_m
        north = self.center_north_m + ((self.rows - 1) / 2.0 - row) * self.spacing_north_m
        return Landmark(
            index=row * self.cols + col, row=row, col=col, center_east_m=east, center_north_m=north
        )

    @property
    def landmarks(self) -> tuple[Landmark, ...]:
        return tuple(self._make(r, c) for r in range(self.rows) for c in range(self.cols))

    def contains(self, row: int, col: int) -> bool:
        return 0 <= row < self.rows and 0 <= col < self.cols

    def neighbour(self, landmark: Landmark | int | str, direction: Direction) -> Landmark | None:
        """The landmark one step away, or None when the move would leave the grid."""
        lm = landmark if isinstance(landmark, Landmark) else self.landmark(landmark)
        row, col = lm.row + direction.d_row, lm.col + direction.d_col
        return self._make(row, col) if self.contains(row, col) else None

    def neighbours(
        self, landmark: Landmark | int | str, directions: tuple[Direction, ...] = CARDINAL_DIRECTIONS
    ) -> dict[Direction, Landmark]:
        result = {}
        for direction in directions:
            other = self.neighbour(landmark, direction)
            if other is not None:
                result[direction] = other
        return result

    def nearest(self, east_m: float, north_m: float) -> Landmark:
        """The landmark whose cell contains (or is closest to) an ENU point."""
        col = round((east_m - self.center_east_m) / self.spacing_east_m + (self.cols - 1) / 2.0)
        row = round((self.rows - 1) / 2.0 - (north_m - self.center_north_m) / self.spacing_north_m)
        return self._make(min(max(row, 0), self.rows - 1), min(max(col, 0), self.cols - 1))

    def step_length_m(self, direction: Direction) -> float:
        return math.hypot(direction.d_col * self.spacing_east_m, direction.d_row * self.spacing_north_m)


__all__ = [
    "ALL_DIRECTIONS",
    "CARDINAL_DIRECTIONS",
    "LANDMARK_ID_FORM",
    "LANDMARK_ID_PATTERN",
    "Direction",
    "Landmark",
    "LandmarkGrid",
    "landmark_id",
    "parse_landmark_id",
]
