"""vias: Value Initialization and Adaptive Shaping for Template-DQN in text household tasks."""

__version__ = "0.1.0"


def _register() -> None:
    try:
        from vias.home import register_envs
    except ImportError:  # gymnasium missing: the simulator still works without it
        return
    register_envs()


_register()
