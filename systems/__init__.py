"""Drake ``LeafSystem`` s, one per module, each a thin adapter over ``model``."""
