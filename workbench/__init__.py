"""workbench: friction-compensation design workbench."""
__version__ = "0.1.0"
