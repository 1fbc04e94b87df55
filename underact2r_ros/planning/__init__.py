"""Planning: rollouts, the multi-leg planner, the goal policy."""
