from setuptools import find_packages, setup

package_name = 'rtht_rig_sim'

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
    description=(
        'Simulated rig: actuator models (ideal, delay, tf2, servo with stick-slip friction), specimen and sensors.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'rig_sim_node = rtht_rig_sim.node:main',
        ],
    },
)
