"""Settings of the GP module (section 3.1), as one validated configuration section.

``GPConfig`` is the one home of every GP default: the operators of ``gaitjax.gp`` take
their settings as arguments and have no defaults of their own.  Every value the paper
gives is its default: initialisation depth 5 (section 3.1.3) and no mutation (section
3.1.2).  The others are our choices, each argued beside its field below.  The
tournament size (7, section 5.2) is an argument of selection, set by the evolution
settings (``gaitjax.config.EvolutionConfig.tournament_size``).
"""

from __future__ import annotations

import dataclasses

from gaitjax.checks import at_least, probabilities
from gaitjax.gp.initialisation import max_nodes


@dataclasses.dataclass(frozen=True)
class GPConfig:
    """GP module settings; invalid values raise ``ValueError`` naming the field.

    Attributes:
        max_len: nodes per tree (the programs' fixed length).
        init_min_depth: smallest target depth of the ramped half-and-half ramp.
        init_max_depth: depth limit of initialisation (5, section 3.1.3).
        max_depth: depth limit of crossover and mutation children.
        parsimony_ratio: proportion R of tournaments decided by size.
        crossover_rate: probability that a selected pair is recombined, not copied.
        internal_prob: probability that a crossover point is an internal node.
        mutation_rate: per-child subtree mutation probability (0: none, as in the
            paper).
        mutation_depth: depth of the subtrees grown by mutation.
        cadence: evolve each leg pattern's cadence, a real gene bred with its trees
            (``gaitjax.evolution.families.CadencedGPFamily``), instead of the fixed period of
            ``gait.period``.  A reading (issue 27), off by default.
        cadence_mutation_rate: probability that a leg pattern's cadence is replaced by a
            fresh uniform one when it is bred.
    """

    # Ramped half-and-half at depth 5 makes trees of at most 63 nodes (a full binary
    # tree); subtree crossover can about double a tree, and 128 leaves that room while a
    # population of 600 x 12 trees still takes only 7 MiB.
    max_len: int = 128
    # Koza's (1992) ramp starts at depth 2; depth-1 trees such as sin(t) still come out
    # of grow.
    init_min_depth: int = 2
    # The paper's limit for ramped half-and-half initialisation (section 3.1.3).
    init_max_depth: int = 5
    # Koza's (1992) limit of 17, the one DEAP's staticLimit examples use.  The paper
    # states only the initial limit; in practice the length limit binds first, bounding
    # trees at max_len nodes.
    max_depth: int = 17
    # The paper gives no R.  0.2 is the middle of the range where bloat control is bought
    # at no loss of fitness.  Fitness still decides four tournaments in five, so the
    # paper's pressure (tournaments of 7) is nearly intact, while a size tournament picks
    # the smallest of 7 random trees, on average from the smallest eighth of the
    # population.  Measured with this engine (symbolic regression of 0.5 sin(2t) + 0.3,
    # 500 single trees, 40 generations, 6 seeds): the mean tree size ended at 103 nodes
    # with R = 0, 81 with 0.1, 59 with 0.2, 57 with 0.3 and 20 with 0.5; the mean best
    # error was the same within noise (0.020 to 0.025) up to R = 0.3 and three times
    # worse (0.067) at 0.5.  On a fitness plateau any R > 0 shrinks the trees (R = 0.2
    # took 500 x 3 ramped trees from 12.5 to 3.5 nodes in 10 generations with random
    # fitness), which is the price of parsimony pressure.
    parsimony_ratio: float = 0.2
    # The paper (section 3.1.2) names subtree crossover but gives no crossover
    # probability; we follow Koza's (1992) standard GP, crossover 0.9 and reproduction
    # 0.1.  With no mutation and no elitism, reproduction is the only way an individual
    # passes unchanged into the next generation.
    crossover_rate: float = 0.9
    # Koza's (1992) crossover points: an internal node nine times in ten, else a leaf.
    internal_prob: float = 0.9
    # The paper uses no mutation (section 3.1.2).
    mutation_rate: float = 0.0
    # The depth of the subtrees of DEAP's mutUniform example.
    mutation_depth: int = 2
    # The paper gives GP's leg patterns no period; its phase covers "one period of the
    # single-leg motion" (section 3.2.1), and sine genes choose their own frequency
    # (section 4.2).  Off: every pattern repeats over gait.period (2 s), as in Table 1.
    # Measured (campaign cadence, quick scale, 10 seeds, far target): on, GP_co-evolution
    # walks 41.4 block edges against 23.8 and GP_composite 39.6 against 27.5 (Holm
    # p = 0.004, 0.002), GP 24.5 against 23.1 (p = 0.62).  Still off by default: Table
    # 1's GP rows and the paper-scale campaign were made with the fixed period, and
    # switching means rerunning them at one commit (docs/results/index.md).
    cadence: bool = False
    # The cadence is a real gene bred as the GA module's phases are (section 3.2.2):
    # blend crossover, and a fresh uniform value with the GA's per-gene rate, 1/8
    # (gaitjax.evolution.coordination.CoordinationConfig.mutation_rate).
    cadence_mutation_rate: float = 0.125

    def __post_init__(self):
        probabilities(
            self,
            "parsimony_ratio",
            "crossover_rate",
            "internal_prob",
            "mutation_rate",
            "cadence_mutation_rate",
        )
        at_least(self, init_min_depth=1, mutation_depth=1)
        if self.init_min_depth > self.init_max_depth:
            raise ValueError(
                f"init_min_depth must not exceed init_max_depth={self.init_max_depth}, "
                f"got {self.init_min_depth}"
            )
        if self.max_len < max_nodes(self.init_max_depth):
            raise ValueError(
                f"max_len must be at least {max_nodes(self.init_max_depth)} to hold a "
                f"depth-{self.init_max_depth} tree, got {self.max_len}"
            )
        if self.max_depth < self.init_max_depth:
            raise ValueError(
                f"max_depth must be at least init_max_depth={self.init_max_depth}, "
                f"got {self.max_depth}"
            )
        if self.max_len < max_nodes(self.mutation_depth):
            raise ValueError(
                f"mutation_depth must be small enough that its trees fit max_len="
                f"{self.max_len}, got {self.mutation_depth}"
            )
