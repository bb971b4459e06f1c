<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rths_study</name>
  <version>0.1.0</version>
  <description>Many runs at once for the RTHS bench, on rths_engine's compiled engine: parameter sweeps, stability maps, benchmark measures and NPC tuning.</description>
  <maintainer email="maintainers@rths-bench.org">RTHS bench maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- distributed (dask, for sweeps on a cluster): no rosdep key; requirements.lock pins it and ./run installs it -->
  <exec_depend>rths_common</exec_depend>
  <exec_depend>rths_exp</exec_depend>
  <exec_depend>rths_engine</exec_depend>
  <exec_depend>rths_comp</exec_depend>
  <exec_depend>rths_stewart</exec_depend>
  <exec_depend>rths_analysis</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
