"""``dock design``: springs, lock ratings, MR dampers and controller chosen together for
the probability of a capture over an approach envelope (config, candidates, NSGA-II
search, held-out verification, report)."""
