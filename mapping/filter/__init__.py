"""The Rao-Blackwellized particle filter of ICRA 2014 (Algorithm 1): one module per step, the particle and what
the particles share. The loop that calls the steps is :class:`mapping.semantic_graph.SemanticGraphMapper`."""
