"""
Plants the controller runs against (ROS-free).

Every plant has ``step(u, dt) -> y``: apply the input u (V) for dt seconds (zero-order hold)
and return the output (m) at the end of the interval.
"""

from .linear import FirstOrderPlant

__all__ = ['FirstOrderPlant']
