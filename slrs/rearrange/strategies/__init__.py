"""The search strategies, one module each (`SearchStrategy` subclasses, listed in slrs.rearrange.registry).

- `random`: LRS's depth-first tree search with random perturbations (the baseline);
- `spite`: the same search, its perturbations' object and buffer chosen with SPITE;
- `buffers`: a best-first search in which a buffer move is an action like moving to a goal;
- `staged`: task plans for dense shelves (slrs.rearrange.direct, slrs.rearrange.staged) made into branches and
  validated lazily.
"""
