"""Tiny self-contained SVG line plots for the HTML report (no plotting library).

Every plot is one ``<svg>`` string: axes with a few ticks, one polyline per
series (NaN breaks a line), a legend. Colours come from a fixed palette. A plot
has a ``viewBox`` and ``width="100%"``: it scales to the page (a phone's too)
instead of a fixed width in pixels.
"""

from __future__ import annotations

from html import escape

import numpy as np

PALETTE = ("#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#7f7f7f", "#bcbd22")


def _ticks(lo: float, hi: float, n: int = 5) -> np.ndarray:
    """About ``n`` round tick values in [lo, hi], each a whole multiple of the step (no 5.6e-17 for 0)."""
    if not np.isfinite(lo) or not np.isfinite(hi) or hi <= lo:
        return np.array([lo if np.isfinite(lo) else 0.0])
    raw = (hi - lo) / n
    mag = 10 ** np.floor(np.log10(raw))
    step = min((m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw), default=raw)
    k = np.arange(np.ceil(lo / step - 1e-9), np.floor(hi / step + 1e-9) + 1)
    return k * step


def tick_label(t: float) -> str:
    """A tick value as text: up to 6 significant digits, and 0 for -0 (a tick just below zero)."""
    text = f"{float(t) + 0.0:.6g}"
    return "0" if text in ("-0", "0") else text


def line_plot(
    series: dict[str, tuple[np.ndarray, np.ndarray]],
    title: str,
    xlabel: str,
    ylabel: str,
    size: tuple[int, int] = (640, 230),
    y_floor: float | None = None,
    bands: list[tuple[float, float]] | None = None,
    band_label: str = "unseen: pose guessed",
) -> str:
    """series: {label: (x (N,), y (N,))}. Returns an inline SVG element, ``size`` (width, height) user units
    scaled to the page's width. ``y_floor``: the y axis starts no lower than that (0 for a quantity that
    cannot be negative). Values that differ by less than 1e-9 (or a billionth of their size: float noise) are drawn as a
    flat line. ``bands``: [(x from, x to)] shaded behind the lines (class ``band``), with one legend entry ``band_label``."""
    left, right, top, bottom = 56, 140, 30, 40  # room for the y ticks, the legend, the title, the x ticks and label
    width, height = size
    pw, ph = width - left - right, height - top - bottom
    xs = np.concatenate([np.asarray(x, float) for x, _ in series.values()]) if series else np.zeros(1)
    ys = np.concatenate([np.asarray(y, float) for _, y in series.values()]) if series else np.zeros(1)
    xs, ys = xs[np.isfinite(xs)], ys[np.isfinite(ys)]
    x0, x1 = (float(xs.min()), float(xs.max())) if xs.size else (0.0, 1.0)
    y0, y1 = (float(ys.min()), float(ys.max())) if ys.size else (0.0, 1.0)
    if x1 <= x0:
        x1 = x0 + 1.0
    if y1 - y0 <= 1e-9 * max(abs(y0), abs(y1), 1.0):  # flat, or float noise around a value: draw it flat
        y0, y1 = y0 - 0.5, y1 + 0.5
    pad = 0.05 * (y1 - y0)
    y0, y1 = y0 - pad, y1 + pad
    if y_floor is not None and y0 < y_floor < y1:
        y0 = y_floor

    def X(v):
        return left + (np.asarray(v, float) - x0) / (x1 - x0) * pw

    def Y(v):
        return top + ph - (np.asarray(v, float) - y0) / (y1 - y0) * ph

    out = [
        f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {width} {height}" width="100%" preserveAspectRatio="xMinYMin meet" '
        'font-family="sans-serif" font-size="12">'
    ]
    out.append(f'<text x="{left}" y="17" font-size="14" font-weight="bold">{escape(title)}</text>')
    out.append(f'<rect x="{left}" y="{top}" width="{pw}" height="{ph}" fill="none" stroke="#999"/>')
    for t in _ticks(y0, y1):
        yy = Y(t)
        out.append(f'<line x1="{left}" x2="{left + pw}" y1="{yy:.1f}" y2="{yy:.1f}" stroke="#eee"/>')
        out.append(f'<text x="{left - 6}" y="{yy + 4:.1f}" text-anchor="end">{tick_label(t)}</text>')
    for t in _ticks(x0, x1):
        xx = X(t)
        out.append(f'<text x="{xx:.1f}" y="{top + ph + 15}" text-anchor="middle">{tick_label(t)}</text>')
    out.append(f'<text x="{left + pw / 2}" y="{height - 6}" text-anchor="middle">{escape(xlabel)}</text>')
    out.append(
        f'<text x="14" y="{top + ph / 2}" transform="rotate(-90 14 {top + ph / 2})" text-anchor="middle">{escape(ylabel)}</text>'
    )
    for a, b in bands or ():
        xa, xb = float(np.clip(X(a), left, left + pw)), float(np.clip(X(b), left, left + pw))
        out.append(
            f'<rect class="band" x="{xa:.1f}" y="{top}" width="{max(xb - xa, 1.0):.1f}" height="{ph}" fill="#999" fill-opacity="0.25">'
            f"<title>{escape(band_label)}: {tick_label(a)} to {tick_label(b)}</title></rect>"
        )
    for i, (label, (x, y)) in enumerate(series.items()):
        colour = PALETTE[i % len(PALETTE)]
        x, y = np.asarray(x, float), np.asarray(y, float)
        ok = np.isfinite(x) & np.isfinite(y)
        runs = np.split(np.arange(len(x)), np.flatnonzero(np.diff(ok.astype(int)) != 0) + 1)
        for r in runs:
            if len(r) and ok[r[0]]:
                pts = " ".join(f"{a:.1f},{b:.1f}" for a, b in zip(X(x[r]), Y(y[r])))
                out.append(f'<polyline fill="none" stroke="{colour}" stroke-width="1.5" points="{pts}"/>')
        ly = top + 12 + 16 * i
        out.append(
            f'<line x1="{left + pw + 12}" x2="{left + pw + 30}" y1="{ly - 4}" y2="{ly - 4}" stroke="{colour}" stroke-width="2"/>'
        )
        out.append(f'<text x="{left + pw + 34}" y="{ly}">{escape(label)}</text>')
    if bands:  # its legend on the title line, right-aligned over the plot (the series' legend column is too narrow)
        out.append(f'<rect x="{left + pw - 150}" y="8" width="18" height="10" fill="#999" fill-opacity="0.25"/>')
        out.append(f'<text x="{left + pw}" y="17" text-anchor="end">{escape(band_label)}</text>')
    out.append("</svg>")
    return "\n".join(out)
