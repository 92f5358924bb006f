from glob import glob

from setuptools import find_packages, setup

package_name = 'rtht_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/config/models', glob('config/models/*')),
        ('share/' + package_name + '/config/records', glob('config/records/*')),
        ('share/' + package_name + '/config/benchmark', glob('config/benchmark/*')),
        ('bin', ['bin/rtht']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='RtHT toolkit maintainers',
    maintainer_email='maintainers@rtht-toolkit.org',
    description=(
        'Starting and recording hybrid tests: the rtht command, the launcher, the recorder node, parameter files.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'recorder_node = rtht_bringup.recorder:main',
            'recorder_view_node = rtht_bringup.recorder:main_with_view',
            'composed_node = rtht_bringup.composed_node:main',
            'site_a_node = rtht_bringup.site:main_a',
            'site_b_node = rtht_bringup.site:main_b',
            'rtht = rtht_bringup.cli:run',
        ],
    },
)
