"""ament_python build script of rths_npc."""

from setuptools import setup

PACKAGE = 'rths_npc'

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
    description='Normalised passivity control (NPC) of the RTHS bench, per interface DoF.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'npc_node = rths_npc.npc_node:main',
        ],
    },
)
