from setuptools import find_packages, setup

PACKAGE = 'swimmer_driver'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Swimmer stack developers',
    maintainer_email='swimmer-stack@example.com',
    description='Servo and mocap protocols, drivers and simulated hardware.',
    license='BSD-3-Clause',
    entry_points={
        'console_scripts': [
            'servo_driver = swimmer_driver.nodes.servo_driver:main',
            'mocap_bridge = swimmer_driver.nodes.mocap_bridge:main',
            'sim_hardware = swimmer_driver.sim.hardware_main:entry',
            'sim_transmitter = swimmer_driver.sim.transmitter_main:main',
        ],
    },
)
