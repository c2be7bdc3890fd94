"""
What the Laguerre model takes as its input: the voltage, or the signed squared voltage.

The paper is ambiguous. Section 2.1 models the wire as a Wiener system whose input is the
squared voltage (Joule heating is V^2 / R), while the controller of eq. 21 is applied as a
voltage bounded to 0..3 V and Table 1 was tuned that way. The choice changes what the
identifier sees, so it is an explicit option everywhere a model input is formed:

``VOLTAGE`` (the default)
    The model input is the voltage V. Eq. 21 then yields the voltage directly. Default because
    the paper's controller output, its saturation and its tuning (Table 1) are in volts.
``SQUARED``
    The model input is ``m = sign(V) V^2`` (V^2 for one wire; the sign keeps the antagonistic
    command's direction). Eq. 21 yields m, and the voltage is ``sign(m) sqrt(|m|)``. The map is
    monotonic, so saturating m to the image of [u_min, u_max] is the same as saturating V.
"""

from __future__ import annotations

import enum
import math


class ModelInput(enum.Enum):
    """The quantity the Laguerre model is driven by."""

    VOLTAGE = 'voltage'
    SQUARED = 'squared'

    @classmethod
    def parse(cls, value: 'ModelInput | str') -> 'ModelInput':
        """Return the ModelInput named by value ('voltage' or 'squared')."""
        if isinstance(value, cls):
            return value
        try:
            return cls(str(value).strip().lower())
        except ValueError:
            names = ', '.join(repr(m.value) for m in cls)
            raise ValueError(f'model input must be one of {names}, got {value!r}') from None

    def to_model(self, voltage: float) -> float:
        """Map an applied voltage (V) to the model input."""
        if self is ModelInput.VOLTAGE:
            return voltage
        return math.copysign(voltage * voltage, voltage)

    def to_voltage(self, model_value: float) -> float:
        """Map a model input back to the voltage (V) that produces it."""
        if self is ModelInput.VOLTAGE:
            return model_value
        return math.copysign(math.sqrt(abs(model_value)), model_value)
