"""The plot styles shared by the run report and the phase sweep.

Colours from the Okabe-Ito palette (distinguishable with the common colour-vision
deficiencies) and each curve with its own line style and marker, so the plots also read in
greyscale. Matplotlib keyword arguments, nothing imported.
"""

MEASURED = {'color': '#000000', 'linestyle': '-', 'marker': 'o'}
DELTA_ONE = {'color': '#0072B2', 'linestyle': '--', 'marker': 's'}
FITTED = {'color': '#D55E00', 'linestyle': '-.', 'marker': '^'}
COMMANDED = {'color': '#009E73', 'linestyle': ':', 'marker': 'd'}
EXCLUDED = {'color': '#999999', 'linestyle': 'none', 'marker': 'x'}
OUTLINE = '#56B4E9'  # link outlines on the path plot
GOAL = '#CC79A7'  # the steering's goals and poses at the cycle boundaries


def line(style: dict) -> dict:
    """The style as a line without markers."""
    return {'color': style['color'], 'linestyle': style['linestyle']}


def points(style: dict, filled: bool = True) -> dict:
    """The style as markers without a line (hollow when not filled)."""
    face = style['color'] if filled else 'none'
    return {
        'color': style['color'],
        'linestyle': 'none',
        'marker': style['marker'],
        'markerfacecolor': face,
    }
