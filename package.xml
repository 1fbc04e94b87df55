<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>underact2r_ros</name>
  <version>0.1.0</version>
  <description>Point-to-point control of a 2R horizontal arm with a passive (unactuated) elbow, using the
    elbow's static friction as a brake (Mahindrakar, Rao and Banavar, 2006): exact stick-slip plant,
    two-stage controller, offline simulator and ROS 2 nodes.</description>
  <maintainer email="maintainers@underact2r.invalid">underact2r_ros maintainers</maintainer>
  <license file="LICENSE">Apache-2.0</license>
  <url type="website">https://example.invalid/underact2r_ros</url>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- studies only (underact2r_study run): Dask's distributed scheduler -->
  <exec_depend>python3-dask</exec_depend>
  <exec_depend>python3-distributed</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
