"""The simulated pool and Motive view: the library's net motion with the true angles, the
unmodelled effects, walls, ground truth, the marker fit, the Y-up frame, occlusions, drops."""

import csv
import math

import numpy as np
import pytest

from swimmer_driver.mocap.planar import planar_pose
from swimmer_driver.sim.markers import (
    FrameDrops,
    MocapBody,
    MotiveSettings,
    MotiveView,
    Spells,
    fit_rigid_body,
    link_marker_offsets,
    pose_to_motive,
)
from swimmer_driver.sim.pool import (
    PoolSettings,
    SimulatedPool,
    TruthRecorder,
    wall_penetration,
)
from swimmer_driver.sim.schema import SimConfig
from swimmer_driver.sim.servos import ServoBank
from swimmer_driver.sim.settings import pool_settings, servo_errors
from swimmer_model.config.pool_geometry import LAB_POOL
from swimmer_model.gaits.families import ThreeLinkHarmonic, TravellingWave
from swimmer_model.physics import se2
from swimmer_model.physics.drag import LinkResistance
from swimmer_model.physics.geometry import Swimmer
from swimmer_model.physics.se2 import wrap
from swimmer_model.physics.simulate import net_motion, predict_history

FREQUENCY = 0.25  # [Hz], the sessions' gait frequency
OMEGA = 2.0 * math.pi * FREQUENCY
PERIOD = 1.0 / FREQUENCY
THREE = Swimmer.prototype_three_link(delta=1.0)
FIVE = Swimmer.prototype_five_link(delta=1.0)
BODIES_3 = tuple(MocapBody(k, f'link_{k + 1}', k + 1) for k in range(3))


def run(pool: SimulatedPool, t_end: float, rate: float) -> list:
    """Advance at mocap frames of `rate` [Hz] up to t_end [s]; the states at the frames."""
    frames = np.arange(1, round(t_end * rate) + 1) / rate
    return [pool.advance(t) for t in frames]


def quiet_pool(swimmer, angles, **kwargs) -> SimulatedPool:
    return SimulatedPool(swimmer, angles, 0.0, log=lambda line: None, **kwargs)


# --- the physics ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    'swimmer, gait, rate',
    [
        (THREE, ThreeLinkHarmonic(0.78, math.pi / 2, omega=OMEGA), 100.0),
        (THREE, ThreeLinkHarmonic(0.7, 1.0, gamma=0.3, omega=OMEGA), 360.0),  # turning
        (FIVE, TravellingWave(4, 0.48, -math.pi / 4, omega=OMEGA), 100.0),
    ],
    ids=['3link', '3link-turning-360Hz', '5link'],
)
def test_net_displacement_per_cycle_is_the_librarys_net_motion(swimmer, gait, rate):
    pool = quiet_pool(swimmer, gait.theta, start_pose=(1.0, 0.5, 0.3))
    states = run(pool, 2 * PERIOD, rate)
    at_cycles = [
        pool_state.pose for pool_state in states[round(PERIOD * rate) - 1 :: round(PERIOD * rate)]
    ]
    start = np.array([1.0, 0.5, 0.3])
    expected = net_motion(swimmer.with_delta(0.05), gait)
    expected = np.array([expected.X, expected.Y, expected.dbeta])
    scale = np.abs(expected).max()
    for before, after in zip([start, at_cycles[0]], at_cycles, strict=True):
        cycle = se2.compose(se2.inverse(before), after)
        np.testing.assert_allclose(cycle, expected, rtol=1e-3, atol=1e-3 * scale)


def test_pool_water_has_its_own_added_mass_factor():
    gait = ThreeLinkHarmonic(0.78, math.pi / 2, omega=OMEGA)
    submerged = quiet_pool(THREE, gait.theta, settings=PoolSettings(delta=1.0))
    x = run(submerged, PERIOD, 100.0)[-1].pose[0]
    assert x == pytest.approx(net_motion(THREE, gait).X, rel=1e-3)
    assert abs(x - net_motion(THREE.with_delta(0.05), gait).X) > 0.1 * abs(x)


