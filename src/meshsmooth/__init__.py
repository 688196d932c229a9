"""meshsmooth: smoothing and denoising of triangle meshes, and a quantitative comparison
of smoothing methods after Belyaev and Ohtake, "A Comparison of Mesh Smoothing Methods".

The top-level names are loaded lazily so that ``import meshsmooth`` stays fast. ``__all__``
holds the public API: these names, and the public modules among them (each with its own
``__all__``). The subpackages ``meshsmooth.kernels``, ``meshsmooth.numerics`` and
``meshsmooth.cli`` and every module or name starting with an underscore are private;
``docs/extending.md`` lists the private modules of the public subpackages.
"""

from __future__ import annotations

import importlib

# public name -> (module, attribute); attribute None means the module itself
_LAZY = {
    "Mesh": ("meshsmooth.mesh", "Mesh"),
    "Topology": ("meshsmooth.topology", "Topology"),
    "laplacian": ("meshsmooth.matrices", "laplacian"),
    "cotangent_stiffness": ("meshsmooth.operators", "cotangent_stiffness"),
    "mass_matrix": ("meshsmooth.operators", "mass_matrix"),
    "models": ("meshsmooth.models", None),
    "errors": ("meshsmooth.errors", None),
    "io": ("meshsmooth.io", None),
    "mesh": ("meshsmooth.mesh", None),
    "metrics": ("meshsmooth.metrics", None),
    "noise": ("meshsmooth.noise", None),
    "tau": ("meshsmooth.tau", None),
    "study": ("meshsmooth.study", None),
    "viz": ("meshsmooth.viz", None),
    "geometry": ("meshsmooth.geometry", None),
    "operators": ("meshsmooth.operators", None),
    "load": ("meshsmooth.io", "load"),
    "save": ("meshsmooth.io", "save"),
    "Reference": ("meshsmooth.metrics", "Reference"),
    "error_metrics": ("meshsmooth.metrics", "error_metrics"),
    "add_noise": ("meshsmooth.noise", "add_noise"),
    "as_mesh": ("meshsmooth.mesh", "as_mesh"),
    "peers": ("meshsmooth.peers", None),
    "smooth": ("meshsmooth.methods", "smooth"),
    "smoother": ("meshsmooth.methods", "smoother"),
    "methods": ("meshsmooth.methods", None),
    "Smoother": ("meshsmooth.methods.base", "Smoother"),
    "Param": ("meshsmooth.methods.base", "Param"),
    "PlotStyle": ("meshsmooth.methods.style", "PlotStyle"),
    "MeshsmoothError": ("meshsmooth.errors", "MeshsmoothError"),
    "MeshValidationError": ("meshsmooth.errors", "MeshValidationError"),
    "UnknownNameError": ("meshsmooth.errors", "UnknownNameError"),
    "MeshFormatError": ("meshsmooth.errors", "MeshFormatError"),
    "MeshFormatWarning": ("meshsmooth.errors", "MeshFormatWarning"),
}

__all__ = ["__version__", *_LAZY]


def __getattr__(name: str):
    if name == "__version__":  # from the package metadata: pyproject.toml's version
        from ._version import version

        globals()[name] = value = version()
        return value
    try:
        module, attr = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'meshsmooth' has no attribute {name!r}") from None
    mod = importlib.import_module(module)
    value = mod if attr is None else getattr(mod, attr)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
