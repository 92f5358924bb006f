from setuptools import find_packages, setup

package_name = 'rtht_rig_driver'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='RtHT toolkit maintainers',
    maintainer_email='maintainers@rtht-toolkit.org',
    description='A skeleton rig driver: the contract of a real actuator\'s node, around a trivial plant.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'rig_driver_node = rtht_rig_driver.node:main',
        ],
    },
)
