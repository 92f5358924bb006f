from setuptools import find_packages, setup

package_name = 'rtht_numerical'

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
    description='Numerical substructure of the hybrid test (mass-spring-damper, exact ZOH) and the lockstep clock.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'numerical_node = rtht_numerical.node:main',
        ],
    },
)
