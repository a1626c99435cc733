"""Swimmer geometry: validation, the paper's constructors, robot YAML, inertia, kinematics."""

import math
from pathlib import Path

import numpy as np
import pytest

from swimmer_model.config.robot import load_robot
from swimmer_model.config.schema import ConfigError
from swimmer_model.physics.geometry import GeometryError, Link, Swimmer
from swimmer_model.physics.kinematics import joint_positions, link_poses

CONFIG = Path(__file__).resolve().parents[2] / 'swimmer_bringup' / 'config'


@pytest.mark.parametrize(
    'a, b, l',
    [
        (0.0, 0.5, 1.0),
        (1.0, -0.5, 1.0),
        (1.0, 0.5, 0.9),
        (math.nan, 0.5, 1.0),
        (1.0, 0.5, math.inf),
    ],
)
def test_link_rejects_bad_sizes(a, b, l):  # noqa: E741
    with pytest.raises(GeometryError):
        Link(a, b, l)


@pytest.mark.parametrize('delta', [0.0, -0.1, 1.01, math.nan])
def test_swimmer_rejects_delta_outside_unit_interval(delta):
    with pytest.raises(GeometryError, match='delta'):
        Swimmer.uniform(3, 1.0, 0.5, 1.0, delta=delta)


@pytest.mark.parametrize('base', [-1, 3, 1.5])
def test_swimmer_rejects_bad_base_link(base):
    with pytest.raises(GeometryError, match='base_link'):
        Swimmer.uniform(3, 1.0, 0.5, 1.0, base_link=base)


def test_errors_are_value_errors():
    assert issubclass(GeometryError, ValueError)
    with pytest.raises(GeometryError):
        Swimmer((Link(1, 0.5, 1),), 0)
    with pytest.raises(GeometryError, match='eta'):
        Swimmer.three_link(1.2, 0.5)
    with pytest.raises(GeometryError, match='alpha'):
        Swimmer.three_link(0.3, 0.0)


def test_three_link_from_eta_alpha():
    swimmer = Swimmer.three_link(0.4, 0.25)
    assert swimmer.length == pytest.approx(1.0)
    assert 2 * swimmer.l[1] / swimmer.length == pytest.approx(0.4)
    np.testing.assert_allclose(swimmer.a, swimmer.l)
    np.testing.assert_allclose(swimmer.b, 0.25 * swimmer.a)
    assert swimmer.l[0] == swimmer.l[2] and swimmer.base_link == 1
    assert not swimmer.links_have_gaps


def test_paper_and_prototype_cases():
    five = Swimmer.paper_five_link()
    assert (five.n_links, five.base_link, five.length) == (5, 2, pytest.approx(11.0))
    assert five.links_have_gaps
    proto3, proto5 = Swimmer.prototype_three_link(), Swimmer.prototype_five_link()
    assert proto3.delta == proto5.delta == 0.05
    assert proto3.length == pytest.approx(6 * 0.175)
    assert proto5.length == pytest.approx(10 * 0.125)


def test_robot_yaml_matches_prototypes():
    three = load_robot(CONFIG / 'robot_3link.yaml').swimmer
    five = load_robot(CONFIG / 'robot_5link.yaml').swimmer
    assert three.links == Swimmer.prototype_three_link().links
    assert five.links == Swimmer.prototype_five_link().links
    assert (three.base_link, five.base_link, three.delta) == (1, 2, 0.05)


def test_robot_file_errors(tmp_path):
    bad = tmp_path / 'bad.yaml'
    link = '{name: a, a: 1, b: 0.5, l: 1}'
    joints = '[{name: j, lower: -1, upper: 1, max_rate: 6}]'
    for text, message in (
        ('robot: [unclosed', 'bad.yaml:1: not valid YAML'),
        (f'robot: {{name: r, delta: 1, links: [], joints: {joints}}}', 'robot.links: .*too few'),
        (
            f'robot: {{name: r, delta: 1, links: [{{a: 1, b: 0.5}}, {link}], joints: {joints}}}',
            r'robot.links\[0\]\.name: missing',
        ),
        (
            f'robot: {{name: r, delta: 1, links: [{{name: a, a: x, b: 0.5, l: 1}}, {link}], '
            f'joints: {joints}}}',
            r"robot.links\[0\]\.a: 'x' is not a number; allowed: a number > 0 m",
        ),
    ):
        bad.write_text(text)
        with pytest.raises(ConfigError, match=message):
            load_robot(bad)


def test_link_inertia_by_hand():
    """a = 2, b = 1, rho = 1, delta = 0.5: m = 2 pi, I = m*5/4, added pi*(1, 4, 9/8)/2."""
    swimmer = Swimmer((Link(2, 1, 2), Link(2, 1, 2)), 0, delta=0.5, density=1.0)
    m = 2 * math.pi
    expected = [m + 0.5 * math.pi * 1, m + 0.5 * math.pi * 4, m * 5 / 4 + 0.5 * math.pi * 9 / 8]
    np.testing.assert_allclose(swimmer.link_inertia()[0], expected)


def test_straight_chain_positions():
    swimmer = Swimmer.uniform(5, 1.0, 0.5, 1.1)
    poses = link_poses(swimmer, np.zeros(4))
    np.testing.assert_allclose(poses[:, 0], 2.2 * np.arange(-2, 3))
    np.testing.assert_allclose(poses[:, 1:], 0.0, atol=1e-15)
    np.testing.assert_allclose(joint_positions(swimmer, np.zeros(4))[:, 0], [-3.3, -1.1, 1.1, 3.3])


def test_bent_chain_positions():
    """Joint angles are beta_{j+1} - beta_j; every joint sits l from both neighbours."""
    swimmer = Swimmer.uniform(4, 1.0, 0.3, 1.2, base_link=1)
    theta = np.array([0.3, -0.7, 1.1])
    poses = link_poses(swimmer, theta)
    np.testing.assert_allclose(np.diff(poses[:, 2]), theta)
    assert poses[1, 2] == 0.0
    joints = joint_positions(swimmer, theta)
    for j in range(3):
        for k in (j, j + 1):
            assert np.hypot(*(joints[j] - poses[k, :2])) == pytest.approx(1.2)
    # link 0 hangs off joint 0 along its own axis: centre = joint - l * e(beta_0)
    expected = joints[0] - 1.2 * np.array([math.cos(-0.3), math.sin(-0.3)])
    np.testing.assert_allclose(poses[0, :2], expected)


def test_kinematics_vectorised():
    swimmer = Swimmer.paper_five_link()
    theta = np.random.default_rng(1).normal(size=(3, 2, 4))
    batch = link_poses(swimmer, theta)
    assert batch.shape == (3, 2, 5, 3)
    np.testing.assert_allclose(batch[2, 1], link_poses(swimmer, theta[2, 1]))
    with pytest.raises(GeometryError, match='last axis'):
        link_poses(swimmer, np.zeros(3))
