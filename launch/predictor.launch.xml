<?xml version="1.0"?>
<!-- fst_ros: the wheel-rail force predictor (docs/launch.md).
     ros2 launch fst_ros predictor.launch.xml namespace:=train1 use_sim_time:=true -->
<launch>
  <arg name="params_file" default="$(find-pkg-share fst_ros)/config/predictor.yaml"
       description="ROS 2 parameter file of the node (keys /**/fst_predictor)"/>
  <arg name="namespace" default=""
       description="namespace of the node and its relative topics, e.g. train1"/>
  <arg name="use_sim_time" default="false"
       description="true: follow /clock (ros2 bag play --clock)"/>
  <arg name="record_bag" default=""
       description="directory to record inputs and outputs into (rosbag2 MCAP); empty: off"/>
  <arg name="autostart" default="true"
       description="true: configure and activate at start; false: wait for ros2 lifecycle set"/>
  <node pkg="fst_ros" exec="predictor" name="fst_predictor" namespace="$(var namespace)"
        output="screen">
    <param from="$(var params_file)"/>
    <param name="use_sim_time" value="$(var use_sim_time)"/>
    <param name="record_bag" value="$(var record_bag)"/>
    <param name="autostart" value="$(var autostart)"/>
  </node>
</launch>
