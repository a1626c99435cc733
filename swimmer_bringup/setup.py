from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'swimmer_bringup'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', glob('config/*.yaml')),
        (f'share/{PACKAGE}/launch', glob('launch/*.launch.py')),
        (f'share/{PACKAGE}/layouts', glob('layouts/*')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Swimmer stack developers',
    maintainer_email='swimmer-stack@example.com',
    description='Configs, launch, session runner, recorder, replay, TF, live view, experiments.',
    license='BSD-3-Clause',
    entry_points={
        'console_scripts': [
            'session = swimmer_bringup.session.runner:main',
            'recorder = swimmer_bringup.nodes.recorder:main',
            'replay = swimmer_bringup.nodes.replay:main',
            'frames = swimmer_bringup.nodes.frames:main',
            'foxglove_bridge = swimmer_bringup.nodes.foxglove_bridge:main',
            'mcap_to_csv = swimmer_model.recording.reader:main',
            'sweep = swimmer_bringup.experiments.sweep:main',
            'bind = swimmer_bringup.bind:main',
            'preflight = swimmer_bringup.preflight:main',
            'calibrate = swimmer_bringup.calibrate:main',
            'recover = swimmer_model.recording.recover:main',
        ],
    },
)
