"""The symbolic QuARC world: state, predicates, one spec per skill (preconditions with feedback,
the course of an execution, its symbolic effect), the goal and the judge."""
