"""One look for every report plot: method colours and labels, size markers, number format.

Every plot asks this module for a method's colour, so a method keeps its colour across all
figures of a report (and across reports). The eight method names of the project have fixed
colours; any other name gets a fallback colour chosen from its name alone (a stable hash, not
Python's per-process ``hash``), so it too is the same in every plot and every run.
"""

from __future__ import annotations

import hashlib
import math

from peach.methods import methods

# Fixed colours, labels and column order of the project's methods: declared with each method
# (``method_style`` in conf/method/<name>.yaml), colour-blind friendly Tableau hues.
_STYLED = sorted(
    (m for m in methods().values() if m.label), key=lambda m: (m.order is None, m.order, m.name)
)
METHOD_COLORS: dict[str, str] = {m.name: m.color for m in _STYLED if m.color}

# Colours for unknown method names; none of them is one of METHOD_COLORS.
FALLBACK_COLORS: tuple[str, ...] = (
    "#9d7660",
    "#76b7b2",
    "#edc948",
    "#499894",
    "#d37295",
    "#a0cbe8",
    "#8cd17d",
    "#ffbe7d",
    "#bab0ac",
    "#d4a6c8",
    "#86bcb6",
    "#79706e",
)

METHOD_LABELS: dict[str, str] = {m.name: m.label for m in _STYLED}

# Column order of the paper's headline table; unknown methods follow, sorted by name.
METHOD_ORDER: tuple[str, ...] = tuple(METHOD_LABELS)

AUX_ORDER: tuple[str, ...] = ("none", "sdf", "param", "both")

SIZE_MARKERS: tuple[str, ...] = ("o", "s", "^", "D", "v", "P", "X", "*", "<", ">", "h")

REFERENCE_COLOR = "#000000"  # FEM line and other references

# Qualitative panel: the ground-truth mesh (a reference), scripted colliders and rigid bodies
# (node_type 2 and 3) and the collider points of a context cloud, the object's points, and the
# ground truth drawn faintly under a 2D prediction. None of them is a method colour.
TRUTH_COLOR = REFERENCE_COLOR
BODY_COLOR = "#17becf"  # cyan
OBJECT_POINT_COLOR = "#666666"
TRUTH_UNDERLAY_COLOR = "#d0d0d0"

# Colour map of a physical parameter in the latent-space scatter (points are edged in the
# method's colour, so the method is still recognisable there).
PARAM_CMAP = "viridis"


def method_color(method: str) -> str:
    """The colour of ``method`` (hex); fixed for known names, hash-chosen for others."""
    if method in METHOD_COLORS:
        return METHOD_COLORS[method]
    digest = hashlib.sha1(method.encode("utf-8")).digest()
    return FALLBACK_COLORS[int.from_bytes(digest[:4], "big") % len(FALLBACK_COLORS)]


def method_label(method: str) -> str:
    return METHOD_LABELS.get(method, method)


def sort_methods(methods) -> list[str]:
    """Known methods in the paper's order, then the others alphabetically."""
    ms = set(methods)
    known = [m for m in METHOD_ORDER if m in ms]
    return known + sorted(ms - set(known))


def sort_aux(auxes) -> list[str]:
    xs = set(auxes)
    known = [a for a in AUX_ORDER if a in xs]
    return known + sorted(xs - set(known))


def scene_label(scene: str) -> str:
    """``deforming_block`` -> ``Deforming Block`` (a suffix such as `` (test_ood)`` is kept)."""
    base, sep, rest = scene.partition(" ")
    return base.replace("_", " ").title() + (sep + rest if sep else "")


def augment_label(augment: bool | None) -> str:
    return {True: "on", False: "off", None: "n/a"}[augment]


def size_marker(size: str, all_sizes) -> str:
    """A marker per model size label, by the label's place among all sizes of the report."""
    order = sorted(set(all_sizes) | {size})
    return SIZE_MARKERS[order.index(size) % len(SIZE_MARKERS)]


def fmt_value(x: float | None) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "—"
    return f"{x:.2e}"


def fmt_stat(mean: float, std: float, n: int, show_n: bool = True) -> str:
    """``2.00e-03 ± 1.41e-03 (n=2)``; one run has no spread: ``2.00e-03 (n=1)``."""
    text = fmt_value(mean)
    if n > 1 and not math.isnan(std):
        text += f" ± {std:.2e}"
    if show_n:
        text += f" (n={n})"
    return text


def fmt_ratio(mean: float, std: float, n: int) -> str:
    """A dimensionless mean ± std over seeds, ``0.2 ± 0.14 (n=2)``; ``—`` without values."""
    if not n or not math.isfinite(mean):
        return "—"
    text = f"{mean:.3g}"
    if n > 1 and math.isfinite(std):
        text += f" ± {std:.2g}"
    return text + f" (n={n})"


def fmt_level(x: float) -> str:
    """A noise std or dropout fraction as written in ``metrics.json`` (0.005, 0.25)."""
    return f"{x:g}"


def fmt_ms(x: float) -> str:
    if math.isnan(x):
        return "—"
    return f"{x:.1f}" if x >= 1 else f"{x:.3g}"
