"""Starts the multiamc node graph (the orchestrator), records it to a rosbag2 bag, reports the run."""
