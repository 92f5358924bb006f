from setuptools import find_packages, setup

package_name = 'rtht_analysis'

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
    description=('Offline analysis of hybrid tests without rclpy: bags, the reference loop, stability margins of '
                 'the sampled loop, figures of merit, identification, the emulated response.'),
    license='Apache-2.0',
)
