"""Blender side of Metric Pseudo-Mesh (properties, operators, panels). Relative imports only."""

_registered = False


def register():
    """Register the add-on's classes; calling it twice is harmless."""
    global _registered
    if _registered:
        return
    _registered = True


def unregister():
    """Unregister the add-on's classes; calling it twice is harmless."""
    global _registered
    if not _registered:
        return
    _registered = False
