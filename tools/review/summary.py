"""Offline review of a walk session: a summary and the plots a researcher wants.

Each plot has a *data* function (pure: log in, arrays out -- what the tests check) and a
*render* function (matplotlib, Agg backend, writes one PNG):

- :func:`band_plot_data` / :func:`render_bands` -- the sensor model like thesis fig. 4.3:
  mu_s(t) +- 3 sigma_s(t) over the cycle phase, the session's smoothed readings on top;
- :func:`normal_fit_plot_data` / :func:`render_normal_fits` -- correction vs accelerometer
  like fig. 4.14: AccX vs left/right roll, AccY vs left/right pitch, the selected
  demonstrations as points and the per-bin normal fit (mean +- sigma over the V2 integer
  scale, the same fit as ``mrmc fit --method nf``);
- :func:`intervention_plot_data` / :func:`render_interventions` -- corrections and sensors
  over time around a few interventions.

The sensor model is the cycle's when one is given, else the one the daemon logged per tick
(its band entities), averaged per phase.
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from robot_side.walk.cycle import MODEL_SENSOR_NAMES, MODEL_SENSOR_UNITS, WalkCycle
from tools.logs.selection import DEFAULT_SENSORS, Selection, select
from tools.logs.walk_log import COUNTER_NAMES, SENSOR_INDEX, WalkSessionLog, read_walk_log

log = logging.getLogger(__name__)

# A tick overran when its period exceeded this many nominal periods.
OVERRUN_FACTOR = 2.0
DEFAULT_NOMINAL_PERIOD_MS = 20.0
# fig. 4.14's panels: (sensor, correction channel index), AccX -> roll L/R, AccY -> pitch L/R.
NORMAL_FIT_PANELS: tuple[tuple[str, int], ...] = (
    ("AccelerometerX", 0), ("AccelerometerX", 2), ("AccelerometerY", 1), ("AccelerometerY", 3))
_COUNT_COLUMN = {"AccelerometerX": 0, "AccelerometerY": 1}
BAND_K = 3.0
SENSOR_UNIT = dict(zip(MODEL_SENSOR_NAMES, MODEL_SENSOR_UNITS))
# The unit of a correction value in each correction space (joint: hip angles; task: foot offsets).
CORRECTION_UNIT = {"joint": "rad", "task": "m"}
# Interventions figure: the longest stretch one panel shows, and panels per page.
INTERVENTION_WINDOW_TICKS = 250
INTERVENTIONS_PER_PAGE = 6


def _pct(values: np.ndarray, q: float) -> float | None:
    v = values[np.isfinite(values)]
    return float(np.percentile(v, q)) if v.size else None


def summarize(log_: WalkSessionLog, selection: Selection | None = None, *,
              nominal_period_ms: float = DEFAULT_NOMINAL_PERIOD_MS) -> dict[str, Any]:
    """The session summary: duration, ticks, overruns, link quality, interventions, selection."""
    n = len(log_)
    period = log_.period_ms
    overruns = int(np.sum(period > OVERRUN_FACTOR * nominal_period_ms))
    counters = {name: None for name in COUNTER_NAMES}
    if log_.counters is not None and n:
        last = log_.counters[-1]
        counters = {name: (None if np.isnan(v) else int(v)) for name, v in zip(COUNTER_NAMES, last)}
    fresh_share = float(np.mean(log_.fresh)) if log_.fresh is not None and n else None
    # The age of the newest sample keeps growing once the teacher has gone: only the ticks with
    # a fresh sample (a teacher connected and streaming) say how old the applied samples were.
    connected = log_.fresh.astype(bool) if log_.fresh is not None else np.zeros(n, dtype=bool)
    age_connected = log_.sample_age_ms[connected] if n else np.zeros(0)
    out: dict[str, Any] = {
        "source": log_.source,
        "space": log_.space,
        "duration_s": log_.duration_s,
        "ticks": n,
        "nominal_period_ms": float(nominal_period_ms),
        "overruns": overruns,
        "period_ms": {"p50": _pct(period, 50), "p99": _pct(period, 99), "max": _pct(period, 100)},
        "link": {
            "fresh_share": fresh_share,
            "sample_age_ms": {"p50": _pct(age_connected, 50), "p99": _pct(age_connected, 99),
                              "ticks": int(np.isfinite(age_connected).sum())},
            **counters,
        },
        "intervention_share": float(np.mean(log_.intervening)) if n else 0.0,
        "intervening_ticks": int(log_.intervening.sum()),
        "fallen": bool(log_.fallen.any()) if log_.fallen is not None else None,
    }
    out["teachers"] = interventions_by_teacher(log_)
    if selection is not None:
        out["selection"] = {k: v for k, v in selection.report.items() if k != "parameters"}
        out["selection_parameters"] = selection.report["parameters"]
    return out


def interventions_by_teacher(log_: WalkSessionLog) -> list[dict[str, Any]] | None:
    """Interventions split by the teacher that held the control lease (robot_side.link.lease):
    ticks, runs and the mean absolute applied correction per teacher id; None for a log
    without the lease column (older sessions)."""
    if log_.teacher_id is None:
        return None
    out = []
    held = np.isfinite(log_.teacher_id)
    for tid in np.unique(log_.teacher_id[held]):
        mine = log_.intervening & (log_.teacher_id == tid)
        runs = intervention_runs(mine)
        out.append({
            "teacher_id": int(tid), "teacher": f"{int(tid):08x}",
            "intervening_ticks": int(mine.sum()), "interventions": len(runs),
            "held_ticks": int((log_.teacher_id == tid).sum()),
            "mean_abs_applied": float(np.mean(np.abs(log_.applied[mine]))) if mine.any() else 0.0,
        })
    return out


def format_summary(summary: dict[str, Any]) -> str:
    """The summary as text for a terminal."""
    link = summary["link"]
    age = link["sample_age_ms"]

    def f(v: Any, spec: str = ".1f") -> str:
        return "-" if v is None else format(v, spec)

    lines = [
        f"session            {summary['source']}",
        f"duration           {summary['duration_s']:.2f} s, {summary['ticks']} ticks ({summary['space']} space)",
        f"overruns           {summary['overruns']} ticks > {OVERRUN_FACTOR:g} x {summary['nominal_period_ms']:g} ms "
        f"(period p50 {f(summary['period_ms']['p50'], '.2f')} ms, p99 {f(summary['period_ms']['p99'], '.2f')} ms)",
        f"link               fresh sample on {f(None if link['fresh_share'] is None else 100 * link['fresh_share'])} "
        f"% of ticks; sample age p50 {f(age['p50'])} ms, p99 {f(age['p99'])} ms (on those ticks)",
        f"intake             accepted {link['accepted']}, rejected {link['rejected']}, gaps {link['gaps']}, "
        f"reordered {link['reordered']}, duplicates {link['duplicates']}",
        f"intervention       {100 * summary['intervention_share']:.1f} % of ticks ({summary['intervening_ticks']})",
    ]
    for t in summary.get("teachers") or []:
        lines.append(f"  teacher {t['teacher']}   {t['intervening_ticks']} intervening ticks in {t['interventions']} "
                     f"interventions (held the robot {t['held_ticks']} ticks)")
    if summary.get("fallen") is not None:
        lines.append(f"fallen             {'yes' if summary['fallen'] else 'no'}")
    if "selection" in summary:
        sel = summary["selection"]
        lines.append(f"corrections kept   {sel['final']} of {sel['candidates']} by selection "
                     f"(rule kept {sel['rule_kept']}, in band {sel['removed_in_band']}, "
                     f"no return {sel['removed_no_return']}, fell {sel['removed_fell']}, "
                     f"+{sel['manually_included']} included, -{sel['manually_excluded']} excluded)")
    return "\n".join(lines)


def phase_model(log_: WalkSessionLog, cycle: WalkCycle | None) -> tuple[np.ndarray, np.ndarray]:
    """(mu (T,7), sigma (T,7)) per phase: the cycle's, or the daemon's logged model per phase."""
    if cycle is not None:
        return cycle.sensor_mean, cycle.sensor_std
    if log_.model_mean is None or log_.model_std is None:
        raise ValueError(f"{log_.source}: the log has no sensor model; pass a cycle")
    t_len = int(log_.phase.max()) + 1 if len(log_) else 1
    mu = np.full((t_len, log_.model_mean.shape[1]), np.nan)
    sd = np.full_like(mu, np.nan)
    for t in range(t_len):
        rows = log_.phase == t
        if rows.any():
            with warnings.catch_warnings():
                # Sensors without a logged band are all-NaN columns: "mean of empty slice" is expected.
                warnings.simplefilter("ignore", RuntimeWarning)
                mu[t] = np.nanmean(log_.model_mean[rows], axis=0)
                sd[t] = np.nanmean(log_.model_std[rows], axis=0)
    return mu, sd


def band_plot_data(log_: WalkSessionLog, cycle: WalkCycle | None = None,
                   sensors: tuple[str, ...] = DEFAULT_SENSORS, *, k: float = BAND_K) -> dict[str, Any]:
    """Fig. 4.3's inputs: per sensor the model over the phase and the session's readings."""
    mu, sd = phase_model(log_, cycle)
    t_len = mu.shape[0]
    phase = np.mod(log_.phase, t_len)
    panels = []
    for name in sensors:
        i = SENSOR_INDEX[name]
        panels.append({"sensor": name, "phase_axis": np.arange(t_len), "mu": mu[:, i], "sigma": sd[:, i],
                       "lower": mu[:, i] - k * sd[:, i], "upper": mu[:, i] + k * sd[:, i],
                       "phase": phase, "reading": log_.sensors_smoothed[:, i]})
    return {"k": k, "cycle_length": t_len, "panels": panels}


def normal_fit_plot_data(log_: WalkSessionLog, mask: np.ndarray) -> dict[str, Any]:
    """Fig. 4.14's inputs: per panel the selected points and the per-bin normal fit.

    The fit is ``robot_side.walk.policies.fit_normal_fit`` on the selected ticks' V2 counts
    and received corrections -- the same numbers ``mrmc fit --method nf`` would store.
    """
    from robot_side.walk.policies import fit_normal_fit

    mask = np.asarray(mask, dtype=bool) & log_.has_correction
    counts = log_.acc_counts()[mask].astype(float)
    corrections = log_.received[mask]
    fit = fit_normal_fit(counts, corrections, min_points=1) if mask.any() else None
    panels = []
    for sensor, channel in NORMAL_FIT_PANELS:
        x = counts[:, _COUNT_COLUMN[sensor]]
        y = corrections[:, channel]
        if fit is not None:
            populated = fit.counts[channel] > 0
            bins = np.arange(fit.n_bins)[populated] + fit.bin_low
            means, stds, n = fit.means[channel][populated], fit.stds[channel][populated], fit.counts[channel][populated]
        else:
            bins = np.zeros(0, dtype=np.int64)
            means = stds = np.zeros(0)
            n = np.zeros(0, dtype=np.int64)
        panels.append({"sensor": sensor, "channel": log_.signal_names[channel], "channel_index": channel,
                       "x_counts": x, "y": y, "bins": bins, "mean": means, "std": stds, "n": n})
    return {"n_points": int(mask.sum()), "unit": CORRECTION_UNIT.get(log_.space, ""), "panels": panels}


def intervention_runs(intervening: np.ndarray, *, merge_gap_ticks: int = 10) -> list[tuple[int, int]]:
    """(start, end_exclusive) row ranges of intervening, runs closer than ``merge_gap_ticks`` merged."""
    runs: list[tuple[int, int]] = []
    on = np.flatnonzero(intervening)
    if on.size == 0:
        return runs
    start = prev = int(on[0])
    for i in on[1:]:
        i = int(i)
        if i - prev > merge_gap_ticks:
            runs.append((start, prev + 1))
            start = i
        prev = i
    runs.append((start, prev + 1))
    return runs


def _run_teacher(log_: WalkSessionLog, start: int, end: int) -> str | None:
    """The lease holder of an intervention run (the most frequent one), as hex, or None."""
    if log_.teacher_id is None:
        return None
    ids = log_.teacher_id[start:end]
    ids = ids[np.isfinite(ids)]
    if ids.size == 0:
        return None
    values, counts = np.unique(ids, return_counts=True)
    return f"{int(values[np.argmax(counts)]):08x}"


def intervention_plot_data(log_: WalkSessionLog, selection: Selection | None, cycle: WalkCycle | None = None, *,
                           max_windows: int | None = None, pad_ticks: int = 50,
                           window_ticks: int = INTERVENTION_WINDOW_TICKS,
                           sensors: tuple[str, ...] = DEFAULT_SENSORS) -> dict[str, Any]:
    """Corrections and sensors around every intervention, in time order.

    An intervention longer than ``window_ticks`` is drawn in consecutive windows of at most
    that many ticks (each with ``pad_ticks`` of context before and after), so a 25 s
    intervention stays readable; ``max_windows`` keeps only the first few windows (None: all).
    """
    runs = intervention_runs(log_.intervening)
    try:
        from tools.logs.selection import sensor_model

        mu, sd = sensor_model(log_, cycle)
    except ValueError:
        mu = sd = None
    cols = [SENSOR_INDEX[s] for s in sensors]
    windows = []
    for number, (a, b) in enumerate(runs, start=1):
        parts = max(1, -(-(b - a) // window_ticks))
        for part in range(parts):
            pa, pb = a + part * window_ticks, min(b, a + (part + 1) * window_ticks)
            lo, hi = max(0, pa - pad_ticks), min(len(log_), pb + pad_ticks)
            sl = slice(lo, hi)
            windows.append({
                "intervention": number, "part": (part + 1, parts), "run": (pa, pb), "rows": (lo, hi),
                "time_s": log_.time_s[sl], "received": log_.received[sl],
                "applied": log_.applied[sl], "intervening": log_.intervening[sl],
                "selected": selection.mask[sl] if selection is not None else np.zeros(hi - lo, dtype=bool),
                "sensors": list(sensors), "smoothed": log_.sensors_smoothed[sl][:, cols],
                "mu": None if mu is None else mu[sl][:, cols], "sigma": None if sd is None else sd[sl][:, cols],
                "teacher": _run_teacher(log_, a, b),
            })
    if max_windows is not None:
        windows = windows[:max_windows]
    return {"signal_names": log_.signal_names, "unit": CORRECTION_UNIT.get(log_.space, ""),
            "windows": windows, "n_interventions": len(runs), "window_ticks": window_ticks,
            "period_s": _median_period_s(log_)}


def _median_period_s(log_: WalkSessionLog) -> float:
    finite = log_.period_ms[np.isfinite(log_.period_ms)]
    return float(np.median(finite)) / 1e3 if finite.size else DEFAULT_NOMINAL_PERIOD_MS / 1e3


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")  # files only, never a window
    import matplotlib.pyplot as plt

    return plt


def _save(plt, fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def render_bands(data: dict[str, Any], path: Path, *, title: str = "") -> Path:
    plt = _pyplot()
    panels = data["panels"]
    fig, axes = plt.subplots(len(panels), 1, figsize=(8, 2.4 * len(panels)), sharex=True, squeeze=False)
    for ax, p in zip(axes[:, 0], panels):
        ax.fill_between(p["phase_axis"], p["lower"], p["upper"], color="tab:blue", alpha=0.2,
                        label=f"mu +- {data['k']:g} sigma")
        ax.plot(p["phase_axis"], p["mu"], color="tab:blue", lw=1.5, label="mu")
        ax.scatter(p["phase"], p["reading"], s=3, color="tab:red", alpha=0.35, label="session (smoothed)")
        ax.set_ylabel(f"{p['sensor']} ({SENSOR_UNIT[p['sensor']]})")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=7)
    axes[-1, 0].set_xlabel(f"walk phase t (control ticks into the cycle, 0..{data['cycle_length'] - 1})")
    fig.suptitle(title or "sensor model over the walk cycle (cf. thesis fig. 4.3)", fontsize=10)
    return _save(plt, fig, path)


def render_normal_fits(data: dict[str, Any], path: Path, *, title: str = "") -> Path:
    plt = _pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), squeeze=False)
    for ax, p in zip(axes.ravel(), data["panels"]):
        ax.scatter(p["x_counts"], p["y"], s=4, color="0.5", alpha=0.4, label="selected corrections")
        if len(p["bins"]):
            # One bin is one count wide and stands alone: points with error bars, no line between bins.
            ax.errorbar(p["bins"], p["mean"], yerr=p["std"], fmt="o", ms=3.5, color="tab:blue",
                        ecolor="tab:blue", elinewidth=1.0, capsize=2.5, label="per-bin mean +- sigma")
        ax.set_xlabel(f"{p['sensor']} (V2 counts, 1 count = 0.153 m/s^2)")
        ax.set_ylabel(f"{p['channel']} ({data.get('unit') or 'as received'})")
        ax.grid(alpha=0.3)
        ax.set_title(f"{p['sensor']} vs {p['channel']}", fontsize=9)
    axes[0, 0].legend(loc="best", fontsize=7)
    fig.suptitle(title or f"correction vs accelerometer, normal fit per bin ({data['n_points']} points; "
                 "cf. thesis fig. 4.14)", fontsize=10)
    return _save(plt, fig, path)


def intervention_pages(data: dict[str, Any], *, per_page: int = INTERVENTIONS_PER_PAGE) -> list[list[dict[str, Any]]]:
    """The windows of :func:`intervention_plot_data` in pages of at most ``per_page`` (one empty page if none)."""
    windows = data["windows"]
    return [windows[i:i + per_page] for i in range(0, len(windows), per_page)] or [[]]


def intervention_caption(data: dict[str, Any], page: list[dict[str, Any]], page_number: int, pages: int) -> str:
    """What a page draws, in words: which interventions, of how many, and how long ones are split."""
    n = data["n_interventions"]
    if not page:
        return "corrections and sensors around interventions: none in this session"
    first, last = page[0]["intervention"], page[-1]["intervention"]
    which = f"intervention {first}" if first == last else f"interventions {first}-{last}"
    shown = sum(1 for w in data["windows"] if w["part"][0] == 1)
    every = "every one" if shown == n else f"the first {shown}"
    window_s = data["window_ticks"] * data["period_s"]
    return (f"{which} of {n} ({every}; page {page_number} of {pages}); one longer than {window_s:.0f} s is "
            f"split into consecutive windows (part k/m); shaded: the teacher intervening\n"
            f"top: correction received per channel ({data['unit'] or 'as received'}), applied (dotted, "
            f"channel 0), selected ticks (green); bottom: sensor deviation from the model in sigma, "
            f"dashed +-{BAND_K:g}")


def render_interventions(data: dict[str, Any], path: Path, *, title: str = "",
                         per_page: int = INTERVENTIONS_PER_PAGE) -> list[Path]:
    """One PNG per page of at most ``per_page`` windows: ``path``, then ``<stem>_p2.png``, ..."""
    plt = _pyplot()
    pages = intervention_pages(data, per_page=per_page)
    written = []
    for number, page in enumerate(pages, start=1):
        page_path = path if number == 1 else path.with_name(f"{path.stem}_p{number}{path.suffix}")
        written.append(_render_intervention_page(plt, data, page, page_path,
                                                 title or intervention_caption(data, page, number, len(pages))))
    return written


def _render_intervention_page(plt, data: dict[str, Any], page: list[dict[str, Any]], path: Path, title: str) -> Path:
    cols = min(3, max(1, len(page)))
    rows = max(1, -(-len(page) // cols))
    fig = plt.figure(figsize=(5.0 * cols, 4.6 * rows + 0.6), layout="constrained")
    cells = fig.subfigures(rows, cols, squeeze=False, wspace=0.02, hspace=0.04)
    unit = data["unit"] or "as received"
    if not page:
        ax = cells[0, 0].subplots()
        ax.text(0.5, 0.5, "no interventions in this session", ha="center", va="center")
        ax.set_axis_off()
    for k, w in enumerate(page):
        top, bottom = cells.ravel()[k].subplots(2, 1, sharex=True)
        t = w["time_s"]
        for ch, name in enumerate(data["signal_names"]):
            top.plot(t, w["received"][:, ch], lw=1, label=name)
        top.plot(t, w["applied"][:, 0], "k:", lw=0.8, label="applied (ch 0)")
        sel_t = t[w["selected"]]
        if sel_t.size:
            top.plot(sel_t, np.zeros_like(sel_t), "|", color="tab:green", ms=6, label="selected")
        for ax in (top, bottom):
            ax.axvspan(t[w["run"][0] - w["rows"][0]], t[w["run"][1] - 1 - w["rows"][0]], color="orange", alpha=0.12)
            ax.grid(alpha=0.3)
        part, parts = w["part"]
        who = f", teacher {w['teacher']}" if w.get("teacher") else ""
        top.set_title(f"intervention {w['intervention']}" + (f", part {part}/{parts}" if parts > 1 else "")
                      + f"{who}: t = {t[0]:.1f}..{t[-1]:.1f} s", fontsize=9)
        top.set_ylabel(f"correction ({unit})")
        for ch, name in enumerate(w["sensors"]):
            if w["mu"] is not None and w["sigma"] is not None:
                z = (w["smoothed"][:, ch] - w["mu"][:, ch]) / np.maximum(w["sigma"][:, ch], 1e-9)
                bottom.plot(t, z, lw=1, label=name)
            else:
                bottom.plot(t, w["smoothed"][:, ch], lw=1, label=f"{name} ({SENSOR_UNIT[name]})")
        if w["mu"] is not None:
            bottom.axhline(BAND_K, color="r", lw=0.7, ls="--")
            bottom.axhline(-BAND_K, color="r", lw=0.7, ls="--")
            bottom.set_ylabel("(x - mu) / sigma")
        else:
            bottom.set_ylabel("smoothed sensor (units in legend)")
        bottom.set_xlabel("time since session start (s)")
        if k == 0:
            top.legend(fontsize=6, loc="upper left")
            bottom.legend(fontsize=6, loc="upper left")
    fig.suptitle(title, fontsize=9)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


@dataclass(frozen=True)
class Review:
    """What ``review_session`` produced: the summary, the PNGs, and the plots' input arrays."""

    summary: dict[str, Any]
    plots: list[Path]
    data: dict[str, Any] = field(default_factory=dict)
    selection: Selection | None = None


