"""The report's numbers as text: the run header, the headline numbers with their
uncertainties, and the symbols they use. From the summary (run_analysis) alone."""

from __future__ import annotations

import math
import textwrap

SYMBOLS = (
    (
        'dx, dy',
        'net displacement of the base link over one cycle, in its body frame at the '
        'cycle start (x forward along the base link) [m]',
    ),
    ('dyaw', 'net rotation of the base link over one cycle [rad]'),
    ('d', 'distance per cycle, sqrt(dx^2 + dy^2) [m]'),
    ('L', 'swimmer length, tip to tip when straight [m]'),
    ('delta', "added-mass factor: the links carry delta times the perfect fluid's added mass"),
    ('mean +- std (n)', 'mean and sample standard deviation over n usable cycles'),
    ('stderr', 'standard error of a fitted value (Jacobian and residual variance)'),
    ('residual rms', 'rms over usable cycles of model minus measured dx and dy at the fit [m]'),
    ('noise rms', 'rms of a per-cycle dx or dy expected from the mocap noise alone [m]'),
    ('lag', 'time by which a measured joint angle follows its command (fundamental) [s]'),
    ('amplitude ratio', 'measured over commanded joint amplitude (fundamental)'),
    ('usable cycle', 'full amplitude, steady gait and frequency around it, mocap gaps <= 0.25 s'),
)


def uncertain(value: float, error: float, scale: float = 1.0, unit: str = '') -> str:
    """value +- error with the error at two significant figures and the value to match."""
    unit = f' {unit}' if unit else ''
    if not math.isfinite(value):
        return f'n/a{unit}'
    v, e = value * scale, abs(error * scale) if math.isfinite(error) else math.nan
    if not math.isfinite(e):
        return f'{v:.4g}{unit} (no error estimate)'
    if e == 0 or e < 1e-9 * abs(v):
        return f'{v:.6g}{unit} (+- {e:.1g})'
    decimals = 1 - math.floor(math.log10(e))
    if decimals > 12 or decimals < -6:
        return f'{v:.4g} +- {e:.2g}{unit}'
    decimals = max(decimals, 0)
    return f'{v:.{decimals}f} +- {e:.{decimals}f}{unit}'


def measure_text(s: dict, scale: float = 1e3, unit: str = 'mm') -> str:
    """A stats() entry as mean +- std (n = ...)."""
    return f'{uncertain(s["mean"], s["std"], scale, unit)} (n = {s["n"]})'


def header_text(s: dict) -> str:
    """Which run: id, date, session, robot, gait, deltas, recording."""
    r = s['run']
    g = r['gait']
    parts = [f'{g.get("family")}']
    for key, label in (
        ('amplitude_rad', 'amplitude'),
        ('phase_rad', 'phase'),
        ('offset_rad', 'offset'),
    ):
        if g.get(key) is not None:
            parts.append(f'{label} {g[key]:.4g} rad')
    if g.get('frequency_hz') is not None:
        parts.append(f'{g["frequency_hz"]:.4g} Hz')
    deltas = [f'model node delta {r["model_node_delta"]:.4g}'] if r['model_node_delta'] else []
    if r['pool_delta'] is not None:
        deltas.append(f'simulated pool delta {r["pool_delta"]:.4g}')
    return (
        f'Run {r["run_id"]} ({r["date_utc"]} UTC): session {r["session"]}, robot {r["robot"]}\n'
        f'gait {", ".join(parts)}\n'
        + (', '.join(deltas) + '\n' if deltas else '')
        + f'recording {r["recording"]}'
    )


def summary_rows(s: dict) -> list[tuple[str, str]]:
    """The headline numbers as (quantity, value), each value with its uncertainty."""
    f = s['fitted_delta']
    excluded = ', '.join(f'{c["cycle"]} ({c["reason"]})' for c in s['cycles_excluded'])
    rows = [
        ('usable cycles', f'{s["cycles_used"]} of {s["cycles_total"]}'),
        ('excluded cycles', excluded or 'none'),
        (
            'run',
            f'{s["duration_s"]:.1f} s, {s["samples"]["received"]} mocap states '
            f'({s["samples"]["invalid"]} invalid)',
        ),
        (
            'measured dx per cycle',
            f'{measure_text(s["dx_per_cycle_m"])} '
            f'= {s["dx_per_cycle_m"]["mean"] / s["length_m"]:.4g} L',
        ),
        ('measured d per cycle', measure_text(s['d_per_cycle_m'])),
        (
            'measured dyaw per cycle',
            measure_text(s['dyaw_per_cycle_rad'], 180 / math.pi, 'deg'),
        ),
        ('model, delta = 1', f'dx {measure_text(s["model_delta1"]["dx_per_cycle_m"])}'),
        ('model, fitted delta', f'dx {measure_text(s["model_fitted"]["dx_per_cycle_m"])}'),
        (
            'fitted delta',
            f'{uncertain(f["value"], f["stderr"])} (stderr)'
            + (' AT ITS BOUND' if f['at_bound'] else ''),
        ),
        ('residual rms', f'{s["residual_rms_m"] * 1e3:.2g} mm'),
        ('noise rms', f'{s["noise_rms_m"] * 1e3:.2g} mm'),
    ]
    rows += [(j['joint'], joint_text(j)) for j in s['joints']]
    return rows + [('WARNING', w) for w in s['warnings']]


def joint_text(joint: dict) -> str:
    """A summary.json joints entry: how the joint follows its command."""
    return f'amplitude ratio {joint["amplitude_ratio"]:.3f}, lag {joint["lag_s"] * 1e3:.0f} ms'


def summary_text(s: dict) -> str:
    """The headline numbers, one "quantity: value" a line, the values aligned."""
    return '\n'.join(f'{quantity + ":":<24} {value}' for quantity, value in summary_rows(s))


def symbols_text() -> str:
    """Every symbol the report uses, with its meaning."""
    return '\n'.join(f'{name}: {meaning}' for name, meaning in SYMBOLS)


def wrap(text: str, width: int) -> str:
    """Each line filled to `width`, its continuations indented."""
    return '\n'.join(
        textwrap.fill(line, width, subsequent_indent='    ') for line in text.splitlines()
    )
