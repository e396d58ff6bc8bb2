from glob import glob

from setuptools import find_packages, setup

package_name = 'hand_lab'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*')),
    ],
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},
    zip_safe=True,
    maintainer='hand-teleop maintainers',
    maintainer_email='maintainers@hand-teleop.invalid',
    description='The laboratory: every stage benchmark, the thesis baselines, the baseline comparison.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'baseline_tracker = hand_lab.baseline_node:main',
            'hand-lab-compare = hand_lab.compare:main'
        ],
    },
)
