"""muscle_ros: real-time muscle deformation driven by a joint stream.

``muscle_ros.model`` is the pure core (numpy, scipy); ``muscle_ros.ros`` the
ROS 2 node and message encoding; ``muscle_ros.io`` file adapters.
"""
__version__ = "0.1.0"
