"""saypaint's passes: front ends, vectorisers, palette, ordering, timing.

Importing this package registers every pass with the pass manager and the job-file channels the
passes' results appear on.
"""
from . import image_input, log_topics, palette_pass, prompt_input, svg_input, vectorize  # noqa: F401