def review_log(log_: WalkSessionLog, out_dir: str | Path, *, cycle: WalkCycle | None = None,
               k_sigma: float = 3.0, window_ticks: int = 25,
               include: tuple[tuple[float, float], ...] = (), exclude: tuple[tuple[float, float], ...] = (),
               nominal_period_ms: float | None = None, stem: str = "session") -> Review:
    """Summarize a session and write its three PNGs into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    try:
        selection = select(log_, cycle, k_sigma=k_sigma, window_ticks=window_ticks, include=include, exclude=exclude)
    except ValueError as exc:
        log.warning("%s: no selection (%s)", log_.source, exc)
        selection = None
    # The pacer's own nominal period where it was logged; else the cycle's; else 50 Hz.
    nominal = (nominal_period_ms or log_.nominal_period_ms
               or (1e3 * cycle.period_s if cycle is not None else DEFAULT_NOMINAL_PERIOD_MS))
    summary = summarize(log_, selection, nominal_period_ms=nominal)
    data: dict[str, Any] = {}
    plots: list[Path] = []
    try:
        data["bands"] = band_plot_data(log_, cycle)
        plots.append(render_bands(data["bands"], out / f"{stem}_bands.png"))
    except ValueError as exc:
        log.warning("%s: no band plot (%s)", log_.source, exc)
    mask = selection.mask if selection is not None else log_.intervening & log_.has_correction
    data["normal_fits"] = normal_fit_plot_data(log_, mask)
    plots.append(render_normal_fits(data["normal_fits"], out / f"{stem}_normal_fits.png"))
    data["interventions"] = intervention_plot_data(log_, selection, cycle)
    plots.extend(render_interventions(data["interventions"], out / f"{stem}_interventions.png"))
    return Review(summary, plots, data, selection)


def review_session(path: str | Path, out_dir: str | Path | None = None, *, cycle: WalkCycle | None = None,
                   **kwargs: Any) -> Review:
    """Read a session .rrd and review it (plots into ``out_dir``, default ``<stem>_review`` beside it)."""
    path = Path(path)
    log_ = read_walk_log(path)
    out = Path(out_dir) if out_dir is not None else path.with_name(f"{path.stem}_review")
    return review_log(log_, out, cycle=cycle, stem=path.stem, **kwargs)


def viewer_command(rrd_path: str | Path, blueprint_path: str | Path | None = None) -> list[str]:
    """The command that opens the Rerun viewer on a recording (and a blueprint file, if any)."""
    import sys

    cmd = [sys.executable, "-m", "rerun", str(rrd_path)]
    if blueprint_path is not None:
        cmd.append(str(blueprint_path))
    return cmd


def write_blueprint(rrd_path: str | Path, out_path: str | Path) -> Path:
    """The daemon's layout (``robot_side.recording.blueprint``) as an .rbl for the recording's application id."""
    from rerun.chunk import RrdReader

    from robot_side.recording.blueprint import default_blueprint

    app_id = "mrmc"
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a file without a footer is this project's own (LogConfig.write_footer)
            recordings = RrdReader(rrd_path).recordings()
        if recordings:
            app_id = recordings[0].application_id
    except (RuntimeError, ValueError):
        pass  # a damaged file: the daemon's default id
    from robot_side.link.vocabulary import space_of_signals
    from tools.logs.reader import read_scalar_tables

    # The correction plot's unit follows the recording's space (its series names say which).
    names = read_scalar_tables(rrd_path, entities=set()).names.get("robot/correction/applied", ())
    out = Path(out_path)
    default_blueprint(space_of_signals(names) or "joint").save(app_id, str(out))
    return out


def open_viewer(rrd_path: str | Path, blueprint_dir: str | Path) -> list[str]:
    """Start the viewer on the recording with the daemon's layout; returns the command it ran.

    A damaged recording is first repaired into ``blueprint_dir`` (the viewer would stop at
    the first damaged message) and the repaired copy is opened.
    """
    import subprocess

    from tools.logs.reader import read_chunks
    from tools.logs.repair import repair

    _, recovery = read_chunks(rrd_path, entities=set())
    if recovery.damaged:
        repaired = Path(blueprint_dir) / f"{Path(rrd_path).stem}.repaired.rrd"
        result = repair(Path(rrd_path), repaired)
        log.warning("%s is damaged; the viewer opens the repaired copy %s (%d ticks, by %s)", rrd_path, repaired,
                    result["ticks_kept"], result["repaired_by"])
        rrd_path = repaired
    rbl = write_blueprint(rrd_path, Path(blueprint_dir) / f"{Path(rrd_path).stem}.rbl")
    cmd = viewer_command(rrd_path, rbl)
    # Detached: the viewer outlives this command, like ``rerun FILE`` from a shell.
    subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return cmd
