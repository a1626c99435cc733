"""The shipped viewer layouts: a Foxglove layout per prototype and an RViz config.

    python -m swimmer_bringup.view.layouts [--namespace NS] [--out DIR]

writes swimmer_<N>link.foxglove.json (N = 3, 5) and swimmer.rviz for the robot namespace
(default the shipped sessions': /swimmer, /swimmer_5link; another for another session).
The Foxglove layout is the app's import format (Layouts > Import from file):

- 3D (fixed frame `pool`, top-down): the pool walls, the measured (green) and predicted
  (orange) link outlines, the TF frames of both swimmers, the measured path and the
  open-loop predicted path.
- Plots of x, y and yaw of the body, measured against predicted (ModelPrediction).
- Joint angles (mocap) against the setpoints (gait generator), per joint.
- Per-cycle dx, measured against predicted (CycleSummary), one point per cycle.
- Diagnostics: the summary of /diagnostics (driver, bridge, recorder, live view).

`panel_topics()` lists what each panel reads, for the test that checks it against a
recording. Pure: no ROS, no Foxglove.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import yaml

MEASURED_COLOR = '#1fb24c'
PREDICTED_COLOR = '#ff8000'
SETPOINT_COLOR = '#5b8def'
POOL_CENTRE = (2.005, 0.755)  # [m] the camera's target: the middle of the 4.01 x 1.51 m pool
JOINTS = {3: ('joint_1', 'joint_2'), 5: ('joint_1', 'joint_2', 'joint_3', 'joint_4')}
NAMESPACES = {3: '/swimmer', 5: '/swimmer_5link'}  # ros.namespace of the shipped sessions


def topics(namespace: str) -> dict[str, str]:
    """The topics the layouts read, by role."""
    ns = namespace.rstrip('/')
    return {
        'state': f'{ns}/state',
        'setpoints': f'{ns}/joint_setpoints',
        'prediction': f'{ns}/prediction',
        'cycles': f'{ns}/cycles',
        'outlines': f'{ns}/outlines',
        'walls': f'{ns}/pool_walls',
        'path': f'{ns}/path',
        'predicted_path': f'{ns}/predicted/path',
        'odometry': f'{ns}/odometry',
        'predicted_odometry': f'{ns}/predicted/odometry',
        'diagnostics': '/diagnostics',
        'tf': '/tf',
        'tf_static': '/tf_static',
    }


def _series(value: str, label: str, color: str, dashed: bool = False) -> dict:
    series = {
        'value': value,
        'enabled': True,
        'timestampMethod': 'headerStamp',
        'label': label,
        'color': color,
    }
    if dashed:
        series['lineStyle'] = 'dashed'
    return series


def _plot(title: str, paths: list[dict], **extra) -> dict:
    return {
        'paths': paths,
        'showXAxisLabels': True,
        'showYAxisLabels': True,
        'showLegend': True,
        'legendDisplay': 'floating',
        'isSynced': True,
        'xAxisVal': 'timestamp',
        'sidebarDimension': 240,
        'foxglovePanelTitle': title,
        **extra,
    }


def _three_d(t: dict[str, str]) -> dict:
    line = {'visible': True, 'type': 'line', 'lineWidth': 0.006}
    return {
        'cameraState': {
            'perspective': False,
            'distance': 5.0,
            'phi': 0.0,
            'thetaOffset': 90.0,
            'target': [0.0, 0.0, 0.0],
            'targetOffset': [*POOL_CENTRE, 0.0],
            'targetOrientation': [0.0, 0.0, 0.0, 1.0],
            'fovy': 45.0,
            'near': 0.01,
            'far': 100.0,
        },
        'followMode': 'follow-none',
        'followTf': 'pool',
        'scene': {'transforms': {'showLabel': False, 'axisScale': 0.4, 'lineWidth': 1.0}},
        'transforms': {},
        'topics': {
            t['walls']: {'visible': True},
            t['outlines']: {'visible': True},
            t['path']: {**line, 'gradient': [MEASURED_COLOR, MEASURED_COLOR]},
            t['predicted_path']: {**line, 'gradient': [PREDICTED_COLOR, PREDICTED_COLOR]},
        },
        'layers': {
            'grid': {
                'visible': True,
                'frameId': 'pool',
                'size': 5,
                'divisions': 25,
                'lineWidth': 0.5,
                'color': '#24248e40',
                'position': [*POOL_CENTRE, 0.0],
                'rotation': [0, 0, 0],
                'layerId': 'foxglove.Grid',
            }
        },
        'publish': {'type': 'point'},
        'imageMode': {},
    }


def foxglove_layout(namespace: str, joints: tuple[str, ...]) -> dict:
    """The Foxglove layout (import format) for a robot with these joints."""
    t = topics(namespace)
    pose_plots = {
        f'Plot!{axis}': _plot(
            f'{axis}: measured vs predicted [{unit}]',
            [
                _series(f'{t["prediction"]}.measured.{field}', 'measured', MEASURED_COLOR),
                _series(f'{t["prediction"]}.predicted.{field}', 'predicted', PREDICTED_COLOR),
            ],
        )
        for axis, field, unit in (('x', 'x', 'm'), ('y', 'y', 'm'), ('yaw', 'theta', 'rad'))
    }
    joint_paths = []
    for index, name in enumerate(joints):
        joint_paths += [
            _series(f'{t["state"]}.joint_angles[{index}]', f'{name} measured', MEASURED_COLOR),
            _series(
                f'{t["setpoints"]}.position[{index}]', f'{name} setpoint', SETPOINT_COLOR, True
            ),
        ]
    dx = _plot(
        'per-cycle dx: measured vs predicted [m]',
        [
            {**_series(f'{t["cycles"]}.measured_dx', 'measured', MEASURED_COLOR), 'showLine': True},
            {
                **_series(f'{t["cycles"]}.predicted_dx', 'predicted', PREDICTED_COLOR),
                'showLine': True,
            },
        ],
    )
    for series in dx['paths']:  # a CycleSummary has no header: plot at its receipt
        series['timestampMethod'] = 'receiveTime'
    config = {
        '3D!swimmer': _three_d(t),
        **pose_plots,
        'Plot!joints': _plot('joint angles vs setpoints [rad]', joint_paths),
        'Plot!dx': dx,
        'DiagnosticSummary!diagnostics': {
            'minLevel': 0,
            'pinnedIds': [],
            'hardwareIdFilter': '',
            'topicToRender': t['diagnostics'],
            'sortByLevel': True,
        },
    }
    layout = {
        'direction': 'row',
        'first': {
            'direction': 'column',
            'first': '3D!swimmer',
            'second': 'Plot!joints',
            'splitPercentage': 62,
        },
        'second': {
            'direction': 'column',
            'first': {
                'direction': 'column',
                'first': 'Plot!x',
                'second': {'direction': 'column', 'first': 'Plot!y', 'second': 'Plot!yaw'},
                'splitPercentage': 33,
            },
            'second': {
                'direction': 'column',
                'first': 'Plot!dx',
                'second': 'DiagnosticSummary!diagnostics',
            },
            'splitPercentage': 62,
        },
        'splitPercentage': 55,
    }
    return {
        'configById': config,
        'globalVariables': {},
        'userNodes': {},
        'playbackConfig': {'speed': 1},
        'layout': layout,
    }


def _rviz_topic(value: str, latched: bool = False) -> dict:
    return {
        'Value': value,
        'Depth': 1 if latched else 10,
        'History Policy': 'Keep Last',
        'Reliability Policy': 'Reliable',
        'Durability Policy': 'Transient Local' if latched else 'Volatile',
    }


def rviz_config(namespace: str) -> dict:
    """An RViz 2 config: fixed frame pool, top-down, the same scene as the Foxglove 3D panel."""
    t = topics(namespace)

    def path(name: str, topic: str, rgb: str) -> dict:
        return {
            'Class': 'rviz_default_plugins/Path',
            'Name': name,
            'Enabled': True,
            'Color': rgb,
            'Line Style': 'Lines',
            'Topic': _rviz_topic(topic),
        }

    displays = [
        {
            'Class': 'rviz_default_plugins/Grid',
            'Name': 'Grid',
            'Enabled': True,
            'Reference Frame': 'pool',
            'Cell Size': 0.2,
            'Plane Cell Count': 25,
            'Offset': {'X': POOL_CENTRE[0], 'Y': POOL_CENTRE[1], 'Z': 0},
        },
        {
            'Class': 'rviz_default_plugins/TF',
            'Name': 'TF',
            'Enabled': True,
            'Show Names': False,
            'Show Axes': True,
            'Show Arrows': False,
            'Marker Scale': 0.4,
        },
        {
            'Class': 'rviz_default_plugins/MarkerArray',
            'Name': 'Pool walls',
            'Enabled': True,
            'Topic': _rviz_topic(t['walls'], latched=True),
        },
        {
            'Class': 'rviz_default_plugins/MarkerArray',
            'Name': 'Swimmer outlines (measured, predicted)',
            'Enabled': True,
            'Topic': _rviz_topic(t['outlines']),
        },
        path('Measured path', t['path'], '31; 178; 76'),
        path('Predicted path (open loop)', t['predicted_path'], '255; 128; 0'),
    ]
    return {
        'Panels': [
            {'Class': 'rviz_common/Displays', 'Name': 'Displays'},
            {'Class': 'rviz_common/Views', 'Name': 'Views'},
        ],
        'Visualization Manager': {
            'Class': '',
            'Displays': displays,
            'Enabled': True,
            'Global Options': {
                'Background Color': '48; 48; 48',
                'Fixed Frame': 'pool',
                'Frame Rate': 30,
            },
            'Name': 'root',
            'Tools': [{'Class': 'rviz_default_plugins/MoveCamera'}],
            'Value': True,
            'Views': {
                'Current': {
                    'Class': 'rviz_default_plugins/TopDownOrtho',
                    'Name': 'Current View',
                    'Scale': 200,
                    'X': POOL_CENTRE[0],
                    'Y': POOL_CENTRE[1],
                    'Target Frame': 'pool',
                    'Value': 'TopDownOrtho (rviz_default_plugins)',
                },
                'Saved': None,
            },
        },
        'Window Geometry': {'Height': 900, 'Width': 1400},
    }


def panel_topics(layout: dict) -> dict[str, list[tuple[str, str]]]:
    """Per Foxglove panel id, the (topic, message path) pairs it reads ('' path: the whole
    message)."""
    used: dict[str, list[tuple[str, str]]] = {}
    for panel, config in layout['configById'].items():
        pairs = []
        for series in config.get('paths', []):
            topic, _, field = series['value'].partition('.')
            pairs.append((topic, field))
        pairs += [(topic, '') for topic in config.get('topics', {})]
        if 'topicToRender' in config:
            pairs.append((config['topicToRender'], ''))
        used[panel] = pairs
    return used


def write(out: Path, namespace: str | None = None) -> list[Path]:
    """Write the layouts into out, for the shipped sessions' namespaces or the one given;
    return their paths."""
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for links, joints in JOINTS.items():
        path = out / f'swimmer_{links}link.foxglove.json'
        layout = foxglove_layout(namespace or NAMESPACES[links], joints)
        path.write_text(json.dumps(layout, indent=2) + '\n')
        written.append(path)
    path = out / 'swimmer.rviz'
    path.write_text(yaml.safe_dump(rviz_config(namespace or NAMESPACES[3]), sort_keys=False))
    written.append(path)
    return written


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument(
        '--namespace', help="robot namespace of the topics (default: the shipped sessions')"
    )
    parser.add_argument('--out', type=Path, default=Path('.'), help='directory to write into')
    args = parser.parse_args(argv)
    for path in write(args.out, args.namespace):
        print(path)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
