"""vias: Value Initialization and Adaptive Shaping for Template-DQN in text household tasks."""

__version__ = "0.1.0"
