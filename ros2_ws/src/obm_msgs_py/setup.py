from setuptools import find_packages, setup

package_name = "obm_msgs_py"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["fastdds_profile.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="obm team",
    maintainer_email="obm@example.org",
    description="Topic names, QoS profiles, message converters and the MCAP bag writer/reader of the OBM rig.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            
        ],
    },
)
