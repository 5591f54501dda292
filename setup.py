"""ament_python package definition of loom_avoid_ros."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'loom_avoid_ros'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml', 'README.md']),
        (f'share/{PACKAGE}/config', glob('config/*.yaml')),
        (f'share/{PACKAGE}/config', glob('config/*.json')),  # the Foxglove layout
        (f'share/{PACKAGE}/config/scenarios', glob('config/scenarios/*.yaml')),
        (f'share/{PACKAGE}/config/trackers', glob('config/trackers/*.yaml')),
        (f'share/{PACKAGE}/config/cameras', glob('config/cameras/*.yaml')),
        (f'share/{PACKAGE}/config/counterexamples', glob('config/counterexamples/*.yaml')),
        (f'share/{PACKAGE}/config/known_limits', glob('config/known_limits/*.yaml')),
        (f'share/{PACKAGE}/launch', glob('launch/*.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='loom_avoid_ros developers',
    maintainer_email='loom-avoid-ros@example.com',
    description='Distance-free collision avoidance (loom, LOS angle, LOS rate) for ROS 2 Jazzy.',
    license='Apache-2.0',
    # colcon-ros finds pytest here (setuptools >= 72 ignores tests_require)
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            f'perception_emulator = {PACKAGE}.nodes.perception_emulator:main',
            f'avoidance = {PACKAGE}.nodes.avoidance:main',
            f'sim = {PACKAGE}.nodes.sim:main',
            f'recorder = {PACKAGE}.nodes.recorder:main',
            f'camera_perception = {PACKAGE}.nodes.camera_perception:main',
        ],
    },
)