def test_truth_holds_the_true_angles_and_link_poses():
    gait = ThreeLinkHarmonic(0.78, 0.25, omega=OMEGA)
    state = run(quiet_pool(THREE, gait.theta, start_pose=(2.0, 0.7, 0.0)), 1.23, 100.0)[-1]
    np.testing.assert_allclose(state.theta, gait.theta(1.23), atol=1e-12)
    middle, first = state.link_poses[1], state.link_poses[0]
    np.testing.assert_allclose(middle, state.pose, atol=1e-12)  # base link = middle link
    # link 1 hangs off joint 1 at l behind the base, at angle beta - theta_1
    beta_1 = state.pose[2] - state.theta[0]
    joint = middle[:2] - 0.175 * np.array([math.cos(middle[2]), math.sin(middle[2])])
    centre = joint - 0.175 * np.array([math.cos(beta_1), math.sin(beta_1)])
    np.testing.assert_allclose(first, [*centre, beta_1], atol=1e-12)


def test_current_carries_the_swimmer_with_the_flow():
    gait = ThreeLinkHarmonic(0.78, math.pi / 2, gamma=0.2, omega=OMEGA)
    still = run(quiet_pool(THREE, gait.theta), PERIOD, 100.0)[-1].pose
    flowing = run(
        quiet_pool(THREE, gait.theta, settings=PoolSettings(current=(0.01, -0.02))), PERIOD, 100.0
    )[-1].pose
    np.testing.assert_allclose(flowing - still, [0.01 * PERIOD, -0.02 * PERIOD, 0.0], atol=1e-12)


FLOATING = (0.0021, 0.0045, 0.0021)  # [m] drafts of the 3-link prototype (doc/pool.md)


def test_with_every_effect_off_the_pool_is_todays_pool_and_the_model():
    """The forced path (walls on, far from them; zero drag) gives the perfect pool's poses,
    and the perfect pool advanced in one go gives the model's predict_history."""
    gait = ThreeLinkHarmonic(0.7, 1.0, gamma=0.3, omega=OMEGA)
    start = (2.0, 0.755, 0.3)
    perfect = quiet_pool(THREE, gait.theta, start_pose=start)
    forced = quiet_pool(
        THREE,
        gait.theta,
        start_pose=start,
        settings=PoolSettings(walls=True, resistance=LinkResistance.none(3)),
    )
    for a, b in zip(run(perfect, 2 * PERIOD, 360.0), run(forced, 2 * PERIOD, 360.0), strict=True):
        np.testing.assert_allclose(b.pose, a.pose, rtol=0, atol=1e-10)
        np.testing.assert_allclose(b.link_poses, a.link_poses, rtol=0, atol=1e-10)
    assert forced.contact_count == 0 and not np.any(forced.momentum)
    once = quiet_pool(THREE, gait.theta, start_pose=start).advance(PERIOD).pose
    times = np.linspace(0.0, PERIOD, round(PERIOD / 1e-3) + 1)
    model = predict_history(THREE.with_delta(0.05), times, gait.theta(times), pose0=start)
    np.testing.assert_allclose(once, model.pose[-1], rtol=0, atol=1e-10)


def test_drag_lets_the_swimmer_coast_to_rest_after_the_shape_stops():
    gait = ThreeLinkHarmonic(0.78, math.pi / 2, omega=OMEGA)

    def stopping(t):
        return gait.theta(min(t, 0.8 * PERIOD))  # stops mid-stroke, bent, moving

    def poses(resistance, depths=None):
        settings = PoolSettings(resistance=resistance, depths=depths)
        pool = quiet_pool(THREE, stopping, settings=settings)
        times = 0.8 * PERIOD + np.array([0.0, 0.5, 1.0, 3.0, 6.0, 12.0])
        return np.array([pool.advance(t).pose for t in times])

    still = poses(None)
    np.testing.assert_array_equal(still[1:], still[:-1])  # a perfect fluid stops with the shape
    immersed = THREE.with_delta(0.05).immersed(FLOATING)
    coasting = poses(LinkResistance.from_geometry(immersed), FLOATING)
    steps = np.linalg.norm(np.diff(coasting[:, :2], axis=0), axis=1) / np.diff(
        [0.0, 0.5, 1.0, 3.0, 6.0, 12.0]
    )
    assert steps[0] > 1e-3  # momentum left at the stop carries it on [m/s]
    assert np.all(np.diff(steps) < 0.0)  # ever slower: it never speeds up
    assert steps[-1] < 0.1 * steps[0]  # the viscous part: e^-t/3.4 s


