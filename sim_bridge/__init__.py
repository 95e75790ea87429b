"""The world (targets, threats, sensor and threat models) and the runners.

``sim_bridge.api`` is the Python API (experiments, runs, sweeps and plans, results as
arrays and records); ``import sim_bridge`` stays light, the API is imported on first use.
"""


def __getattr__(name: str):
    if name == "api":
        import importlib

        return importlib.import_module(".api", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
