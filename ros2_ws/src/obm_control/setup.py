from setuptools import find_packages, setup

package_name = "obm_control"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={"obm_control.live": ["static/*.html", "static/*.js", "static/*.css"]},   # the dashboard page
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="obm team",
    maintainer_email="obm@example.org",
    description="OBM control laws (PID, H-infinity, SMC), design tools, headless runner and controller_node.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "controller_node = obm_control.controller_node:main",
            "obm = obm_control.cli.main:main",
        ],
    },
)
