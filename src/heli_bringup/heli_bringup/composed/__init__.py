"""Composition: each graph's loop nodes in one process (``heli run ... --composed``)."""