def test_walls_are_never_crossed_and_the_swimmer_slides_along_them():
    """The 5-link, swimming at 30 degrees towards the x_max wall from 15 cm off it with
    drag: every link stays inside at every frame; the contact is counted; it slides."""
    gait = TravellingWave(4, 0.48, -math.pi / 4, omega=2.0 * OMEGA)
    immersed = FIVE.with_delta(0.05).immersed((0.003,) * 5)
    lines = []
    pool = SimulatedPool(
        FIVE,
        gait.theta,
        0.0,
        start_pose=(3.2, 0.75, math.radians(-150.0)),
        settings=PoolSettings(
            walls=True,
            wall_friction=0.3,
            resistance=LinkResistance.from_geometry(immersed),
            depths=(0.003,) * 5,
        ),
        log=lines.append,
    )
    states = run(pool, 12.0, 100.0)
    reach = max(
        max(r.max() for r in wall_penetration(pool.swimmer, s.link_poses).values()) for s in states
    )
    assert reach <= 1e-12
    assert pool.contact_count >= 1 and pool.wall_corrections > 0 and lines
    assert any(s.wall_contact for s in states)
    touching = [s for s in states if s.wall_contact]
    assert abs(touching[-1].pose[1] - touching[0].pose[1]) > 0.01  # moved along the wall


@pytest.mark.parametrize('friction', [0.0, 1.0])
def test_a_current_pins_the_swimmer_to_a_wall_instead_of_through_it(friction):
    pool = quiet_pool(
        THREE,
        lambda t: np.zeros(2),
        start_pose=(0.6, 0.755, 0.0),
        settings=PoolSettings(current=(-0.05, 0.0), walls=True, wall_friction=friction),
    )
    states = run(pool, 4.0, 100.0)
    tip = states[-1].link_poses[0, 0] - 0.15  # link_1's tip, end-on to x_min
    assert tip == pytest.approx(0.0, abs=1e-12) and pool.contact_count == 1


@pytest.mark.parametrize(
    'start, current, wall',
    [
        ((0.52, 0.755, 0.0), (-0.05, 0.0), 'x_min'),  # link_1 tip 2 cm off the wall
        ((2.0, 0.52, math.pi / 2), (0.0, -0.05), 'y_min'),  # turned: the long axis along y
    ],
    ids=['end-on', 'turned'],
)
def test_wall_contact_is_flagged_and_logged_once(start, current, wall):
    lines = []
    pool = SimulatedPool(
        THREE,
        lambda t: np.zeros(2),
        0.0,
        start_pose=start,
        settings=PoolSettings(current=current),
        log=lines.append,
    )
    states = run(pool, 2.0, 100.0)
    touching = np.array([s.wall_contact for s in states])
    times = np.array([s.t for s in states])
    assert not touching[times < 0.39].any() and touching[times > 0.41].all()  # 2 cm at 5 cm/s
    assert states[-1].contacts[0].link == 'link_1' and states[-1].contacts[0].wall == wall
    assert len(lines) == 1 and 'link_1' in lines[0] and wall in lines[0]


