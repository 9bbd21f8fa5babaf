from setuptools import find_packages, setup

package_name = "obm_plant"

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
    description="OBM rig plant model: parameters, dynamics, base oscillation, sensors, integrator and plant_node.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "plant_node = obm_plant.plant_node:main"
        ],
    },
)
