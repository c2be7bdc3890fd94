"""A float attribute that refuses values outside its range: the disturbance inputs."""

from __future__ import annotations

from typing import Any, overload


class Bounded:
    """
    A data descriptor: a float kept in ``storage`` on the instance, refused outside [low, high].

    Setting a value outside the range (or NaN) raises ValueError naming ``label`` and the
    range; the value is stored as a float under ``storage``, where per-sample code reads it
    without the descriptor's call.
    """

    def __init__(self, storage: str, low: float, high: float, label: str, unit: str,
                 doc: str) -> None:
        self.storage = storage
        self.low = low
        self.high = high
        self.label = label
        self.unit = unit
        self.__doc__ = doc

    @overload
    def __get__(self, instance: None, owner: Any = None) -> Bounded: ...

    @overload
    def __get__(self, instance: object, owner: Any = None) -> float: ...

    def __get__(self, instance: object | None, owner: Any = None) -> Bounded | float:
        """Return the value (the descriptor itself on the class)."""
        if instance is None:
            return self
        value: float = getattr(instance, self.storage)
        return value

    def __set__(self, instance: object, value: float) -> None:
        """Store ``value`` as a float; refuse it outside the range with ValueError."""
        if not self.low <= value <= self.high:  # NaN fails both comparisons
            raise ValueError(f'{self.label} must lie in [{self.low:g}, {self.high:g}] '
                             f'{self.unit}, got {value!r}')
        setattr(instance, self.storage, float(value))
