<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>platoon_ros</name>
  <version>0.1.0</version>
  <description>
    Distributed vehicle platoon on ROS 2 with the dynamics-decoupling controller of Sabau et al.:
    one node per vehicle, delay relays that emulate the radio link, a plant simulator, an offline
    simulator, MCAP recording and replay.
  </description>
  <maintainer email="platoon_ros@example.com">platoon_ros developers</maintainer>
  <license>Apache-2.0</license>

  <!-- Every dependency the code imports, checked by test/test_packaging.py: imports of launch/
       and platoon_ros/ are exec_depends, imports only test/ has are test_depends. ROS packages by
       their name, Python libraries by their rosdep key (ros/rosdistro rosdep/python.yaml). That
       file had no key for python3-lz4 and python3-zstandard (the Debian/Ubuntu package names)
       when this was written, nor for the PyPI-only libraries, declared by rosdep's convention for
       pip-only keys: python3-<name>-pip. Until they are registered, rosdep needs a source that
       defines them; `make venv` installs all of them from requirements.txt. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-pil</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-zstandard</exec_depend>
  <exec_depend>python3-lz4</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>
  <!-- The Foxglove WebSocket server of platoon run (platoon_ros/nodes/foxglove_bridge.py). -->
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>
  <!-- The `platoon` fixture for users' tests (platoon_ros/pytest_plugin.py, entry point pytest11). -->
  <exec_depend>python3-pytest</exec_depend>

  <!-- ROS 2's linter tests: test/test_flake8.py, test/test_pep257.py. -->
  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <!-- Plugins nothing imports: pytest.ini's `timeout`, the tests' @pytest.mark.flaky. -->
  <test_depend>python3-pytest-timeout</test_depend>
  <test_depend>python3-pytest-rerunfailures-pip</test_depend>
  <test_depend>python3-pytest-xdist</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-mcap-ros2-support-pip</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>
  <!-- test/foxglove_client.py: a Foxglove WebSocket client. -->
  <test_depend>python3-websockets</test_depend>
  <!-- test/test_packaging.py builds the package with colcon. -->
  <test_depend>python3-colcon-common-extensions</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
