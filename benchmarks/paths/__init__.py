"""Closed paths, the held-out study's pieces that learn nothing: the path distribution and test
sets (:mod:`.closed`), following a path (:mod:`.continuation`), the path env (:mod:`.path_env`),
batch scoring (:mod:`.batch`), the residual chart (:mod:`.chart`), the per-path planner
(:mod:`.planner`) and the amortised models of its labels (:mod:`.amortized`)."""
