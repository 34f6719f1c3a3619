"""The SVG front end, in rooms: the plain tree, its painted shapes, their gradients, lettering,
centre lines, painting, and what is left out."""
from saypaint.compiler.frontends.svg.frontend import SvgOptions, svg_frontend

__all__ = ["SvgOptions", "svg_frontend"]
