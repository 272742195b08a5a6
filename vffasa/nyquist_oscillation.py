"""Detect a control command that oscillates at the Nyquist frequency of the control rate.

A discrete-time loop whose per-tick gain is high in some direction has an eigenvalue near −1: a
mode that flips sign every tick. Inside the unit circle it is lightly damped and measurement
noise excites it; outside, the loop does not always diverge:
when the allocator's limits (friction cones, f_max, τ_max) bound the command, it settles into a
bounded oscillation that flips sign every tick. The robot then stands and even tracks, the run
ends "ok", and every metric looks plausible — while the commands alternate by tens of newtons
per tick and the QP relaxes most of its steps. This is what the paper's diagonal controller model
does on the MuJoCo plant with ``crocodile-full`` at 500 Hz (the yaw–torso direction, where the
diagonal of the inertia over-counts the true inertia about 13-fold, see
``docs/nyquist-oscillation.md``); at 1 kHz, or with the full model, it does not. On the rigid plant
the same law's alternating eigenvalue is −0.64 (``crocodile-full``): stable, but the paper's
noise makes it the command's largest component in the yaw channel.

The measure is spectral and needs no threshold on a physical amplitude: for each channel of the
commanded virtual force û (paper order, world-aligned), the share of its power (mean removed)
above 0.4 f_s, f_s the control rate,

    share = Σ_{f > 0.4 f_s} |U(f)|² / Σ_{f > 0} |U(f)|².

White measurement noise spreads its power evenly, so it gives about 0.2 (the band is a fifth of
[0, f_s/2]); a command that follows the references, pushes and noise filtered by the closed loop
gives less; a limit cycle at f_s/2 gives nearly 1. A run is flagged when the largest share over
the channels exceeds :data:`OSCILLATION_SHARE` = 0.5: more than half the command's power in a
fifth of its bandwidth. (A flagged run without noise is a limit cycle; with noise it can also be a
lightly damped alternating mode.) The amplitude of the alternating component,
the RMS of ¼ (u_k − 2 u_{k−1} + u_{k−2}) (exactly A for u_k = ±A), is reported beside it in the
channel's unit.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "NYQUIST_BAND",
    "OSCILLATION_SHARE",
    "alternating_amplitude",
    "nyquist_oscillation",
    "nyquist_share",
]

#: Lower edge of the Nyquist band, as a fraction of the control rate f_s.
NYQUIST_BAND = 0.4
#: A channel whose Nyquist-band share of power exceeds this oscillates at the Nyquist frequency.
OSCILLATION_SHARE = 0.5


def nyquist_share(signal: np.ndarray, band: float = NYQUIST_BAND) -> np.ndarray:
    """Share of each column's power (mean removed) at frequencies above ``band`` · f_s.

    Args:
        signal: (n,) or (n, channels) samples at a constant rate.
        band: Lower edge of the band as a fraction of the sampling rate (< 0.5).

    Returns:
        (channels,) shares in [0, 1]; 0 for a constant channel.
    """
    x = np.asarray(signal, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    x = x - x.mean(axis=0)
    power = np.abs(np.fft.rfft(x, axis=0)) ** 2
    n = x.shape[0]
    power[1 : (n + 1) // 2] *= 2.0  # one-sided spectrum: each interior bin stands for ±f (Parseval)
    freq = np.fft.rfftfreq(n)  # cycles per sample
    total = power[1:].sum(axis=0)
    high = power[freq > band].sum(axis=0)
    return np.divide(high, total, out=np.zeros_like(total), where=total > 0.0)


def alternating_amplitude(signal: np.ndarray) -> np.ndarray:
    """RMS of ¼ (u_k − 2 u_{k−1} + u_{k−2}) per column: A for a signal alternating ±A per tick."""
    x = np.asarray(signal, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if x.shape[0] < 3:
        return np.zeros(x.shape[1])
    d2 = 0.25 * (x[2:] - 2.0 * x[1:-1] + x[:-2])
    return np.sqrt(np.mean(d2**2, axis=0))


def nyquist_oscillation(
    u_hat_paper: np.ndarray, names: list[str] | tuple[str, ...], skip: int = 50
) -> dict[str, object]:
    """The ``nyquist_oscillation`` entry of :func:`vffasa.metrics.run_metrics`.

    Args:
        u_hat_paper: The run's commanded virtual force, paper order (n, m) [N m, N].
        names: The m coordinate names (the state each channel of û acts on).
        skip: Ticks left out at the start (the stand-up's first transient).

    Returns:
        ``nyquist_share`` (largest over channels), ``channel`` (its name), ``amplitude`` (its
        alternating amplitude [N m or N]) and ``detected`` (share > :data:`OSCILLATION_SHARE`);
        ``detected`` False and the share 0 for a run too short to tell (< 100 ticks after skip).
    """
    u = np.asarray(u_hat_paper, dtype=float)[skip:]
    finite = np.all(np.isfinite(u), axis=1)
    u = u[finite]
    if u.shape[0] < 100:
        return {"nyquist_share": 0.0, "channel": None, "amplitude": 0.0, "detected": False}
    share = nyquist_share(u)
    i = int(np.argmax(share))
    amp = alternating_amplitude(u[:, i])[0]
    return {
        "nyquist_share": float(share[i]),
        "channel": str(names[i]),
        "amplitude": float(amp),
        "detected": bool(share[i] > OSCILLATION_SHARE),
    }
