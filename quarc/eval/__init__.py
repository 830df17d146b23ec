"""Running planners closed loop on tasks, replaying plans, and recording results."""
