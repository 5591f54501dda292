"""Distance-free collision avoidance for unicycle robots (loom, LOS angle and LOS rate).

The package has three layers:

* :mod:`loom_avoid_ros.core` -- pure numpy mathematics, importable without rclpy;
* :mod:`loom_avoid_ros.nodes` -- thin rclpy adapters, one module per executable;
* :mod:`loom_avoid_ros.bag` -- rosbag2/MCAP recording, reading, replay and evaluation.
"""

__all__ = ['__version__']

__version__ = '0.1.0'
