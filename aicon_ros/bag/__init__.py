"""rosbag2 (v9, MCAP) bags for aicon_ros: record, play, info, repair, export.

Writing goes through `rosbags`, raw MCAP reading through `mcap`; no hand-written encoders.
Only `recorder` and `player` import rclpy.
"""
