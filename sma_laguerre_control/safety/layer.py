"""
The safety layer between the controller's command and the wires (ROS-free, stdlib only).

Every voltage the plant applies goes through ``SafetyLayer.apply``, whatever computed it, so
that the wire's safety does not depend on the controller being right. Per wire, in order:

- **disarmed**: 0 V on every wire. The state at start unless told otherwise (``armed``): a
  real wire must not heat before someone arms it. ``arm()`` is refused while a trip holds.
- **over-temperature**: when the estimated temperature (``thermal``) would reach
  ``temperature_limit`` by the end of the next period (at the rise of the last one), 0 V on
  that wire until it has fallen below ``temperature_limit - temperature_hysteresis``.
- **energy per window**: when the electrical energy into the wire over the last
  ``energy_window`` seconds (a sliding window) reaches ``energy_limit``, 0 V on that wire
  until it has fallen to half of it. A limit on the mean power that holds even if the thermal
  model is wrong (a wire in an enclosure, a wrong convection coefficient).
- **voltage limit**: a command above ``voltage_limit`` is applied as ``voltage_limit``; one
  that is not a number, or negative, as 0 V (counted, not a trip).

Every trip has a reason (``reasons``, ``last_trip``), is counted, and is an ``Event`` (as is
its end) in ``events``, which the node logs once each. In normal operation a command passes
unchanged, to the bit. ``apply`` allocates no list or array (1 kHz).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
import math
from typing import NamedTuple

from .thermal import ThermalEstimate, ThermalModel

ENERGY_RELEASE = 0.5
"""An energy trip ends when the window holds this share of ``energy_limit`` or less."""

EVENTS = 64
"""Events kept (the latest; ``event_count`` counts them all)."""


@dataclass(frozen=True)
class SafetyLimits:
    """
    The limits of the safety layer (the plant node's parameters of the same names).

    The defaults suit the shipped rigs (the 21 cm, 200 um wire of rigs A and B, still air,
    25 degC; docs/safety.md): 100 degC is 7 K above Af (93 degC: full contraction, more heat
    only ages the wire), 10 K above the highest estimate under the demo's protocol (89.7 degC;
    the true peak is 85 to 87 degC), and 6 to 8 K below where 3 V settles (106 to 108 degC),
    so that a runaway command trips within 9 s. 18 J per 20 s is the mean power (0.9 W) that
    holds the wire at 100 degC in still air: the demo's protocol puts at most 13.3 J into a
    wire in any 20 s, 3 V for ever 20.4 J (the over-temperature trip then keeps it below
    17.5 J: the energy limit is the backstop for a wrong thermal model).
    """

    temperature_limit: float = 100.0
    """Estimated temperature that cuts the voltage, degC."""
    temperature_hysteresis: float = 10.0
    """The voltage comes back below temperature_limit minus this, K."""
    energy_limit: float = 18.0
    """Electrical energy into one wire per window that cuts its voltage, J."""
    energy_window: float = 20.0
    """The sliding window of energy_limit, s."""
    voltage_limit: float = 3.0
    """Highest voltage applied to a wire, V."""

    def check(self, ambient: float | None = None) -> None:
        """Raise ValueError with the reason if the limits are not usable (at ``ambient``)."""
        for name in ('temperature_limit', 'temperature_hysteresis', 'energy_limit',
                     'energy_window', 'voltage_limit'):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f'{name} must be a finite number, got {value!r}')
        for name in ('temperature_hysteresis', 'energy_limit', 'energy_window'):
            if getattr(self, name) <= 0.0:
                raise ValueError(f'{name} must be positive, got {getattr(self, name)!r}')
        if self.voltage_limit < 0.0:
            raise ValueError(f'voltage_limit must be >= 0 V, got {self.voltage_limit!r}')
        if ambient is not None and not ambient < self.release_temperature:
            raise ValueError(
                f'the ambient temperature ({ambient:g} degC) must lie below temperature_limit - '
                f'temperature_hysteresis ({self.release_temperature:g} degC): else a wire '
                'that tripped could never cool enough to come back')

    @property
    def release_temperature(self) -> float:
        """Return the temperature below which an over-temperature trip ends, degC."""
        return self.temperature_limit - self.temperature_hysteresis


class Event(NamedTuple):
    """A trip, or its end, on one wire."""

    time: float
    """When it takes effect, s: the start of the period it changes (the layer's ``time``)."""
    channel: str
    kind: str
    """'over-temperature' or 'energy'."""
    tripped: bool
    """True: the trip began; False: it ended (the wire may take a voltage again)."""
    reason: str


class EnergyWindow:
    """
    The energy in a sliding window of time, kept in bins (no allocation per sample).

    ``add(energy, dt)`` adds the energy of a period of dt and returns the energy of the last
    ``window`` seconds and up to one bin (window / bins) more at its old end: ``bins`` full
    bins and the one being filled, so that the window never holds less than it should.
    """

    def __init__(self, window: float, bins: int = 100) -> None:
        if not 0.0 < window < math.inf:
            raise ValueError(f'window must be a positive number of seconds, got {window!r}')
        if bins < 1:
            raise ValueError(f'bins must be at least 1, got {bins!r}')
        self.window = float(window)
        self._width = self.window / bins
        self._bins = [0.0] * (bins + 1)
        self._index = 0
        self._elapsed = 0.0
        self.total = 0.0
        """The energy in the window, J."""

    def reset(self) -> None:
        """Empty the window."""
        for i in range(len(self._bins)):
            self._bins[i] = 0.0
        self._index = 0
        self._elapsed = 0.0
        self.total = 0.0

    def add(self, energy: float, dt: float) -> float:
        """Add the energy (J) of a period of dt seconds; return the energy in the window."""
        bins = self._bins
        count = len(bins)
        if dt >= self.window:  # the period covers the window: only its own energy is in it
            self.reset()
        self._elapsed += dt
        while self._elapsed >= self._width:  # at most ``count`` times: dt < window
            self._elapsed -= self._width
            self._index += 1
            if self._index == count:
                self._index = 0
                self.total = sum(bins)  # once per window: no drift from the subtractions
            self.total -= bins[self._index]
            bins[self._index] = 0.0
        bins[self._index] += energy
        self.total += energy
        if self.total < 0.0:
            self.total = 0.0  # rounding of the subtractions
        return self.total


class SafetyLayer:
    """
    The wires' protection (module docstring): commands in, safe voltages out.

    Parameters
    ----------
    model:
        The thermal model of the wires (``ThermalModel.of_wire``): one for wires all alike,
        or one per wire (a hand whose fingers differ).
    limits:
        The limits (checked here: ValueError).
    channels:
        The name of each wire, in the order of the voltages ('wire'; 'left', 'right').
    ambient:
        The ambient temperature, degC (``ambient`` may change it later).
    air_speed:
        The stated air speed at the wires, m/s (0: still air).
    armed:
        Start armed (the commands reach the wires at once); False: 0 V until ``arm()``.

    """

    def __init__(self, model: ThermalModel | Sequence[ThermalModel], limits: SafetyLimits,
                 channels: Sequence[str], ambient: float, air_speed: float = 0.0,
                 armed: bool = False) -> None:
        if not channels:
            raise ValueError('a safety layer needs at least one channel')
        limits.check(ambient)
        self.names = tuple(channels)
        n = len(self.names)
        models = [model] * n if isinstance(model, ThermalModel) else list(model)
        if len(models) != n:
            raise ValueError(f'{n} wire(s) and {len(models)} thermal model(s): give one, or '
                             'one per wire')
        self.models = models
        """The thermal model of each wire."""
        self.model = models[0]
        """The first wire's thermal model (all of them, for wires alike)."""
        self.limits = limits
        self.estimates = [ThermalEstimate(m, ambient, air_speed) for m in models]
        self.windows = [EnergyWindow(limits.energy_window) for _ in range(n)]
        self.armed = bool(armed)
        self.hot = [False] * n
        """Per wire: an over-temperature trip holds."""
        self.spent = [False] * n
        """Per wire: an energy trip holds."""
        self.reasons = [''] * n
        """Per wire: why it is held at 0 V ('' while it is not)."""
        self.power = [0.0] * n
        """Per wire: the power over the last period, W."""
        self.resistance = [math.nan] * n
        """Per wire: V / I - R_lead over the last period, ohm (nan: not measured)."""
        self.trips = 0
        self.over_temperature_trips = 0
        self.energy_trips = 0
        self.limited = 0
        """Commands changed by the voltage limit (above it, negative or not a number)."""
        self.last_trip = ''
        self.time = 0.0
        """The sum of the dt of the calls so far, s: the start of the next period."""
        self.events: deque[Event] = deque(maxlen=EVENTS)
        self.event_count = 0
        self._holding = {'over-temperature': [''] * n, 'energy': [''] * n}
        self._out = [0.0] * n
        self._release_energy = ENERGY_RELEASE * limits.energy_limit

    # State ---------------------------------------------------------------------------------
    @property
    def channels(self) -> int:
        """Return the number of wires."""
        return len(self.names)

    @property
    def tripped(self) -> bool:
        """Return True while any trip holds a wire at 0 V."""
        return True in self.hot or True in self.spent

    @property
    def reason(self) -> str:
        """Return why wires are held at 0 V by trips ('' if none)."""
        return '; '.join(r for r in self.reasons if r)

    @property
    def temperatures(self) -> list[float]:
        """Return the estimated temperature of each wire, degC."""
        return [e.temperature for e in self.estimates]

    @property
    def energies(self) -> list[float]:
        """Return the energy of each wire over the last window, J."""
        return [w.total for w in self.windows]

    @property
    def ambient(self) -> float:
        """Return the ambient temperature of the estimates, degC."""
        return self.estimates[0].ambient

    @ambient.setter
    def ambient(self, value: float) -> None:
        self.limits.check(value)
        for estimate in self.estimates:
            estimate.ambient = value

    @property
    def air_speed(self) -> float:
        """Return the stated air speed of the estimates, m/s."""
        return self.estimates[0].air_speed

    @air_speed.setter
    def air_speed(self, value: float) -> None:
        for estimate in self.estimates:
            estimate.air_speed = value

    def arm(self) -> tuple[bool, str]:
        """Arm: the commands reach the wires; refused (False, why) while a trip holds."""
        if self.armed:
            held = f'; 0 V while a trip holds: {self.reason}' if self.tripped else ''
            return True, 'armed (it already was)' + held
        if self.tripped:
            return False, f'refused while a trip holds ({self.reason}); still disarmed'
        self.armed = True
        return True, 'armed: the commands reach the wires'

    def disarm(self) -> str:
        """Disarm: 0 V on every wire until ``arm()``; return the state."""
        was = self.armed
        self.armed = False
        return 'disarmed: 0 V on every wire' + ('' if was else ' (it already was)')

    # The sample path -----------------------------------------------------------------------
    def apply(self, commands: Sequence[float], dt: float,
              voltages: Sequence[float] | None = None,
              currents: Sequence[float] | None = None) -> list[float]:
        """
        Return the voltages to apply over the next period, for the commanded ones.

        First the estimates and energy windows advance over the period that has just ended
        (dt seconds), at what was measured over it: ``voltages`` across each wire and its
        leads (None: the voltages this layer returned last, as a supply that applies them
        exactly) and ``currents`` (None, or nan for a wire: not measured; the power then comes
        from the voltage alone). Then the trips are judged, and the commands pass, limited.
        ``advance`` then ``limit``, in one call.

        The list returned is the layer's own, overwritten by the next call.
        """
        if len(commands) != len(self._out):
            raise ValueError(f'{len(self._out)} command(s) expected (one per wire), got '
                             f'{len(commands)}')
        self.advance(dt, voltages, currents)
        return self.limit(commands)

    def advance(self, dt: float, voltages: Sequence[float] | None = None,
                currents: Sequence[float] | None = None) -> None:
        """
        Advance the estimates and energy windows over a period that has ended; judge the trips.

        ``voltages`` and ``currents`` as in ``apply``. A device that keeps its own time (the
        serial backend) calls this for each sample it reports, and ``limit`` for each answer.
        """
        if not 0.0 < dt < math.inf:
            raise ValueError(f'dt must be a positive number of seconds, got {dt!r}')
        out = self._out
        limits = self.limits
        models = self.models
        for i in range(len(out)):
            model = models[i]
            v = out[i] if voltages is None else voltages[i]
            if not math.isfinite(v):
                v = out[i]  # a bad voltage reading: what was applied
            current = math.nan if currents is None else currents[i]
            power = model.power(v, current)
            self.power[i] = power
            self.resistance[i] = model.resistance(v, current)
            before = self.estimates[i].temperature
            temperature = self.estimates[i].step(power, dt)
            # judged at the end of the period about to be applied, at the last period's rise
            ahead = temperature + (temperature - before if temperature > before else 0.0)
            energy = self.windows[i].add(power * dt, dt)
            if self.hot[i]:
                if temperature < limits.release_temperature:
                    self._end(i, 'over-temperature',
                              f'estimated {temperature:.1f} degC, below '
                              f'{limits.release_temperature:g} degC')
            elif ahead >= limits.temperature_limit:
                self._trip(i, 'over-temperature',
                           f'estimated temperature {temperature:.1f} degC reaches the limit '
                           f'{limits.temperature_limit:g} degC (0 V until below '
                           f'{limits.release_temperature:g} degC)')
            if self.spent[i]:
                if energy <= self._release_energy:
                    self._end(i, 'energy', f'{energy:.2f} J in the last '
                              f'{limits.energy_window:g} s')
            elif energy >= limits.energy_limit:
                self._trip(i, 'energy',
                           f'{energy:.2f} J in the last {limits.energy_window:g} s reached the '
                           f'limit {limits.energy_limit:g} J (0 V until '
                           f'{self._release_energy:g} J)')
        self.time += dt

    def limit(self, commands: Sequence[float]) -> list[float]:
        """
        Return the voltages to apply for the commanded ones, under the trips judged so far.

        The list returned is the layer's own, overwritten by the next call.
        """
        out = self._out
        n = len(out)
        if len(commands) != n:
            raise ValueError(f'{n} command(s) expected (one per wire), got {len(commands)}')
        armed = self.armed
        v_max = self.limits.voltage_limit
        for i in range(n):
            command = commands[i]
            if not armed or self.hot[i] or self.spent[i]:
                out[i] = 0.0
            elif command > v_max:
                out[i] = v_max
                self.limited += 1
            elif command >= 0.0:
                out[i] = command  # unchanged, to the bit
            else:  # negative, or not a number
                out[i] = 0.0
                self.limited += 1
        return out

    def _trip(self, i: int, kind: str, why: str) -> None:
        if kind == 'over-temperature':
            self.hot[i] = True
            self.over_temperature_trips += 1
        else:
            self.spent[i] = True
            self.energy_trips += 1
        reason = f'{self.names[i]}: {why}'
        self.trips += 1
        self.last_trip = reason
        self._holding[kind][i] = reason
        self._update_reason(i)
        self._event(i, kind, True, reason)

    def _end(self, i: int, kind: str, why: str) -> None:
        (self.hot if kind == 'over-temperature' else self.spent)[i] = False
        self._holding[kind][i] = ''
        self._update_reason(i)
        self._event(i, kind, False, f'{self.names[i]}: {kind} trip ended: {why}')

    def _update_reason(self, i: int) -> None:
        held = [self._holding[kind][i] for kind in ('over-temperature', 'energy')]
        self.reasons[i] = '; '.join(r for r in held if r)

    def _event(self, i: int, kind: str, tripped: bool, reason: str) -> None:
        self.events.append(Event(self.time, self.names[i], kind, tripped, reason))
        self.event_count += 1
