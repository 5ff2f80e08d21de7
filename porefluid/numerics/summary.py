"""The summary of a run: one type whose fields carry their unit and meaning.

The solver fills it, the HDF5 writer stores each field with its ``units`` and
``description``, and the sweep and comparison tables take their columns from it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field


def _quantity(units: str, description: str):
    return field(metadata={"units": units, "description": description})


@dataclass(frozen=True)
class Summary:
    """What a run gave, in a few numbers (SI units)."""

    max_penetration: float = _quantity("m", "largest penetration delta of the sphere's tip")
    max_deceleration: float = _quantity("m/s^2", "largest deceleration -d2(delta)/dt2 (nan for prescribed motion)")
    stop_time: float = _quantity("s", "time at which the speed fell below output.stop_speed_fraction * V, or the "
                                      "tip reached the container's bottom (nan: did not stop)")
    peak_pressure: float = _quantity("Pa", "signed extreme of the excess pore pressure over the field and the run")
    min_pressure: float = _quantity("Pa", "lowest excess pore pressure over the field and the run")
    max_pressure: float = _quantity("Pa", "highest excess pore pressure over the field and the run")
    peak_contact_pressure: float = _quantity("Pa", "signed extreme of the contact-averaged pore pressure")
    final_speed: float = _quantity("m/s", "sphere speed at the end of the run")
    final_time: float = _quantity("s", "time of the last step")
    stop_reason: str = _quantity("1", "why the run ended: stopped (the speed rule), bottom (the container's "
                                      "bottom), end_time or max_steps")

    def as_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)

    # A read-only mapping of its fields, too: summary["max_penetration"].
    def __getitem__(self, name: str) -> float:
        if name not in _FIELDS:
            raise KeyError(name)
        return getattr(self, name)

    def keys(self):
        return self.names()

    def items(self):
        return self.as_dict().items()

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def units(cls, name: str) -> str:
        return _FIELDS[name].metadata["units"]

    @classmethod
    def description(cls, name: str) -> str:
        return _FIELDS[name].metadata["description"]

    @classmethod
    def from_mapping(cls, values) -> "Summary":
        """A summary from stored values; a field an older file lacks is nan (or "" for text)."""
        return cls(**{name: (str(values.get(name, "")) if _FIELDS[name].type in (str, "str")
                             else float(values.get(name, math.nan))) for name in cls.names()})


_FIELDS = {f.name: f for f in dataclasses.fields(Summary)}