def test_truth_csv_is_readable_while_being_written(tmp_path):
    gait = ThreeLinkHarmonic(0.78, 0.25, omega=OMEGA)
    pool = quiet_pool(THREE, gait.theta, start_pose=(2.0, 0.755, 0.0))
    path = tmp_path / 'truth.csv'
    recorder = TruthRecorder(path, ['joint_1', 'joint_2'], ['link_1', 'link_2', 'link_3'])
    states = run(pool, 0.5, 100.0)
    for number, state in enumerate(states):
        recorder.record(state, number + 7, number / 100.0)
    with path.open() as f:  # before close: every row is already on disk
        rows = list(csv.DictReader(f))
    recorder.close()
    assert len(rows) == len(states)
    last = rows[-1]
    assert int(last['frame']) == 7 + len(states) - 1 and last['wall_contact'] == '0'
    assert float(last['t']) == pytest.approx(0.5, abs=1e-6)
    assert float(last['theta_joint_2']) == pytest.approx(states[-1].theta[1], abs=1e-8)
    assert float(last['link_3_beta']) == pytest.approx(states[-1].link_poses[2, 2], abs=1e-8)
    assert float(last['x']) == pytest.approx(states[-1].pose[0], abs=1e-8)


# --- the Motive view -----------------------------------------------------------------------


def random_link_poses(rng, count):
    return np.stack(
        [
            rng.uniform(0.3, 3.7, count),
            rng.uniform(0.3, 1.2, count),
            rng.uniform(-3 * math.pi, 3 * math.pi, count),
        ],
        -1,
    )


@pytest.mark.parametrize('up_axis', ['y', 'z'])
def test_motive_frame_conversion_round_trips_through_the_bridges_inverse(up_axis):
    poses = random_link_poses(np.random.default_rng(1), 50)
    positions, quaternions = pose_to_motive(poses, up_axis)
    x, y, beta = poses.T
    half = wrap(beta) / 2.0  # qw >= 0: the half-angle of the wrapped yaw
    if up_axis == 'y':  # pool (x, y, z) -> Motive (x, z, -y), yaw about Motive +y
        np.testing.assert_allclose(positions, np.stack([x, 0 * x, -y], -1), atol=1e-12)
        expected = np.stack([0 * x, np.sin(half), 0 * x, np.cos(half)], -1)
    else:
        np.testing.assert_allclose(positions, np.stack([x, y, 0 * x], -1), atol=1e-12)
        expected = np.stack([0 * x, 0 * x, np.sin(half), np.cos(half)], -1)
    np.testing.assert_allclose(quaternions, expected, atol=1e-12)
    for pose, position, quaternion in zip(poses, positions, quaternions, strict=True):
        back = planar_pose(position, quaternion, up_axis)
        np.testing.assert_allclose(
            [back.x, back.y, wrap(back.yaw - pose[2])], [pose[0], pose[1], 0.0], atol=1e-12
        )


def test_marker_fit_recovers_the_link_poses_exactly_without_noise():
    view = MotiveView(THREE, BODIES_3, 100.0)
    rng = np.random.default_rng(2)
    for _ in range(20):
        poses = random_link_poses(rng, 3)
        bodies = view.observe(poses)
        positions, quaternions = pose_to_motive(poses)
        assert [b.id for b in bodies] == [1, 2, 3] and all(b.tracking_valid for b in bodies)
        for body, position, quaternion in zip(bodies, positions, quaternions, strict=True):
            np.testing.assert_allclose(body.position, position, atol=1e-12)
            np.testing.assert_allclose(body.orientation, quaternion, atol=1e-12)
            assert body.mean_error < 1e-12


def test_model_definitions_hold_the_markers_in_motive_axes():
    described = MotiveView(THREE, BODIES_3, 100.0).descriptions()
    assert [(d.name, d.id) for d in described] == [('link_1', 1), ('link_2', 2), ('link_3', 3)]
    offsets = np.array([m.offset for m in described[0].markers])
    # (+0.6a, 0), (-0.6a, +-0.4b) on the link, 1 cm above the water: Motive (x, z, -y)
    np.testing.assert_allclose(
        offsets, [[0.09, 0.01, 0.0], [-0.09, 0.01, -0.028], [-0.09, 0.01, 0.028]], atol=1e-12
    )


