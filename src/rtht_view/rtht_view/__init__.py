"""Live view of a running hybrid test: the Foxglove WebSocket protocol, steering and abort."""
