from pathlib import Path

from setuptools import find_packages, setup

package_name = 'tirefriction_ros'
share = Path('share') / package_name


def tree(folder: str) -> list[tuple[str, list[str]]]:
    """Map every file under ``folder`` to its place below the package's share directory."""
    entries: dict[str, list[str]] = {}
    for path in sorted(Path(folder).rglob('*')):
        if path.is_file():
            entries.setdefault(str(share / path.parent), []).append(str(path))
    return sorted(entries.items())


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        (str(share), ['package.xml']),
        *tree('launch'),
        *tree('config'),
        *tree('msg_defs'),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='tirefriction_ros developers',
    maintainer_email='dev@tirefriction.invalid',
    description='Slip-slope estimation of the maximum tire-road friction coefficient.',
    license='Apache-2.0',
    python_requires='>=3.10',
    entry_points={
        'console_scripts': [
            'tirefriction = tirefriction_ros.cli:main',
            'wheel_speed_node = tirefriction_ros.nodes.wheel_speed_node:main',
            'slip_estimator_node = tirefriction_ros.nodes.slip_estimator_node:main',
            'mu_max_classifier_node = tirefriction_ros.nodes.mu_max_classifier_node:main',
            'vehicle_sim_node = tirefriction_ros.nodes.vehicle_sim_node:main',
            'bag_recorder_node = tirefriction_ros.nodes.bag_recorder_node:main',
            'tirefriction_pipeline = tirefriction_ros.nodes.pipeline:main',
        ],
    },
)
