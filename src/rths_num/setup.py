"""ament_python build script of rths_num."""

from setuptools import setup

PACKAGE = 'rths_num'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=[PACKAGE],
    package_data={PACKAGE: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='RTHS bench maintainers',
    maintainer_email='maintainers@rths-bench.org',
    description='Numerical substructure of the RTHS bench: excitation, disc, interface point; the lock-step master node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'num_node = rths_num.num_node:main',
        ],
    },
)