def test_marker_noise_spreads_the_fit_by_about_noise_over_root_three():
    sigma = 1e-3
    view = MotiveView(THREE, BODIES_3[1:2], 100.0, MotiveSettings(marker_noise=sigma), seed=3)
    pose = np.array([[0.0, 0.0, 0.0], [2.0, 0.7, 0.4], [0.0, 0.0, 0.0]])
    fitted = []
    for _ in range(3000):
        body = view.observe(pose)[0]
        fitted.append(planar_pose(body.position, body.orientation, 'y'))
    fitted = np.array(fitted)
    horizontal = fitted[:, :2] - pose[1, :2]
    rms = math.sqrt(np.mean(horizontal**2))
    # The centroid of 3 markers errs by sigma/sqrt(3) per axis; the pivot sits off the
    # centroid, so the fit's rotation error adds a little.
    assert 1.0 <= rms / (sigma / math.sqrt(3)) <= 1.2
    # Heading: sigma over the markers' radius of gyration about their centroid in the plane.
    offsets = link_marker_offsets(0.15, 0.07)[:, :2]
    gyration = math.sqrt(((offsets - offsets.mean(axis=0)) ** 2).sum())
    assert np.std(fitted[:, 2] - 0.4) == pytest.approx(sigma / gyration, rel=0.1)


