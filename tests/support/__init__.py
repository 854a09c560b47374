"""Ground truth for the tests and benchmarks: heads rendered as photos with their true reliefs, a dressed bust,
synthetic faces and height fields, and the measures that compare a relief with its truth."""
