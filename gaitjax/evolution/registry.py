"""The grid of Table 1: {GP, sine} x {co-evolution, composite, none}, by name only.

A leaf module (it imports nothing of gaitjax), so that the config can check an
``--algo`` key and the algorithms can read the config without an import cycle.
``gaitjax.algorithms`` builds each cell's algorithm.
"""

from __future__ import annotations

FAMILIES = ("gp", "sine")
DECOMPOSITIONS = ("coevolution", "composite", "none")

#: ``--algo`` key -> (family, decomposition); "none" keys are the bare family name.
ALGORITHMS: dict[str, tuple[str, str]] = {
    (family if decomposition == "none" else f"{family}_{decomposition}"): (family, decomposition)
    for family in FAMILIES
    for decomposition in DECOMPOSITIONS
}

#: The paper's names (Table 1).
PAPER_NAMES = {
    "gp_coevolution": "GP_co-evolution",
    "gp_composite": "GP_composite",
    "gp": "GP",
    "sine_coevolution": "Sine_co-evolution",
    "sine_composite": "Sine_composite",
    "sine": "Sine",
}
