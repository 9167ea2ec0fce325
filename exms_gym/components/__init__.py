"""Component models of the series HEV, one module each, vectorized over numpy arrays.

Conventions (docs/modelling.md §1): SI inside (W, J, K, s, rad/s, N m, A, V, C); exergy transfers
leaving a component and exergy destruction are negative, as in the paper.
"""
