"""saypaint's passes, one folder per stage: ``frontends`` (SVG, picture, prompt), ``render`` (the
differentiable stroke renderer), ``fit`` (raster → strokes), ``clip`` (retrieve and draw),
``palette`` (cans), ``order`` (the plan), ``time`` (the motion model and the trajectory), and
``analysis`` (lower bounds and inspect-only figures, never imported by a compile).

Nothing is imported here: ``saypaint.catalog`` names every step by ``module:attr``.
"""
