from setuptools import find_packages, setup

package_name = "obm_estimation"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="obm team",
    maintainer_email="obm@example.org",
    description="Base-oscillation estimator: FFT harmonic model, Kalman/H-infinity filter bank, estimator_node.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "estimator_node = obm_estimation.estimator_node:main"
        ],
    },
)
