"""rosbag2/MCAP tooling: record, read, replay, evaluate offline and plot.

Every bag here is a standard rosbag2 bag: a folder with ``metadata.yaml`` (version 9) and one
``<folder>_0.mcap`` file (profile ``ros2``, ``ros2msg`` schemas, ``cdr`` messages, each channel
carrying its publishers' offered QoS), so ``ros2 bag info/play``, Foxglove and the ``mcap`` CLI
read ours and ours read theirs.

Modules (nothing is imported here, so ``import loom_avoid_ros.bag.record`` stays light):

* :mod:`.record` -- :class:`~.record.BagWriter` and the recorder node's defaults;
* :mod:`.read` -- :func:`~.read.open_bag`: reading, recovery of bags that were not closed;
* :mod:`.data` -- the loop's topics as numpy arrays, and the run's parameters;
* :mod:`.evaluate` -- the offline re-run of perception and avoidance on recorded poses;
* :mod:`.plot` -- the paper-style figures;
* :mod:`.replay` -- publishing a bag over ROS with its timing (rclpy);
* :mod:`.commands` -- the ``replay``, ``evaluate``, ``plot`` and ``info`` commands.

The run's parameters travel inside the bag: the recorder embeds the demo's ROS params file (and
the scenario file it names) in ``metadata.yaml`` ``custom_data`` and, so that a bag whose
recorder was killed keeps them, in an MCAP metadata record written when recording starts.
"""

__all__: list[str] = []
