"""Paper 4's figures (smfo2023), from an Outcome's runs: the reconstructions of the SMCO and
the SMFO superimposed on the disturbance (Figs. 9-11), their running MSE (Figs. 12-14) and
their running FPM and SPM (Figs. 15-17), one row per disturbance xi_1..xi_3. The running
indices are those of the claims: moments of the error e = xi_hat - xi from t = 0 to t."""

from __future__ import annotations

import numpy as np

from mavobs.experiments.smfo2023 import NAME, SHAPES, out_channel

STYLES = (("smco", "-"), ("smfo", "--"))


def running(e: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(MSE, FPM, SPM) of e[0..k] for every k, (N,) each."""
    n = np.arange(1, e.size + 1)
    mse = np.cumsum(e * e) / n
    fpm = np.cumsum(e) / n
    return mse, fpm, np.maximum(mse - fpm * fpm, 0.0)


def _errors(out, shape):
    for name, style in STYLES:
        key = f"{shape}_{name}"
        if key in out.runs:
            res, xh = out.runs[key]
            yield name, style, res, xh, xh - res.xi[:, out_channel(res)]


def plot(out, out_dir) -> list:
    from mavobs.experiments import plots

    paths = []
    if not out.runs:
        return paths
    fig, ax = plots.grid(3, 1, f"{NAME}: disturbance reconstruction, SMCO vs SMFO "
                         "(cf. Figs. 9-11)", height=2.6)
    for i, shape in enumerate(SHAPES):
        drawn = False
        for name, style, res, xh, _e in _errors(out, shape):
            if not drawn:
                ax[i, 0].plot(res.t, res.xi[:, out_channel(res)], "k", lw=1.5, label="xi")
                drawn = True
            ax[i, 0].plot(res.t, xh, style, label=name.upper())
        ax[i, 0].set_ylabel(f"xi_{i + 1} ({shape})")
        ax[i, 0].legend(fontsize=7)
    paths.append(plots.save(fig, out_dir, f"{NAME}_reconstruction"))
    fig, ax = plots.grid(3, 1, f"{NAME}: running MSE of the reconstruction (cf. Figs. 12-14)",
                         height=2.6)
    for i, shape in enumerate(SHAPES):
        for name, style, res, _xh, e in _errors(out, shape):
            ax[i, 0].plot(res.t, running(e)[0], style, label=name.upper())
        ax[i, 0].set_ylabel(f"MSE xi_{i + 1}")
        ax[i, 0].legend(fontsize=7)
    paths.append(plots.save(fig, out_dir, f"{NAME}_mse"))
    fig, ax = plots.grid(3, 2, f"{NAME}: running FPM and SPM of the reconstruction error "
                         "(cf. Figs. 15-17)", height=2.6)
    for i, shape in enumerate(SHAPES):
        for name, style, res, _xh, e in _errors(out, shape):
            _mse, fpm, spm = running(e)
            ax[i, 0].plot(res.t, fpm, style, label=f"FPM {name.upper()}")
            ax[i, 1].plot(res.t, spm, style, label=f"SPM {name.upper()}")
        ax[i, 0].set_ylabel(f"FPM xi_{i + 1}")
        ax[i, 1].set_ylabel(f"SPM xi_{i + 1}")
        ax[i, 0].legend(fontsize=7)
        ax[i, 1].legend(fontsize=7)
    paths.append(plots.save(fig, out_dir, f"{NAME}_fpm_spm"))
    return paths
