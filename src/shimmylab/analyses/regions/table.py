"""Region codes of a map: the sets of stable attractors a region of the plane can hold.

A :class:`RegionTable` numbers every set of attractors of a model with oscillatory groups
(straight rolling, each group's shimmy, their combinations) and gives each a label and a bit
mask; the default table is that of the 2009 model, whose codes are those of the paper's maps.
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING

import numpy as np

from shimmylab.analyses.simulation import STRAIGHT_ROLLING, UNSETTLED

if TYPE_CHECKING:
    import xarray as xr

UNRESOLVED = "unresolved"


@dataclass(frozen=True)
class Region:
    """One region code of a map.

    Attributes
    ----------
    code
        Integer stored in the map's ``region`` variable.
    label
        Human-readable name.
    attractors
        The stable attractors, as the labels :func:`summarize` gives the motions that
        settle there (``"quasiperiodic or not settled"`` where no equilibrium or orbit is
        stable; ``{"unresolved"}`` for code 0).
    bits
        The attractors as a bit mask: 1 straight rolling, 2 << k shimmy of the model's k-th
        oscillatory group (-1 unresolved).
    """

    code: int
    label: str
    attractors: frozenset[str]
    bits: int


def shimmy_label(group: str) -> str:
    """The attractor label of a stable orbit of a mode group, e.g. ``"<group> shimmy"``."""
    return f"{group} shimmy"


_HOW_MANY = {2: "bistable", 3: "tristable"}


@dataclass(frozen=True)
class RegionTable:
    """The region codes of the maps of a model with the oscillatory ``groups``.

    Codes: 0 unresolved, 1 straight rolling, then each group's shimmy alone, the sets of
    two or more shimmies (by size, in group order), straight rolling with one shimmy, no
    stable attractor (quasiperiodic), straight rolling with two or more shimmies.  For two
    groups these are codes 0-8 in the order of the 2009 paper's maps.
    """

    groups: tuple[str, ...]
    regions: tuple[Region, ...]

    @classmethod
    def of(cls, groups: Sequence[str]) -> RegionTable:
        groups = tuple(groups)
        bit = {g: 2 << k for k, g in enumerate(groups)}
        sets = [c for size in range(1, len(groups) + 1)
                for c in itertools.combinations(groups, size)]

        def make(code: int, with_rest: bool, modes: tuple[str, ...]) -> Region:
            attractors = ({STRAIGHT_ROLLING} if with_rest else set()) | {
                shimmy_label(g) for g in modes}
            bits = (1 if with_rest else 0) + sum(bit[g] for g in modes)
            if not attractors:
                return Region(code, "no stable equilibrium or orbit (quasiperiodic)",
                              frozenset({UNSETTLED}), 0)
            if len(attractors) == 1:
                return Region(code, next(iter(attractors)), frozenset(attractors), bits)
            names = ([STRAIGHT_ROLLING] if with_rest else []) + list(modes)
            how = _HOW_MANY.get(len(names), f"{len(names)} attractors")
            return Region(code, f"{how}: {' + '.join(names)}", frozenset(attractors), bits)

        order = ([(True, ())] + [(False, c) for c in sets]
                 + [(True, c) for c in sets if len(c) == 1] + [(False, ())]
                 + [(True, c) for c in sets if len(c) > 1])
        regions = (Region(0, UNRESOLVED, frozenset({UNRESOLVED}), -1),) + tuple(
            make(k + 1, rest, modes) for k, (rest, modes) in enumerate(order))
        return cls(groups, regions)

    @property
    def mode_bit(self) -> dict[str, int]:
        return {g: 2 << k for k, g in enumerate(self.groups)}

    @property
    def labels(self) -> dict[int, str]:
        return {r.code: r.label for r in self.regions}

    @property
    def code_of_bits(self) -> np.ndarray:
        """Region code by bit mask + 1 (bits = -1 → unresolved)."""
        out = np.zeros((2 << len(self.groups)) + 1, dtype=np.int8)
        for r in self.regions:
            out[r.bits + 1] = r.code
        return out

    def region(self, code: int) -> Region:
        return self.regions[int(code)]

    def of_bits(self, bits: int) -> Region:
        return self.region(int(self.code_of_bits[int(bits) + 1]))


def _default_groups() -> tuple[str, ...]:
    """The oscillatory groups of the default model (the 2009 gear), read from its class."""
    from shimmylab.model.thota2009 import Thota2009

    groups = [s.group for s in Thota2009.states]
    return tuple(g for g in dict.fromkeys(groups) if groups.count(g) >= 2)


DEFAULT_TABLE = RegionTable.of(_default_groups())
"""The region codes of maps of the default model (two oscillatory groups)."""

REGIONS: tuple[Region, ...] = DEFAULT_TABLE.regions
"""Every region code of the default model's maps (see :class:`RegionTable`; a map of any
model lists its own in the attributes of its ``region`` variable and in ``attrs
["groups"]``).  The last code (all three attractors) is not expected for the Thota model
but keeps every attractor set representable."""

TORSIONAL, LATERAL = (shimmy_label(g) for g in DEFAULT_TABLE.groups)
"""The shimmy labels of the default model's two groups."""

REGION_LABELS: Mapping[int, str] = MappingProxyType(DEFAULT_TABLE.labels)


def table_of(ds: xr.Dataset) -> RegionTable:
    """The region table of a map (its ``attrs["groups"]``; the default model's if absent)."""
    groups = ds.attrs.get("groups")
    return RegionTable.of(json.loads(groups)) if groups else DEFAULT_TABLE


def attractor_set(bits: int, table: RegionTable = DEFAULT_TABLE) -> frozenset[str]:
    """The attractor labels of a bit mask (1 straight rolling, 2 << k shimmy of the k-th
    group of ``table``; -1 unresolved)."""
    return table.of_bits(bits).attractors
