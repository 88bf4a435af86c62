"""fingerplan: stratified motion and manipulation planning for multi-fingered hands."""

__version__ = "0.1.0"
