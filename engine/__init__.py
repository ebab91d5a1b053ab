"""Metric Pseudo-Mesh engine: see a 2-D mesh-adaptation metric as a pseudo-mesh of tensor lines.

Pure Python + numpy + numba, no Blender. Main entry points::

    from engine import trace, AnalyticField, P1Field, GridField
    pm = trace(AnalyticField("eq13"), seed=0)      # -> PseudoMesh
    pm.save_npz("eq13.npz")

Submodules, one idea each: fields (metric fields), eigen (deviator eigen-analysis),
spatial (the adaptive quadtree), integrate (tensor lines), placement (saturation, ``trace``),
pseudomesh (result + npz format), quality (stats), output (writers), sources / io / hessian /
operations (metrics from files and solutions), topology (degenerate points, curves, isotropic
regions), surfaces (3-D tensor surfaces), params (every tracing default and range), stops (stop
reasons), cli (one module per command). Attributes are imported lazily so that importing
``engine`` does not load numba.
"""

__version__ = "0.1.0"

_LAZY = {
    "trace": ("placement", "trace"),
    "AnalyticField": ("fields", "AnalyticField"),
    "P1Field": ("fields", "P1Field"),
    "GridField": ("fields", "GridField"),
    "PseudoMesh": ("pseudomesh", "PseudoMesh"),
    "EngineError": ("errors", "EngineError"),
    "Cancelled": ("errors", "Cancelled"),
}

__all__ = sorted(_LAZY)


def __getattr__(name):
    if name in _LAZY:
        import importlib

        module, attr = _LAZY[name]
        return getattr(importlib.import_module(f"{__name__}.{module}"), attr)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
