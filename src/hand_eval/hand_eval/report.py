"""Report writer: ``report.html`` (self-contained, base64 PNG plots), ``report.md`` (PNG files next to it) and
``metrics.json``.

The report opens with what a person looks at first (:data:`LEAD_PLOTS`): tracked against true joint angles for a
few representative joints per digit (:func:`plot_key_joints`) and the silhouette overlay of a few frames, each
camera's input silhouette with the tracked model's silhouette drawn over it (:func:`plot_overlay`).  The tables
follow, then the other plots, after the thesis: per-joint MAE bars (Fig. 4.11), estimate vs truth for every joint
and for roll/pitch/yaw (Figs. 4.6, 4.7), silhouette AND/XOR per camera (Table 3.4), plus wrist error and latency.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hand_msgs_py.atomic import atomic_write, atomic_write_text

from .metrics import JointErrors, WristErrors

DEG = 180.0 / math.pi

#: the plots shown before the tables, in this order
LEAD_PLOTS = ("joint_curves", "silhouette_overlay")
#: headings of the plots (a plot without one is headed by its name)
PLOT_TITLES = {"joint_curves": "Tracked vs true joint angles",
               "silhouette_overlay": "Silhouette overlay: input silhouette and tracked model"}
#: per digit, the joints drawn first: those that carry most of its motion
KEY_JOINTS = {"index": ("index_mcp_flex", "index_pip", "index_mcp_abd"),
              "middle": ("middle_mcp_flex", "middle_pip", "middle_mcp_abd"),
              "ring": ("ring_mcp_flex", "ring_pip", "ring_mcp_abd"),
              "pinky": ("pinky_mcp_flex", "pinky_pip", "pinky_mcp_abd"),
              "thumb": ("thumb_cmc_flex", "thumb_mcp_flex", "thumb_ip")}
#: overlay colours (RGB): input and model agree, input only (the model misses it), model only (no hand there)
OVERLAY_BOTH = (235, 235, 235)
OVERLAY_INPUT_ONLY = (221, 52, 40)
OVERLAY_MODEL_ONLY = (40, 170, 221)


def _png(fig: Any) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def plot_mae(je: JointErrors) -> bytes:
    """Bar chart of per-joint MAE in degrees (thesis Fig. 4.11)."""
    fig, ax = plt.subplots(figsize=(max(6, 0.35 * len(je.names)), 3.2))
    ax.bar(range(len(je.names)), je.mae * DEG, color="#4477aa")
    ax.set_xticks(range(len(je.names)), je.names, rotation=75, fontsize=7)
    ax.set_ylabel("MAE (deg)")
    ax.set_title("Mean absolute error per joint")
    ax.grid(axis="y", alpha=0.3)
    return _png(fig)


def plot_joints(je: JointErrors) -> bytes:
    """Estimate vs ground truth over time, one panel per joint (thesis Fig. 4.6)."""
    n = len(je.names)
    cols = 4
    rows = max(1, math.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(12, 1.9 * rows), sharex=True, squeeze=False)
    t = (je.stamps - je.stamps[0]) / 1e9 if len(je.stamps) else je.stamps
    for k, ax in enumerate(axes.ravel()):
        if k >= n:
            ax.axis("off")
            continue
        ax.plot(t, je.gt[:, k] * DEG, "k-", lw=1.2, label="truth")
        ax.plot(t, je.est[:, k] * DEG, "-", color="#cc3311", lw=1.0, label="estimate")
        ax.set_title(je.names[k], fontsize=8)
        ax.tick_params(labelsize=7)
    axes.ravel()[0].legend(fontsize=7)
    fig.supxlabel("time (s)", fontsize=8)
    fig.supylabel("angle (deg)", fontsize=8)
    return _png(fig)


def plot_key_joints(je: JointErrors) -> bytes | None:
    """Tracked (dashed) against true (solid) angles of :data:`KEY_JOINTS`, one panel per digit; joints the
    evaluation did not score are left out (None when it scored none of them)."""
    panels = [(digit, [je.names.index(n) for n in names if n in je.names]) for digit, names in KEY_JOINTS.items()]
    panels = [(d, cols) for d, cols in panels if cols]
    if not panels:
        return None
    t = (je.stamps - je.stamps[0]) / 1e9 if len(je.stamps) else je.stamps
    fig, axes = plt.subplots(1, len(panels), figsize=(2.6 * len(panels) + 1, 2.8), sharex=True, squeeze=False)
    colours = ("#4477aa", "#cc3311", "#228833")
    for ax, (digit, cols) in zip(axes[0], panels):
        for c, col in zip(colours, cols):
            short = je.names[col].removeprefix(f"{digit}_")
            ax.plot(t, je.gt[:, col] * DEG, "-", color=c, lw=1.4, alpha=0.55, label=short)
            ax.plot(t, je.est[:, col] * DEG, "--", color=c, lw=1.1)
        ax.set_title(digit, fontsize=9)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, loc="best")
    axes[0][0].set_ylabel("angle (deg)", fontsize=8)
    fig.supxlabel("time (s)", fontsize=8)
    styles = [plt.Line2D([], [], color="0.3", lw=1.4, alpha=0.55), plt.Line2D([], [], color="0.3", ls="--", lw=1.1)]
    fig.legend(styles, ["true", "tracked"], loc="lower center", bbox_to_anchor=(0.5, 0.97), ncol=2, fontsize=7,
               frameon=False)
    return _png(fig)


def overlay_image(inp: ArrayLike, est: ArrayLike) -> NDArray[np.uint8]:
    """RGB picture of one view: black background, :data:`OVERLAY_BOTH` where input and model silhouettes agree,
    :data:`OVERLAY_INPUT_ONLY` where only the input has the hand, :data:`OVERLAY_MODEL_ONLY` where only the model
    has it."""
    i = np.asarray(inp) > 0
    e = np.asarray(est) > 0
    if i.shape != e.shape:
        raise ValueError(f"silhouette shapes differ: input {i.shape}, model {e.shape}")
    img = np.zeros((*i.shape, 3), np.uint8)
    img[i & e] = OVERLAY_BOTH
    img[i & ~e] = OVERLAY_INPUT_ONLY
    img[~i & e] = OVERLAY_MODEL_ONLY
    return img


def _crop(masks: Sequence[NDArray[np.bool_]], margin: int = 12) -> tuple[slice, slice]:
    """The box around every silhouette of one camera (all frames alike, so the frames compare), with a margin."""
    union = np.logical_or.reduce([np.asarray(m) > 0 for m in masks])
    if not union.any():
        return slice(None), slice(None)
    rows, cols = np.flatnonzero(union.any(axis=1)), np.flatnonzero(union.any(axis=0))
    return (slice(max(0, rows[0] - margin), rows[-1] + margin + 1),
            slice(max(0, cols[0] - margin), cols[-1] + margin + 1))


def plot_overlay(frames: Sequence[tuple[str, Sequence[tuple[int, ArrayLike, ArrayLike]]]]) -> bytes:
    """A grid of :func:`overlay_image` views: one column per frame (``(label, [(camera, input, model), ...])``),
    one row per camera, each camera cropped to the box around its silhouettes."""
    cams = sorted({c for _, views in frames for c, _, _ in views})
    if not frames or not cams:
        raise ValueError("plot_overlay needs at least one frame with one view")
    per_cam: dict[int, list[NDArray[np.bool_]]] = {c: [] for c in cams}
    for _, views in frames:
        for c, inp, est in views:
            per_cam[c] += [np.asarray(inp) > 0, np.asarray(est) > 0]
    box = {c: _crop(m) for c, m in per_cam.items()}
    fig, axes = plt.subplots(len(cams), len(frames), figsize=(2.6 * len(frames), 2.3 * len(cams)), squeeze=False)
    for col, (label, views) in enumerate(frames):
        by_cam = {c: (inp, est) for c, inp, est in views}
        for row, c in enumerate(cams):
            ax = axes[row][col]
            ax.set_xticks([])
            ax.set_yticks([])
            if c not in by_cam:
                ax.axis("off")
                continue
            inp, est = by_cam[c]
            rs, cs = box[c]
            ax.imshow(overlay_image(inp, est)[rs, cs], interpolation="nearest")
            if row == 0:
                ax.set_title(label, fontsize=8)
            if col == 0:
                ax.set_ylabel(f"cam{c}", fontsize=8)
    handles = [plt.Rectangle((0, 0), 1, 1, color=np.array(rgb) / 255) for rgb in
               (OVERLAY_BOTH, OVERLAY_INPUT_ONLY, OVERLAY_MODEL_ONLY)]
    fig.legend(handles, ["input and model", "input only (model misses)", "model only"], loc="lower center",
               ncol=3, fontsize=7, frameon=False)
    fig.subplots_adjust(bottom=0.08)
    return _png(fig)


def plot_wrist(we: WristErrors) -> bytes:
    """Roll/pitch/yaw estimate vs truth (thesis Fig. 4.7) and wrist translation error over time."""
    fig, axes = plt.subplots(4, 1, figsize=(8, 7), sharex=True)
    t = (we.stamps - we.stamps[0]) / 1e9
    for k, name in enumerate(("roll", "pitch", "yaw")):
        axes[k].plot(t, we.rpy_gt[:, k] * DEG, "k-", lw=1.2, label="truth")
        axes[k].plot(t, we.rpy_est[:, k] * DEG, "-", color="#cc3311", lw=1.0, label="estimate")
        axes[k].set_ylabel(f"{name} (deg)", fontsize=8)
    axes[0].legend(fontsize=7)
    axes[3].plot(t, we.trans_err * 1000.0, color="#228833")
    axes[3].set_ylabel("wrist err (mm)", fontsize=8)
    axes[3].set_xlabel("time (s)")
    return _png(fig)


def plot_silhouettes(sil: dict[str, Any]) -> bytes:
    """AND and XOR/2 per camera in percent (thesis Table 3.4 / Figs. 3.32-3.35)."""
    cams = [k for k in sil if k.startswith("cam")]
    fig, ax = plt.subplots(figsize=(max(5, 0.8 * len(cams)), 3))
    x = np.arange(len(cams))
    ax.bar(x - 0.2, [100 * sil[c]["and"] for c in cams], 0.4, label="AND", color="#4477aa")
    ax.bar(x + 0.2, [100 * sil[c]["xor"] for c in cams], 0.4, label="XOR/2", color="#ee6677")
    ax.set_xticks(x, cams)
    ax.set_ylim(0, 100)
    ax.set_ylabel("% of input silhouette area")
    ax.legend(fontsize=8)
    return _png(fig)


def plot_latency(samples: dict[str, Sequence[float]]) -> bytes:
    """Histogram of per-stage and end-to-end latency (ms)."""
    fig, ax = plt.subplots(figsize=(7, 3))
    drawn = False
    for name, vals in samples.items():
        v = np.asarray(vals, dtype=float) * 1000.0
        if len(v):
            ax.hist(v, bins=30, alpha=0.5, label=name)
            drawn = True
    ax.set_xlabel("latency (ms)")
    ax.set_ylabel("sets")
    if drawn:
        ax.legend(fontsize=8)
    else:
        ax.text(0.5, 0.5, "no set reached the robot command", ha="center", transform=ax.transAxes)
    return _png(fig)


def _fmt(v: Any, nd: int = 2) -> str:
    if isinstance(v, float):
        return "n/a" if not math.isfinite(v) else f"{v:.{nd}f}"
    return str(v)


def md_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A GitHub-markdown table."""
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(_fmt(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def _html_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    th = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    trs = "".join("<tr>" + "".join(f"<td>{html.escape(_fmt(c))}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><tr>{th}</tr>{trs}</table>"


def sections(m: dict[str, Any]) -> list[tuple[str, Sequence[str], list[list[Any]]]]:
    """The report's tables (title, header, rows) from a metrics dict."""
    out: list[tuple[str, Sequence[str], list[list[Any]]]] = []
    out.append(("Summary", ("metric", "value"), [[k, m[k]] for k in (
        "sets_in_bag", "sets_sent", "frames_commanded", "frames_dropped", "frames_held", "frames_held_by_reason",
        "frames_held_unexplained", "lockstep_timeouts", "resets",
        "joint_mae_deg_mean", "joint_mae_deg_max", "wrist_trans_err_mm_mean", "silhouette_and_mean",
        "silhouette_xor_mean", "latency_ms_median", "latency_ms_p95", "sets_per_s") if k in m]))
    if m.get("joint_mae_deg"):
        out.append(("Per-joint mean absolute error (deg) -- thesis Fig. 4.11", ("joint", "MAE (deg)"),
                    [[k, v] for k, v in m["joint_mae_deg"].items()]))
    if m.get("rpy_mae_deg"):
        out.append(("Wrist orientation error (deg)", ("angle", "MAE (deg)"),
                    [[k, v] for k, v in m["rpy_mae_deg"].items()]))
    if m.get("silhouette"):
        sil = m["silhouette"]
        out.append(("Silhouette comparison (% of input area) -- thesis Table 3.4", ("view", "AND", "XOR/2"),
                    [[c, 100 * v["and"], 100 * v["xor"]] for c, v in sil.items() if c.startswith("cam")]))
    if m.get("calibration_link_err_mm"):
        out.append(("Calibration link error (mm) -- thesis Table 3.2", ("link", "|error| (mm)"),
                    [[k, v] for k, v in m["calibration_link_err_mm"].items()]))
    if m.get("latency_ms"):
        out.append(("Latency (ms), capture (set sent) to each stage's output", ("stage", "median", "p95", "max", "n"),
                    [[k, v["median"], v["p95"], v["max"], v["n"]] for k, v in m["latency_ms"].items()]))
    return out


def _bytes_writer(data: bytes) -> Callable[[Path], None]:
    """A writer for :func:`atomic_write` that stores ``data``."""
    def write(p: Path) -> None:
        p.write_bytes(data)
    return write


def write_report(outdir: Path, m: dict[str, Any], plots: dict[str, bytes]) -> dict[str, Path]:
    """Write metrics.json, report.md (+ plots/*.png) and a self-contained report.html; returns their paths."""
    outdir.mkdir(parents=True, exist_ok=True)
    pdir = outdir / "plots"
    pdir.mkdir(exist_ok=True)
    for name, data in plots.items():
        atomic_write(pdir / f"{name}.png", _bytes_writer(data), overwrite=True)
    title = f"hand-eval report: {m.get('bag', '')}"
    tabs = sections(m)
    lead = [n for n in LEAD_PLOTS if n in plots]
    rest = [n for n in plots if n not in lead]
    md = [f"# {title}", "", f"profile: `{m.get('profile')}`, mode: {m.get('mode')}", ""]
    body = [f"<h1>{html.escape(title)}</h1>",
            f"<p>profile: <code>{html.escape(str(m.get('profile')))}</code>, "
            f"mode: {html.escape(str(m.get('mode')))}</p>"]

    def figure(name: str) -> None:
        heading = PLOT_TITLES.get(name, name)
        md.extend([f"## {heading}", "", f"![{name}](plots/{name}.png)", ""])
        b64 = base64.b64encode(plots[name]).decode("ascii")
        body.extend([f"<h2>{html.escape(heading)}</h2>",
                     f'<img alt="{html.escape(name)}" src="data:image/png;base64,{b64}">'])

    for name in lead:
        figure(name)
    for t, h, rows in tabs:
        md += [f"## {t}", "", md_table(h, rows), ""]
        body += [f"<h2>{html.escape(t)}</h2>", _html_table(h, rows)]
    for name in rest:
        figure(name)
    if m.get("check"):
        md += ["## Check", "", *[f"- {line}" for line in m["check"]], ""]
        body += ["<h2>Check</h2><ul>", *[f"<li>{html.escape(x)}</li>" for x in m["check"]], "</ul>"]
    page = ("<!DOCTYPE html><html><head><meta charset='utf-8'><title>" + html.escape(title) + "</title><style>"
            "body{font-family:sans-serif;max-width:1100px;margin:auto}table{border-collapse:collapse}"
            "td,th{border:1px solid #ccc;padding:2px 8px;text-align:right}img{max-width:100%}</style></head><body>"
            + "\n".join(body) + "</body></html>")
    paths = {"html": outdir / "report.html", "md": outdir / "report.md", "json": outdir / "metrics.json"}
    atomic_write_text(paths["html"], page, overwrite=True)
    atomic_write_text(paths["md"], "\n".join(md), overwrite=True)
    atomic_write_text(paths["json"], json.dumps(m, indent=2, default=_json_default, allow_nan=True), overwrite=True)
    return paths


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


SUMMARY_COLUMNS = (("bag", "bag"), ("sets", "sets_sent"), ("dropped", "frames_dropped"), ("held", "frames_held"),
                   ("resets", "resets"),
                   ("MAE mean (deg)", "joint_mae_deg_mean"), ("MAE max (deg)", "joint_mae_deg_max"),
                   ("wrist (mm)", "wrist_trans_err_mm_mean"), ("AND %", "silhouette_and_pct"),
                   ("XOR/2 %", "silhouette_xor_pct"), ("e2e median (ms)", "latency_ms_median"),
                   ("e2e p95 (ms)", "latency_ms_p95"))


def summary_rows(results: Sequence[dict[str, Any]]) -> list[list[Any]]:
    """One row per evaluated bag for the summary table."""
    rows = []
    for m in results:
        m = dict(m)
        m["silhouette_and_pct"] = 100 * m.get("silhouette_and_mean", float("nan"))
        m["silhouette_xor_pct"] = 100 * m.get("silhouette_xor_mean", float("nan"))
        rows.append([m.get(k, float("nan")) for _, k in SUMMARY_COLUMNS])
    return rows


def summary_text(results: Sequence[dict[str, Any]]) -> str:
    """A fixed-width summary table for the terminal."""
    header = [h for h, _ in SUMMARY_COLUMNS]
    rows = [[_fmt(c, 1) for c in r] for r in summary_rows(results)]
    widths = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(header)]
    line = "  ".join(h.rjust(w) for h, w in zip(header, widths))
    out = [line, "-" * len(line)]
    out += ["  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in rows]
    return "\n".join(out)
