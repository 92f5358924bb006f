from setuptools import find_packages, setup

package_name = 'rtht_passivity'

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
    description='Energy observer and variable virtual damper of passivity control (Peiris et al.).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'passivity_node = rtht_passivity.node:main',
        ],
    },
)
