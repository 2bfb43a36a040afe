"""The `ReactiveStepper` facade run by the planner each tick, and the walk bookkeeping it owns."""
