"""The symbolic QuARC world: state, predicates, skill preconditions and effects, and the judge."""
