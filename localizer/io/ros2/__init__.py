"""ROS 2 interop: rosbag2 files written and read with ``rosbags`` (no ROS install).

``conventions`` holds the frames, topics, clock and QoS that our bags use (docs/ros2.md).
"""
