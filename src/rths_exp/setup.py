"""ament_python build script of rths_exp."""

from setuptools import setup

PACKAGE = 'rths_exp'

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
    description='Experimental twin of the RTHS bench: couplings, beam (foot) and Geyer-Herr ground contact.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'exp_node = rths_exp.exp_node:main',
        ],
    },
)
