"""
Laguerre-based adaptive predictive control of Shape Memory Alloy actuators.

The core (this package without ``nodes``) is ROS-free and needs only numpy:

``laguerre``
    The Laguerre network (eqs. 4-10) and its state filter.
``identification``
    DF-RLS (eqs. 11-14) and exponential-forgetting RLS.
``control``
    The predictive law (eqs. 15-21), saturated and guarded.
``model_input``
    Whether the model input is the voltage or the signed squared voltage.
``loop``
    The offline closed loop that wires the three against any plant.
``plant``
    Plants to run against.

``nodes`` holds the rclpy nodes; importing the core never imports rclpy.
"""

__version__ = '0.2.0'
