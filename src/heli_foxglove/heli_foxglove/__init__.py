"""The live view: the graph on Foxglove's WebSocket protocol."""
