"""session.hardware.sim: presets, overrides, one-line errors, and what the components get."""

import math

import numpy as np
import pytest

from swimmer_driver.mocap.mapping import mapping_from_dict
from swimmer_driver.sim.schema import PRESETS, SimConfig
from swimmer_driver.sim.settings import pool_settings, servo_errors
from swimmer_model.config.pool_geometry import LAB_POOL
from swimmer_model.config.schema import ConfigError, validate
from swimmer_model.physics.geometry import Swimmer

THREE = Swimmer.prototype_three_link()


def sim(data: dict) -> SimConfig:
    return validate(SimConfig, data, 'session.yaml', prefix=('session', 'hardware', 'sim'))


def test_the_default_is_the_perfect_pool():
    settings = sim({})
    pool = pool_settings(settings, THREE, LAB_POOL)
    assert not pool.forced and pool.depths is None and pool.added_mass_factors is None
    assert servo_errors(settings, 2).offset == (0.0, 0.0)
    assert settings.marker_noise == settings.flip_rate == settings.latency_jitter == 0.0
    assert (pool.length, pool.width) == (4.01, 1.51)


def test_the_lab_turns_every_effect_on_and_a_key_overrides_one_number():
    lab = sim({'preset': 'lab', 'walls': {'friction': 0.0}})
    assert lab.drag.enabled and lab.immersion.enabled and lab.servos.enabled
    assert lab.walls.enabled and lab.walls.friction == 0.0  # merged, not replaced
    assert lab.marker_noise > 0 and lab.flip_rate > 0 and lab.latency_jitter > 0
    pool = pool_settings(lab, THREE, LAB_POOL)
    assert pool.walls and pool.resistance.nonzero
    # floating links: drafts from the masses, the base link (battery) lowest
    drafts = np.array(pool.depths)
    expected = np.array([0.07, 0.15, 0.07]) / (1000 * math.pi * 0.15 * 0.07)
    np.testing.assert_allclose(drafts, expected)
    np.testing.assert_allclose(pool.added_mass_factors, drafts / drafts.mean())
    errors = servo_errors(lab, 2)
    assert errors.offset != (0.0, 0.0) and errors.offset == servo_errors(lab, 2).offset  # seeded
    off = sim({'preset': 'lab', 'drag': {'enabled': False}})
    assert pool_settings(off, THREE, LAB_POOL).resistance is None
    assert PRESETS['perfect'] == {}
    again = validate(SimConfig, lab.model_dump(mode='json'), 'dump')  # as the runner records it
    assert again == lab


@pytest.mark.parametrize(
    'data, message',
    [
        ({'preset': 'ocean'}, 'session.hardware.sim.preset: unknown preset'),
        ({'pool_dleta': 0.1}, 'session.hardware.sim.pool_dleta: unknown key'),
        ({'drag': {'normal': 1.0}}, 'session.hardware.sim.drag.normal: unknown key'),
        ({'walls': {'friction': -1}}, 'session.hardware.sim.walls.friction'),
        ({'mocap_rate': 1000}, 'session.hardware.sim.mocap_rate'),
        ({'natnet_version': '2.0'}, 'session.hardware.sim.natnet_version'),
        ({'drag': 0.2}, 'session.hardware.sim.drag'),
    ],
)
def test_a_bad_key_or_value_is_one_line_naming_it(data, message):
    with pytest.raises(ConfigError) as error:
        sim(data)
    text = str(error.value)
    assert message in text and '\n' not in text


def test_listed_servo_offsets_need_one_per_servo():
    settings = sim({'preset': 'lab', 'servos': {'offsets': [0.01, 0.02, 0.03]}})
    with pytest.raises(ConfigError, match='one value per servo'):
        servo_errors(settings, 2)
    assert servo_errors(settings, 3).offset == (0.01, 0.02, 0.03)


def test_the_pool_size_comes_from_the_mocap_configuration():
    document = {
        'mocap': {
            'rigid_bodies': [{'link': k, 'name': f'link_{k + 1}', 'id': k + 1} for k in range(3)],
            'pool': {'length': 2.5, 'width': 1.2},
        }
    }
    mapping = mapping_from_dict(document, 3)
    assert (mapping.pool.length, mapping.pool.width, mapping.pool.water_depth) == (2.5, 1.2, 0.06)
    pool = pool_settings(sim({'preset': 'lab'}), THREE, mapping.pool)
    assert (pool.length, pool.width) == (2.5, 1.2)
    del document['mocap']['pool']
    assert mapping_from_dict(document, 3).pool == LAB_POOL  # the paper's pool by default
    document['mocap']['pool'] = {'length': -1.0}
    with pytest.raises(ConfigError, match='mocap.pool.length'):
        mapping_from_dict(document, 3)
