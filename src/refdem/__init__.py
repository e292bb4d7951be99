"""refdem: a reference DEM engine: Hertz–Mindlin spheres with history, Coulomb friction,
normal and tangential damping, rigid plane walls and gravitational deposition
(docs/refdem.md#the-contact-law), whose
frames, contacts and in-run stress fields are written through stressgrid.

The names below are loaded on first use, so ``refdem check`` / ``refdem timestep`` and a bad case
file answer without loading the engine (numba, stressgrid).
"""

import importlib

__version__ = "0.1.0"

_WHERE = {
    "Simulation": "simulation", "RunResult": "simulation", "RunError": "errors",
    "Interrupted": "errors", "Case": "config", "ConfigError": "config", "load": "config",
    "from_dict": "config", "Material": "materials", "effective_modulus": "materials",
    "effective_shear_modulus": "materials", "rayleigh_time": "materials",
}
__all__ = ["Simulation", "RunResult", "RunError", "Interrupted", "Case", "ConfigError", "load",
           "from_dict", "Material", "effective_modulus", "effective_shear_modulus",
           "rayleigh_time", "__version__"]


_MODULES = ("cli", "config", "errors", "materials", "parallel", "placement", "simulation",
            "checkpoint", "kernels", "physics", "state", "shapes", "neighbours", "observe",
            "writers")


def __getattr__(name):
    if name in _WHERE:
        value = getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
        globals()[name] = value
        return value
    if name in _MODULES:
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'refdem' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
