"""Self-supervised reliability references (pure numpy): sigma(d), reference depth D*, targets R*.

- ``sigma``: the range-scaled D435 depth-noise model sigma(d) used by targets and tolerances
- ``multiview``: pose-aligned multi-view reference depth (the paper's Section III.C)
- ``temporal``: the temporal-filter-only reference (the Table IV ablation)
- ``targets``: soft (Eq. 1) and binary reliability targets
- ``stress``: the persistent-artifact survival test of Section III.C
"""
