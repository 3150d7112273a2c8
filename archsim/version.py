"""archsim's version (a leaf: what the package, the CLI and every stored row name)."""

__version__ = "0.1.0"
