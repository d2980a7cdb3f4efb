"""Tasks beyond finite-horizon reach-avoid: safety, reachability, infinite horizon (interval
iteration), temporal tasks (LTLf / DFA) on the product of the abstraction and an automaton."""
