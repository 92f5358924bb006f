from glob import glob

from setuptools import find_packages, setup

package_name = 'rtht_view'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/layouts', glob('layouts/*.json')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='RtHT toolkit maintainers',
    maintainer_email='maintainers@rtht-toolkit.org',
    description='Live view of a running hybrid test in Foxglove (WebSocket protocol), with steering and abort.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'view_node = rtht_view.node:main',
        ],
    },
)
