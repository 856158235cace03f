"""Power against reliability over the path-rotation bandwidth omega_0r (paper Fig.
power_gain_over_reliab_loss): a faster transition to traction gains power and loses
reliability.

A point of a profile is one subset-simulation study (its ``summary.json``: p_f and c.o.v.
of a rupture per pumping cycle) and one Monte Carlo campaign (its ``campaign.json``: the
mean power of its pumping cycles) at the same omega_0r, the number each of them records
(:func:`..awe.study_omega_0r`). Gains and probability ratios are taken against the
reference omega_0r of each profile (0.05 rad/s, the paper's).

    kiteguard tradeoff --out DIR PROFILE=SS_DIR:MC_DIR [...]

writes ``DIR/tradeoff.json``, ``DIR/tradeoff.md`` and ``DIR/tradeoff.png``.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

from kiteguard.fmus.common.vehicle import OMEGA_0R

from ..awe import study_omega_0r
from ..runs.layout import StudyLayout

REFERENCE_OMEGA = OMEGA_0R  # rad/s, the paper's omega_0r, the controller's default
PAPER = {0.05: (0.0, 2e-7), 0.075: (0.28, 1.9e3 * 2e-7), 0.1: (0.33, 1.3e4 * 2e-7)}
"""The paper's points: omega_0r -> (relative power gain, p_f per cycle)."""


@dataclass(frozen=True)
class Point:
    """One profile at one omega_0r."""

    profile: str
    omega_0r: float
    p_f: float
    p_f_cov: float | None
    power_W: float
    power_se_W: float  # standard error of the mean cycle power
    cycles: int


def point(profile: str, ss_dir: Path, mc_dir: Path) -> Point:
    """The point of a subset simulation and a campaign run at the same omega_0r."""
    summary = json.loads(StudyLayout(ss_dir).summary.read_text())
    campaign = json.loads(StudyLayout(mc_dir).campaign.read_text())
    omega, omega_mc = study_omega_0r(summary), study_omega_0r(campaign)
    if not math.isclose(omega, omega_mc):
        raise ValueError(f"{ss_dir} ran at omega_0r {omega}, {mc_dir} at {omega_mc}")
    power, cycles = campaign["cycle_power_W"], campaign["cycles"]
    return Point(profile, omega, summary["p_f"], summary["cov"], power["mean"],
                 power["std"] / math.sqrt(cycles) if cycles else math.nan, cycles)


def relative(points: list[Point]) -> list[dict]:
    """Each point with its power gain and p_f ratio against its profile's reference."""
    rows = []
    for p in points:
        ref = next((q for q in points if q.profile == p.profile
                    and math.isclose(q.omega_0r, REFERENCE_OMEGA)), None)
        gain = p.power_W / ref.power_W - 1.0 if ref else None
        ratio = p.p_f / ref.p_f if ref and ref.p_f > 0 else None
        rows.append({**asdict(p), "power_gain": gain, "p_f_ratio": ratio})
    return rows


def markdown(rows: list[dict]) -> str:
    """The table, with the paper's points beside."""
    lines = ["| profile | omega_0r (rad/s) | p_f per cycle (c.o.v.) | mean cycle power (W, cycles) "
             "| power gain | p_f ratio | paper: gain, p_f |",
             "|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (r["profile"], r["omega_0r"])):
        paper = PAPER.get(r["omega_0r"])
        cov = f"{r['p_f_cov']:.2f}" if r["p_f_cov"] is not None else "-"
        gain = f"{100 * r['power_gain']:+.1f} %" if r["power_gain"] is not None else "-"
        ratio = f"{r['p_f_ratio']:.3g}" if r["p_f_ratio"] is not None else "-"
        lines.append(f"| {r['profile']} | {r['omega_0r']:g} | {r['p_f']:.3g} ({cov}) | "
                     f"{r['power_W']:.0f} +- {r['power_se_W']:.0f} ({r['cycles']}) | {gain} | "
                     f"{ratio} | " + (f"{100 * paper[0]:+.0f} %, {paper[1]:.2g}" if paper
                                      else "-") + " |")
    return "\n".join(lines) + "\n"


def figure(rows: list[dict], path: Path) -> Path:
    """Relative power gain against p_f per cycle, every profile and the paper's points."""
    from .. import figures

    fig = figures.figure(figsize=(6.4, 4.2))
    ax = fig.subplots()
    for profile in sorted({r["profile"] for r in rows}):
        mine = sorted((r for r in rows if r["profile"] == profile and r["power_gain"] is not None),
                      key=lambda r: r["omega_0r"])
        ax.plot([r["p_f"] for r in mine], [100 * r["power_gain"] for r in mine], "o-",
                label=f"{profile} profile")
        for r in mine:
            ax.annotate(f"{r['omega_0r']:g}", (r["p_f"], 100 * r["power_gain"]),
                        textcoords="offset points", xytext=(4, 4), fontsize=8)
    ax.plot([v[1] for v in PAPER.values()], [100 * v[0] for v in PAPER.values()], "k^--",
            label="paper")
    ax.set_xscale("log")
    ax.set_xlabel("p_f: rupture (> 2 kN) per pumping cycle")
    ax.set_ylabel("power gain against omega_0r = 0.05 rad/s (%)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    return figures.save(fig, path, dpi=120)


def write(points: list[Point], out: Path) -> Path:
    """Write ``out/tradeoff.json``, ``tradeoff.md`` and ``tradeoff.png``; return the figure."""
    rows = relative(points)
    out.mkdir(parents=True, exist_ok=True)
    (out / "tradeoff.json").write_text(json.dumps(rows, indent=1) + "\n")
    (out / "tradeoff.md").write_text(markdown(rows))
    return figure(rows, out / "tradeoff.png")