def test_fit_is_the_least_squares_rigid_motion():
    rng = np.random.default_rng(4)
    offsets = link_marker_offsets(0.15, 0.07)
    measured = offsets + rng.normal(0.0, 0.01, offsets.shape)
    fit = fit_rigid_body(offsets, measured)

    def cost(rotation, position):
        return np.sum((offsets @ rotation.T + position - measured) ** 2)

    best = cost(fit.rotation, fit.position)
    np.testing.assert_allclose(fit.rotation @ fit.rotation.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(fit.rotation) == pytest.approx(1.0)
    for _ in range(200):  # no nearby rigid motion does better
        axis = rng.normal(size=3) * 1e-3
        skew = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        nudged = fit.rotation @ (np.eye(3) + skew + skew @ skew / 2)
        assert cost(nudged, fit.position + rng.normal(size=3) * 1e-4) >= best - 1e-12


def test_occlusions_flag_links_untracked_at_the_configured_rate_and_duration():
    settings = MotiveSettings(occlusion_rate=0.1, occlusion_duration=0.05)
    view = MotiveView(THREE, BODIES_3, 100.0, settings, seed=5)
    poses = np.array([[1.65, 0.755, 0.0], [2.0, 0.755, 0.0], [2.35, 0.755, 0.0]])
    valid, last = [], None
    for frame in range(6000):
        moved = poses + [0.001 * frame, 0.0, 0.0]
        bodies = view.observe(moved)
        valid.append([b.tracking_valid for b in bodies])
        for body, previous in zip(bodies, last or bodies, strict=True):
            if not body.tracking_valid:  # Motive repeats the last tracked pose, no error
                assert body.position == previous.position and body.mean_error == 0.0
        last = bodies
    untracked = ~np.array(valid)
    assert untracked.mean() == pytest.approx(0.1, abs=0.015)
    for link in range(3):  # occlusions last 5 frames (back-to-back ones merge)
        edges = np.flatnonzero(np.diff(np.concatenate([[0], untracked[:, link], [0]])))
        assert np.all((edges[1::2] - edges[::2]) % 5 == 0)


def test_a_flip_turns_the_link_by_pi_about_its_markers_centroid():
    settings = MotiveSettings(flip_rate=0.2, flip_duration=0.05)
    view = MotiveView(THREE, BODIES_3, 100.0, settings, seed=8)
    plain = MotiveView(THREE, BODIES_3, 100.0)
    poses = np.array([[1.65, 0.755, 0.2], [2.0, 0.755, -0.4], [2.35, 0.755, 1.0]])
    centroids = plain.markers(poses).mean(axis=-2)  # Motive axes
    flipped = []
    for _ in range(2000):
        bodies, truth = view.observe(poses), plain.observe(poses)
        for k, (body, true) in enumerate(zip(bodies, truth, strict=True)):
            measured = planar_pose(body.position, body.orientation, 'y')
            expected = planar_pose(true.position, true.orientation, 'y')
            turned = not math.isclose(wrap(measured.yaw - expected.yaw), 0.0, abs_tol=1e-9)
            flipped.append(turned)
            if turned:  # by pi, about the vertical through the centroid, still tracked
                assert abs(wrap(measured.yaw - expected.yaw + math.pi)) < 1e-9
                middle = np.array([centroids[k][0], -centroids[k][2]])  # pool (x, y)
                np.testing.assert_allclose(
                    [measured.x, measured.y],
                    2 * middle - [expected.x, expected.y],
                    atol=1e-9,
                )
                assert body.tracking_valid
    assert np.mean(flipped) == pytest.approx(0.2, abs=0.03)
    assert view.flipped_frames == sum(flipped)


def test_an_unreachable_occlusion_rate_is_refused():
    with pytest.raises(ValueError, match='unreachable'):
        Spells(3, 0.6, 1, np.random.default_rng())


def test_dropped_frames_are_a_seeded_fraction_of_frame_numbers():
    drops = FrameDrops(0.2, seed=6)
    dropped = {n for n in range(10000) if n in drops}
    assert len(dropped) / 10000 == pytest.approx(0.2, abs=0.02)
    assert dropped == {n for n in range(10000) if n in FrameDrops(0.2, seed=6)}
    assert dropped != {n for n in range(10000) if n in FrameDrops(0.2, seed=7)}
    assert not any(n in FrameDrops(0.0) for n in range(1000))
    with pytest.raises(ValueError):
        FrameDrops(1.0)


# --- the lab pool against frequency ---------------------------------------------------------


def lab_x_per_cycle(preset: str, frequency: float, cycles: int = 2, settle: int = 2) -> float:
    """X of the 3-link's last cycle in a pool of the preset, the servos commanded every 11 ms
    from eps = 0.78, phi = 1.0 at `frequency` [Hz]; truth, in the cycle's start frame."""
    settings = SimConfig.model_validate({'preset': preset})
    omega = 2.0 * math.pi * frequency
    gait = ThreeLinkHarmonic(0.78, 1.0, omega=omega)
    now = [0.0]
    servos = ServoBank(['j1', 'j2'], errors=servo_errors(settings, 2), clock=lambda: now[0])
    pool = SimulatedPool(
        Swimmer.prototype_three_link(),
        servos.angles,
        0.0,
        (2.0, 0.755, 0.0),
        pool_settings(settings, Swimmer.prototype_three_link(), LAB_POOL),
        log=lambda line: None,
    )
    period, frame = 1.0 / frequency, 0.01
    poses = {}
    for k in range(1, round((settle + cycles) * period / frame) + 1):
        t = k * frame
        servos.command(gait.theta(t), t)
        now[0] = t
        state = pool.advance(t)
        if k % round(period / frame) == 0:
            poses[round(t / period)] = state.pose
    nets = [
        se2.compose(se2.inverse(poses[c]), poses[c + 1])[0] for c in range(settle, settle + cycles)
    ]
    return float(np.mean(nets))


def test_the_lab_pools_x_depends_on_frequency_and_the_perfect_pools_does_not():
    frequencies = (0.25, 0.5, 1.0)
    perfect = np.array([lab_x_per_cycle('perfect', f) for f in frequencies])
    lab = np.array([lab_x_per_cycle('lab', f) for f in frequencies])
    # perfect: the connection is time invariant; only the servos' 30 ms lag shrinks the
    # amplitude at 1 Hz by 2 %, so X by 4 %
    assert np.ptp(perfect) < 0.05 * abs(perfect.mean())
    # lab: drag, servo errors and the loaded speed limit make X a function of frequency
    assert np.ptp(lab) > 0.2 * abs(lab.mean())
