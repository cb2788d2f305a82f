"""Finding controller gains: the Ziegler-Nichols ultimate-gain search."""
