"""Readers and writers at the edges: tour folders, CARMEN logs, ROS bags, maps, trajectories."""
