"""What of a drawing cannot be painted as drawn, counted by cause.

Each cause has the words a warning says and the change that paints it nearer as drawn; the
counts go into the job (``InputRecord.left_out``) so ``inspect`` shows them too.
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

CAUSES: dict[str, tuple[str, str]] = {
    "thin line": ("line(s) narrower than the narrowest spray line, painted at that width",
                  "a larger canvas (--set svg.width_m=…) paints them nearer their width"),
    "thin fill": ("filled shape(s) thinner than a hatch line, painted along their centre lines",
                  "a larger canvas (--set svg.width_m=…) or --set svg.hatch_width_m=… hatches them"),
    "small shape": ("shape(s) smaller than the narrowest spray line, not painted",
                    "use a larger canvas (--set svg.width_m=…)"),
    "small text": ("text line(s) too small to letter with the narrowest spray line, not painted",
                   "use a larger canvas (--set svg.width_m=…)"),
    "text outline": ("text line(s) painted as single-stroke lettering, not in their font",
                     "--set svg.text=outline with --set svg.font_file=FONT.ttf paints the font's outlines"),
    "missing glyph": ("character(s) the font has no glyph for, not painted",
                      "choose another --set svg.font_file, or --set svg.text=single"),
    "image": ("embedded picture(s) not painted",
              "compile the picture itself (saypaint compile picture.png) for its own job"),
    "foreign object": ("foreign object(s) (HTML inside the SVG) not painted", "convert them to paths"),
    "pattern": ("pattern fill(s) or stroke(s) not painted", "fill with a colour or a gradient instead"),
    "filter": ("element(s) with a filter effect, painted without it",
               "apply the effect in the drawing tool (object to path) or leave it out"),
    "mask": ("mask(s) painted as clip paths by their shapes (their shades are not graded)",
             "use a clip-path, or paint the shade as a gradient"),
    "external reference": ("reference(s) to other files not followed", "embed the referenced element in the SVG"),
    "missing reference": ("reference(s) to an id the file does not have", "fix the href or remove the element"),
    "reference loop": ("<use> reference(s) that loop back on themselves", "fix the href"),
    "nesting": ("element(s) nested too deep to read", "flatten the drawing's groups"),
    "unsupported element": ("element(s) saypaint does not paint", "convert them to paths"),
    "unsupported clip": ("clip path(s) in object-bounding-box units, not applied",
                         "set clipPathUnits=\"userSpaceOnUse\" in the drawing"),
    "not finite": ("element(s) whose geometry is not finite or lies far outside the viewport, not painted",
                   "fix the element's coordinates"),
    "off canvas": ("stroke(s) reaching outside the drawing's viewport, clipped to the canvas",
                   "enlarge the drawing's viewBox to hold them"),
}


@dataclass
class LeftOut:
    counts: Counter = field(default_factory=Counter)
    examples: dict[str, list[str]] = field(default_factory=dict)

    def add(self, cause: str, example: str = "", n: int = 1) -> None:
        if cause not in CAUSES:
            raise KeyError(cause)
        self.counts[cause] += n
        if example and len(self.examples.setdefault(cause, [])) < 3 and example not in self.examples[cause]:
            self.examples[cause].append(example)

    def merge(self, other: LeftOut) -> None:
        for cause, n in other.counts.items():
            self.counts[cause] += n
            for ex in other.examples.get(cause, []):
                if len(self.examples.setdefault(cause, [])) < 3 and ex not in self.examples[cause]:
                    self.examples[cause].append(ex)

    def warnings(self) -> list[str]:
        """One line per cause: how many, what happened to them, an example or two, and the change."""
        out = []
        for cause in sorted(self.counts):
            words, change = CAUSES[cause]
            seen = self.examples.get(cause)
            example = f" (e.g. {', '.join(seen)})" if seen else ""
            out.append(f"{cause}: {self.counts[cause]} {words}{example}; {change}")
        return out

    def as_dict(self) -> dict[str, int]:
        return {cause: int(self.counts[cause]) for cause in sorted(self.counts)}
