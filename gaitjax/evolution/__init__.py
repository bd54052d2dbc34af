"""The evolution engine and its parts: the generational step, selection, the GA's
coordination, the sine and GP representation families, and the algorithm registry."""
