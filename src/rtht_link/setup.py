from setuptools import find_packages, setup

package_name = 'rtht_link'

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
    description='Network link emulator between the sites of a distributed hybrid test: delay, jitter, loss.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'link_node = rtht_link.node:main',
        ],
    },
)
