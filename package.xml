<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>fst_ros</name>
  <version>0.1.0</version>
  <description>
    Online prediction of wheel-rail contact force and rail displacement for trains running over
    floating-slab track built from discrete precast slabs (Periodic-Fourier method, Hussein and
    Hunt, ICSV11 2004), with an rclpy node, MCAP logging and bag replay.
  </description>
  <maintainer email="maintainers@users.noreply.fstros.example">fst_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- Two runtime dependencies have no rosdep key, so `rosdep install` cannot install them:
       mcap==1.6.0 and threadpoolctl==3.8.0 (the pins of requirements/top.txt). Install them
       into the Python that runs the node, for example into the user's site-packages:
         PIP_USER=1 PIP_BREAK_SYSTEM_PACKAGES=1 python3 -m pip install mcap==1.6.0 threadpoolctl==3.8.0
       (Ubuntu 24.04's pip refuses any install outside a venv unless told to break system
       packages, PEP 668; a user install leaves /usr untouched). docs/dependencies.md also
       shows a venv that sees the system packages. zstandard comes with mcap; distributed and
       dask are the optional extra fst_ros[dask] (fst_ros.compute only). -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <!-- No rosdep key either for the independent bag readers the tests check against, nor for
       pytest-xdist (scripts/run_tests.sh runs its first phase in parallel):
         PIP_USER=1 PIP_BREAK_SYSTEM_PACKAGES=1 python3 -m pip install rosbags==0.11.9 mcap-ros2-support==0.6.0 pytest-xdist==3.8.0 -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
