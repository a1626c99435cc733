from setuptools import find_packages, setup

PACKAGE = 'swimmer_model'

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
    description='Perfect-fluid model of planar multi-link swimmers; gait and model nodes.',
    license='BSD-3-Clause',
    entry_points={
        'console_scripts': [
            'gait_generator = swimmer_model.nodes.gait_generator:main',
            'model = swimmer_model.nodes.model:main',
            'steering = swimmer_model.nodes.steering:main',
        ],
    },
)
