"""saypaint's passes: front ends, vectorisers, CLIP stages, palette, ordering, timing.

Importing this package registers every pass with the pass manager, the job-file channels the
passes' results appear on, and the figures ``saypaint inspect`` prints.
"""
from . import (draw, duration_bound, image_input, log_topics, order_pass, palette_pass, plan_metrics, prompt_input,  # noqa: F401
               retrieve, route_bounds, svg_input, time_pass, vectorize)
