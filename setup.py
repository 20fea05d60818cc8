"""ament_python build of fst_ros (colcon build, or pip install for a virtual environment)."""
from glob import glob
import os

from setuptools import find_packages, setup

package_name = 'fst_ros'


def _files(pattern):
    return sorted(glob(pattern))


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['tests', 'tests.*', 'benchmarks']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        (os.path.join('share', package_name, 'config'), _files('config/*.yaml')),
        (os.path.join('share', package_name, 'msg_docs'), _files('msg_docs/*.md')),
        (os.path.join('share', package_name, 'docs'), _files('docs/*.md')),
        (os.path.join('share', package_name, 'launch'), _files('launch/*launch.[pxy][yma]*')),
        (os.path.join('share', package_name, 'viz'), _files('viz/*.json') + _files('viz/*.xml')),
        (os.path.join('share', package_name, 'bags'), _files('bags/README.md')),
        (os.path.join('share', package_name, 'bags', 'tracks'), _files('bags/tracks/*.yaml')),
    ] + [(os.path.join('share', package_name, 'bags', os.path.basename(d)), _files(d + '/*'))
         for d in _files('bags/*') if os.path.isdir(d) and d != 'bags/tracks'],
    install_requires=['setuptools'],
    # builds on a Dask distributed cluster (fst_ros.compute); pinned in requirements/
    extras_require={'dask': ['dask>=2024.1', 'distributed>=2024.1']},
    zip_safe=True,
    maintainer='fst_ros maintainers',
    maintainer_email='maintainers@users.noreply.fstros.example',
    description='Wheel-rail force prediction over discontinuous floating-slab track (ROS 2).',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'fst-demo = fst_ros.cli.demo:main',
            'predictor = fst_ros.ros.predictor:main',
            'fst-bag = fst_ros.cli.bag:main',
            'fst-track-figures = fst_ros.cli.figures:main',
            'fst-precompute = fst_ros.cli.precompute:main',
            'fst-dmf = fst_ros.cli.dmf:main',
            'fst-timedomain = fst_ros.cli.timedomain:main',
            'fst-roughness = fst_ros.cli.roughness:main',
            'fst-make-bags = fst_ros.cli.make_bags:main',
            'fst-replay = fst_ros.cli.replay:main',
            'fst-invert = fst_ros.cli.invert:main',
            'fst-sweep = fst_ros.cli.sweep:main',
        ],
    },
)
