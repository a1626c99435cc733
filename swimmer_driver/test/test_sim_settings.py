"""session.hardware.sim: presets, overrides, one-line errors, and what the components get."""

import math

import numpy as np
import pytest

from swimmer_driver.sim.settings import PRESETS, SimConfigError, SimSettings
from swimmer_model.physics.geometry import Swimmer

WHERE = 'session.yaml: session.hardware.sim'
THREE = Swimmer.prototype_three_link()


def test_the_default_is_the_perfect_pool():
    settings = SimSettings.from_mapping({}, WHERE)
    pool = settings.pool_settings(THREE, 4.01, 1.51)
    assert not pool.forced and pool.depths is None and pool.added_mass_factors is None
    assert settings.servo_errors(2).offset == (0.0, 0.0)
    assert settings.marker_noise == settings.flip_rate == settings.latency_jitter == 0.0


def test_the_lab_turns_every_effect_on_and_a_key_overrides_one_number():
    lab = SimSettings.from_mapping({'preset': 'lab', 'walls': {'friction': 0.0}}, WHERE)
    assert lab.drag.enabled and lab.immersion.enabled and lab.servos.enabled
    assert lab.walls.enabled and lab.walls.friction == 0.0  # merged, not replaced
    assert lab.marker_noise > 0 and lab.flip_rate > 0 and lab.latency_jitter > 0
    pool = lab.pool_settings(THREE, 4.01, 1.51)
    assert pool.walls and pool.resistance.nonzero
    # floating links: drafts from the masses, the base link (battery) lowest
    drafts = np.array(pool.depths)
    expected = np.array([0.07, 0.15, 0.07]) / (1000 * math.pi * 0.15 * 0.07)
    np.testing.assert_allclose(drafts, expected)
    np.testing.assert_allclose(pool.added_mass_factors, drafts / drafts.mean())
    errors = lab.servo_errors(2)
    assert errors.offset != (0.0, 0.0) and errors.offset == lab.servo_errors(2).offset  # seeded
    off = SimSettings.from_mapping({'preset': 'lab', 'drag': {'enabled': False}}, WHERE)
    assert off.pool_settings(THREE, 4.01, 1.51).resistance is None
    assert PRESETS['perfect'] == {}


@pytest.mark.parametrize(
    'data, message',
    [
        ({'preset': 'ocean'}, 'session.hardware.sim.preset: must be one of perfect, lab'),
        ({'pool_dleta': 0.1}, 'session.hardware.sim.pool_dleta: extra inputs'),
        ({'drag': {'normal': 1.0}}, 'session.hardware.sim.drag.normal: extra inputs'),
        ({'walls': {'friction': -1}}, 'session.hardware.sim.walls.friction: input should be'),
        ({'mocap_rate': 1000}, 'session.hardware.sim.mocap_rate'),
        ({'natnet_version': '2.0'}, 'session.hardware.sim.natnet_version'),
        ({'drag': 0.2}, 'session.hardware.sim.drag: input should be'),
    ],
)
def test_a_bad_key_or_value_is_one_line_naming_it(data, message):
    with pytest.raises(SimConfigError) as error:
        SimSettings.from_mapping(data, WHERE)
    text = str(error.value)
    assert message in text and '\n' not in text


def test_listed_servo_offsets_need_one_per_servo():
    settings = SimSettings.from_mapping(
        {'preset': 'lab', 'servos': {'offsets': [0.01, 0.02, 0.03]}}, WHERE
    )
    with pytest.raises(SimConfigError, match='one value per servo'):
        settings.servo_errors(2)
    assert settings.servo_errors(3).offset == (0.01, 0.02, 0.03)
