"""The add-on's operators (``metric_pseudomesh.*``), one module per thing they act on.

- :mod:`.metric`: put a metric on a mesh or take it off (analytic, import, export, smooth, Hessian);
- :mod:`.trace`: a source's pseudo-mesh (trace, clear, report);
- :mod:`.glyphs`: the metric as ellipses;
- :mod:`.surfaces`: 3-D tensor surfaces;
- :mod:`.render`: a camera and render settings for a batch render;
- :mod:`.cache`: the compiled-kernel cache.

:mod:`.common` holds what they share (error reports, new objects); long operators share
``addon/jobs.py`` (worker thread + modal progress).
"""

from . import cache, glyphs, metric, render, surfaces, trace

CLASSES = metric.CLASSES + trace.CLASSES + glyphs.CLASSES + surfaces.CLASSES + render.CLASSES + cache.CLASSES
MENUS = metric.MENUS
