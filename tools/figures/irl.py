"""Figures of ``walter irl``: the fit (irl.png) and the recovery study (recovery.png)."""
from __future__ import annotations

import numpy as np

from tools.figures.common import plt, save

_COLORS = {"litter": "tab:purple", "obstacle": "tab:blue", "walkway": "tab:green"}


def irl_figure(result: dict, path) -> None:
    """Top: log L over (weight, discount) of each module, the others at the estimate
    (estimate ×, truth ★ when known). Bottom: estimates with 95 % intervals vs the truth."""
    modules = result["modules"]
    ref_key = "truth" if result.get("truth") else "configured"
    ref = result.get(ref_key) or {}
    truth = ref.get("estimates", {})
    ref_label = "truth" if ref_key == "truth" else "configured (train run)"
    surf = result.get("surfaces") or {}
    top = bool(surf)
    fig, axes = plt.subplots(1 + top, max(len(modules), 2), figsize=(5.2 * max(len(modules), 2), 4 + 4.2 * top),
                             squeeze=False, layout="constrained")
    if top:
        for ax, m in zip(axes[0], modules):
            s = surf[m]
            ll = np.asarray(s["ll"])
            rel = ll - ll.max()
            im = ax.contourf(s["weight"], s["discount"], np.maximum(rel, -60),
                             levels=np.linspace(-60, 0, 21), cmap="viridis")
            ax.contour(s["weight"], s["discount"], rel, levels=[-3.0], colors="w", linewidths=1.2)
            fig.colorbar(im, ax=ax, label="log L − max of the grid (floor −60)")
            e = result["estimates"][m]
            ax.plot(e["weight_over_tau"] * result["temperature"], e["discount"], "x", color="r", ms=9,
                    mew=2, label="estimate")
            if m in truth and ref.get("temperature"):
                ax.plot(truth[m]["weight"] * result["temperature"] / ref["temperature"],
                        truth[m]["discount"], "*", color="orange", ms=12, label=ref_label)
            ax.set_xlabel(f"{m} weight (others fixed; estimate's temperature)")
            ax.set_ylabel(f"{m} discount")
            ax.set_title(f"{m}: log-likelihood (white: −3)", fontsize=10)
            ax.legend(fontsize=8, loc="lower right")
        for ax in axes[0][len(modules):]:
            ax.axis("off")
    x = np.arange(len(modules))
    for ax, key, label in ((axes[-1][0], "weight", "weight (normalised: sum = number of modules)"),
                           (axes[-1][1], "discount", "discount")):
        est = np.array([result["estimates"][m][key] for m in modules])
        cis = [result["estimates"][m][f"{key}_ci95"] for m in modules]
        for i, c in enumerate(cis):  # percentile intervals need not contain the estimate
            if c:
                ax.vlines(x[i] - 0.08, c[0], c[1], color="k", lw=1.5)
                ax.hlines(c, x[i] - 0.14, x[i] - 0.02, color="k", lw=1.5)
        ax.plot(x - 0.08, est, "o", color="k",
                label="estimate (95 % bootstrap CI)" if any(cis) else "estimate")
        if truth:
            ax.plot(x + 0.08, [truth[m][key] for m in modules], "*", color="orange", ms=12,
                    label=ref_label)
        ax.set_xticks(x, modules)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    for ax in axes[-1][2:]:
        ax.axis("off")
    fig.suptitle(f"walter irl: {result['n_episodes']} episodes, {result['n_steps']} steps, "
                 f"temperature {result['temperature']:.3g}", fontsize=11)
    save(fig, path)


def recovery_figure(study: dict, path) -> None:
    """Recovery error vs number of episodes: every draw × module (thin), the median (bold),
    the done-when thresholds (dashed: 10 % relative weight, 0.05 discount)."""
    ns = sorted(int(n) for n in study["summary"])
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.4), layout="constrained")
    for ax, key, thr, label in ((axes[0], "weight_relative", 0.10, "relative weight error |ŵ − w| / w"),
                                (axes[1], "discount_absolute", 0.05, "discount error |γ̂ − γ|")):
        for dr in study["draws"]:
            for m in dr["fits"][str(ns[0])]["errors"]:
                ys = [dr["fits"][str(n)]["errors"][m][key] for n in ns]
                ax.plot(ns, ys, "-o", color=_COLORS.get(m, "grey"), alpha=0.35, lw=0.8, ms=3)
        med = [study["summary"][str(n)][f"{key}_median"] for n in ns]
        worst = [study["summary"][str(n)][f"{key}_max"] for n in ns]
        ax.plot(ns, med, "-", color="k", lw=2.2, label="median over draws × modules")
        ax.plot(ns, worst, "--", color="k", lw=1.2, label="worst")
        ax.axhline(thr, color="r", ls=":", lw=1.2, label=f"target {thr:g}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xticks(ns, [str(n) for n in ns])
        ax.set_xticks([], minor=True)
        ax.set_xlabel("episodes fitted (325 steps each)")
        ax.set_title(label, fontsize=10)
        ax.grid(alpha=0.3, which="both")
    for m, c in _COLORS.items():
        axes[0].plot([], [], "-o", color=c, alpha=0.6, ms=3, label=m)
    axes[0].legend(fontsize=8)
    cfg = study["config"]
    fig.suptitle(f"recovery of {len(study['draws'])} random draws (weights log-U[{cfg['true_weight_min']:g}, "
                 f"{cfg['true_weight_max']:g}], discounts U[{cfg['true_discount_min']:g}, {cfg['true_discount_max']:g}], "
                 f"τ = {cfg['tau']:g})", fontsize=10)
    save(fig, path)
