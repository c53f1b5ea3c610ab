"""The node kit: what every node of the graph is made of (no observer dependencies: no mcap, no foxglove)."""
