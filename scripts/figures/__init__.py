"""Helpers of ``scripts/render_figures.py`` (issue 7: the paper's Figures 5–13, headless).

- :mod:`.geometry`: clipping polylines and segments to a panel window (pure numpy);
- :mod:`.cases`: the data of each panel — metrics, pseudo-meshes, MMG meshes, iso-lines — built
  through the engine of the loaded add-on, with each expensive result computed once per run;
- :mod:`.scene`: the house style in Blender (panels side by side, labels, camera, Cycles CPU);
- :mod:`.catalog`: one function per figure, listing its panels;
- :mod:`.contact`: the contact sheet (Pillow).
"""
